"""Velocity-Verlet time integration of sphere translation and rotation (LAMMPS/LIGGGHTS
``fix nve/sphere``): half kick, drift, forces, half kick. The second half kick of one step and
the first of the next are fused into one full kick, so a step is one integration pass and one
force pass; forces are evaluated with the half-step velocities, as in LIGGGHTS.

The stepping kernel, :meth:`StepKernels.run`, runs the same per-particle functions three ways:
- parallel, one step per launch (large scenes);
- on one thread, many steps per launch, for small scenes where a parallel launch (~80 µs here)
  costs more than the work;
- the force pass alone (the set-up pass).
It is an engine's (:mod:`tdem.engine.pool`): compiled once for the engine's fields and physics,
and fed each scene's scalars as data.
"""

from collections import namedtuple

import taichi as ti

from .forces import MOVED_TOO_FAR
from .neighbors import NeighborArrays

f64 = ti.f64
# an engine's two contact parameter tables: particle pairs and (wall, particle type)
Tables = namedtuple("Tables", "type wall")

# the run kernel's modes (compile time)
FORCES_ONLY = 0
PARALLEL_STEP = 1
SERIAL_STEPS = 2


@ti.func
def kick_particle(state: ti.template(), scalars: ti.template(), i, fraction):
    """v += fraction·dt·(F/m + g); ω += fraction·dt·T/I."""
    duration = fraction * scalars.time_step
    state.velocity[i] += duration * (state.force[i] * state.inverse_mass[i] + scalars.gravity)
    state.angular_velocity[i] += duration * state.torque[i] * state.inverse_inertia[i]


@ti.func
def kick_drift_particle(state: ti.template(), scalars: ti.template(), i, fraction):
    """Kick, then x += dt·v; returns 1 if the particle moved more than half the skin."""
    kick_particle(state, scalars, i, fraction)
    state.position[i] += scalars.time_step * state.velocity[i]
    moved = 0
    if (state.position[i] - state.position_at_rebuild[i]).norm_sqr() > scalars.half_skin_squared:
        moved = 1
    return moved


@ti.data_oriented
class StepKernels:
    """The stepping kernels of an engine (its fields, its physics' force functions); the
    neighbour list's growable buffers come as arguments."""

    def __init__(self, engine):
        self.engine = engine
        self.forces = engine.forces

    @ti.kernel
    def run(self, n: ti.i32, n_steps: ti.i32, first_fraction: f64, spring_time_step: f64, pairs: ti.template(),
            triangle_index: ti.template(), mode: ti.template(), serial: ti.template()) -> ti.i32:
        """Steps of particles [0, n) by ``mode``:

        - FORCES_ONLY: the force pass alone, the springs advanced by ``spring_time_step`` (s; 0
          in the set-up pass, as LIGGGHTS' set-up, shearupdate = 0), on one thread if ``serial``;
          returns 0.
        - PARALLEL_STEP: one whole step in one launch: kick (``first_fraction`` of dt) + drift in
          parallel, then, unless a particle moved more than half the skin, the force pass.
          Returns 1 when the forces were *not* computed because the list must be rebuilt first.
        - SERIAL_STEPS: up to ``n_steps`` whole steps on one thread. Stops after the drift of a
          step in which a particle moved more than half the skin, *before* that step's forces,
          and returns −(steps done); otherwise returns the steps done.
        """
        state, rows, scalars = ti.static(self.engine.state, self.engine.rows, self.engine.scalars)
        neighbors = ti.static(NeighborArrays(rows.start, rows.count, rows.lower, rows.owned_start, pairs.index,
                                             pairs.history, pairs.mirror, pairs.result, rows.plane_mask,
                                             rows.triangle_start,
                                             rows.triangle_count, triangle_index))
        planes, triangles = ti.static(self.engine.planes, self.engine.triangles)
        tables, flags = ti.static(self.engine.tables, self.engine.flags)
        result = 0
        if ti.static(mode == FORCES_ONLY):
            ti.loop_config(serialize=serial)
            for p in range(n):
                self.forces.owned_pairs(state, neighbors, tables, scalars, p, spring_time_step)
            ti.loop_config(serialize=serial)
            for p in range(n):
                self.forces.gather(state, neighbors, planes, triangles, tables, scalars, flags, p, spring_time_step)
        elif ti.static(mode == PARALLEL_STEP):
            time_step = scalars.time_step
            flags[MOVED_TOO_FAR] = 0
            for i in range(n):
                if kick_drift_particle(state, scalars, i, first_fraction):
                    flags[MOVED_TOO_FAR] = 1
            for p in range(n):
                if flags[MOVED_TOO_FAR] == 0:
                    self.forces.owned_pairs(state, neighbors, tables, scalars, p, time_step)
            for p in range(n):
                if flags[MOVED_TOO_FAR] == 0:
                    self.forces.gather(state, neighbors, planes, triangles, tables, scalars, flags, p, time_step)
            result = flags[MOVED_TOO_FAR]
        else:
            time_step = scalars.time_step
            done = 0
            rebuild = 0
            fraction = first_fraction
            ti.loop_config(serialize=True)
            for _ in range(n_steps):
                moved = 0
                for i in range(n):
                    moved |= kick_drift_particle(state, scalars, i, fraction)
                done += 1
                fraction = 1.0
                if moved:
                    rebuild = 1
                    break
                for p in range(n):
                    self.forces.owned_pairs(state, neighbors, tables, scalars, p, time_step)
                for p in range(n):
                    self.forces.gather(state, neighbors, planes, triangles, tables, scalars, flags, p, time_step)
            result = done
            if rebuild:
                result = -done
        return result

    @ti.kernel
    def kick(self, n: ti.i32, fraction: f64, serial: ti.template()):
        """Kick of particles [0, n) (completes a step)."""
        state, scalars = ti.static(self.engine.state, self.engine.scalars)
        ti.loop_config(serialize=serial)
        for i in range(n):
            kick_particle(state, scalars, i, fraction)


class Stepper:
    """An engine's stepping kernels for one scene's neighbour list (its current buffers)."""

    def __init__(self, engine, neighbors):
        self.kernels = engine.step_kernels
        self.neighbors = neighbors

    def forces_only(self, n: int, spring_time_step: float, serial: bool):
        """The force pass on particles [0, n), springs advanced by ``spring_time_step`` (s)
        (``serial``: on one thread)."""
        neighbors = self.neighbors
        self.kernels.run(n, 0, 0.0, spring_time_step, neighbors.pairs, neighbors.triangle_index, FORCES_ONLY, serial)

    def step(self, n: int, fraction: float) -> bool:
        """One parallel step (first kick ``fraction`` of dt); True when the list must be rebuilt
        before the forces."""
        neighbors = self.neighbors
        return bool(self.kernels.run(n, 1, fraction, 0.0, neighbors.pairs, neighbors.triangle_index, PARALLEL_STEP,
                                     False))

    def serial_steps(self, n: int, n_steps: int, first_fraction: float) -> int:
        """Up to ``n_steps`` steps on one thread (see :meth:`StepKernels.run`)."""
        neighbors = self.neighbors
        return self.kernels.run(n, n_steps, first_fraction, 0.0, neighbors.pairs, neighbors.triangle_index,
                                SERIAL_STEPS, False)

    def kick(self, n: int, fraction: float, serial: bool):
        """The closing half kick of particles [0, n)."""
        self.kernels.kick(n, fraction, serial)
