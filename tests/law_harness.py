"""The compiled contact law on its own: arrays of contact states in, forces out.

One small kernel per slot set feeds the pure ``@ti.func`` law of :func:`tdem.contact.laws.make_contact_law`
with NumPy arrays — overlaps, normals, velocities, spins, histories and one parameter vector per
contact in the order of ``ContactSlots.parameter_names`` — so that a test checks the law
against its closed form over thousands of states without building a scene.
"""
import functools

import numpy as np
from tdem.backend.taichi_api import ti

from tdem.contact import ContactSlots
from tdem.contact.laws import make_contact_law
from tdem.engine.views import TableRow  # how the engine hands the law its parameters


@functools.lru_cache(maxsize=None)
def _kernel(slots: ContactSlots):
    law = make_contact_law(slots)
    names = slots.parameter_names
    history_size = slots.history_size

    @ti.kernel
    def evaluate(overlap: ti.types.ndarray(), normal: ti.types.ndarray(), normal_speed: ti.types.ndarray(),
                 tangential_velocity: ti.types.ndarray(), spin: ti.types.ndarray(), parameters: ti.types.ndarray(),
                 history: ti.types.ndarray(), time_step: ti.f64, force: ti.types.ndarray(),
                 tangential_force: ti.types.ndarray(), rolling_torque: ti.types.ndarray(),
                 new_history: ti.types.ndarray()):
        for k in range(overlap.shape[0]):
            row = ti.Vector([parameters[k, c] for c in ti.static(range(len(names)))], dt=ti.f64)
            pair = ti.static(TableRow((names, row)))
            n = ti.Vector([normal[k, 0], normal[k, 1], normal[k, 2]], dt=ti.f64)
            v_t = ti.Vector([tangential_velocity[k, 0], tangential_velocity[k, 1], tangential_velocity[k, 2]], dt=ti.f64)
            w = ti.Vector([spin[k, 0], spin[k, 1], spin[k, 2]], dt=ti.f64)
            h = ti.Vector([history[k, c] for c in ti.static(range(history_size))], dt=ti.f64)
            f, f_t, m_r, h_new = law(overlap[k], n, normal_speed[k], v_t, w, pair, h, time_step)
            for axis in ti.static(range(3)):
                force[k, axis] = f[axis]
                tangential_force[k, axis] = f_t[axis]
                rolling_torque[k, axis] = m_r[axis]
            for c in ti.static(range(history_size)):
                new_history[k, c] = h_new[c]

    return evaluate


def evaluate_law(slots: ContactSlots, parameters: dict, overlap, normal, normal_speed, tangential_velocity=None,
                 spin=None, history=None, time_step: float = 0.0) -> dict:
    """The law at every state (arrays of N; vectors (N, 3)); ``parameters`` maps each of
    ``slots.parameter_names`` to a scalar or an array of N. Returns force, tangential_force,
    rolling_torque (N, 3) and history (N, slots.history_size)."""
    overlap = np.ascontiguousarray(overlap, dtype=np.float64)
    n = len(overlap)
    as_vectors = lambda values: np.ascontiguousarray(np.broadcast_to(  # noqa: E731
        np.zeros(3) if values is None else np.asarray(values, dtype=np.float64), (n, 3)))
    table = np.ascontiguousarray(np.stack([np.broadcast_to(np.asarray(parameters[name], dtype=np.float64), (n,))
                                           for name in slots.parameter_names], axis=1))
    history = np.ascontiguousarray(np.zeros((n, slots.history_size)) if history is None
                                   else np.asarray(history, dtype=np.float64))
    out = {name: np.zeros((n, 3)) for name in ("force", "tangential_force", "rolling_torque")}
    out["history"] = np.zeros((n, slots.history_size))
    _kernel(slots)(overlap, as_vectors(normal), np.ascontiguousarray(np.broadcast_to(normal_speed, (n,)), dtype=np.float64),
                   as_vectors(tangential_velocity), as_vectors(spin), table, history, float(time_step),
                   out["force"], out["tangential_force"], out["rolling_torque"], out["history"])
    return out
