"""The time step and the physical times it is measured against: the Rayleigh time of each
particle type and the shortest contact of any pair (Hertz at the largest impact speed, or
Hooke's π/ω), with the warnings and refusals of a step that is unsafe; the steps a duration
takes."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tdem.case import CaseError, CaseSpec
from tdem.contact.mechanics import hertz_contact_time, hooke_contact_time, hooke_damping, rayleigh_time

# Steps that a contact must last at least for the step to count as safe.
MIN_STEPS_PER_CONTACT = 10

# Largest step as a fraction of the Rayleigh time that counts as safe (LIGGGHTS' documentation
# recommends 0.2–0.3 of the Rayleigh time for dense systems).
MAX_SAFE_RAYLEIGH_FRACTION = 0.3

# A time that a whole number of steps reaches up to floating-point rounding (0.3 s at dt 0.1 s is
# 2.9999999999999996 steps) is reached by that step, not by the next.
STEP_ROUNDING = 1e-9  # steps


def steps_to_reach(time_s: float, time_step_s: float) -> int:
    """The number of steps of ``time_step_s`` (s) after which ``time_s`` (s) is reached: the
    first whole number of steps at or past it, up to rounding (``STEP_ROUNDING``)."""
    return math.ceil(time_s / time_step_s - STEP_ROUNDING)


def steps_for_duration(duration_s: float, time_step_s: float) -> int:
    """The steps of a run of ``duration_s`` (s): at least one."""
    return max(1, steps_to_reach(duration_s, time_step_s))


@dataclass(frozen=True)
class TimeStep:
    """The chosen step and the physical times it is measured against (all s)."""

    time_step: float
    rayleigh_times: dict  # type name → T_R
    rayleigh_time_min: float
    hertz_time_min: float  # shortest contact over all pairs: Hertz at max_impact_speed, or Hooke's π/ω
    hertz_pair: str  # which pair gives it
    max_impact_speed: float  # m/s
    automatic: bool

    @property
    def rayleigh_fraction(self) -> float:
        return self.time_step / self.rayleigh_time_min

    @property
    def steps_per_contact(self) -> float:
        return self.hertz_time_min / self.time_step

    def warnings(self) -> list[str]:
        found = []
        if self.rayleigh_fraction > MAX_SAFE_RAYLEIGH_FRACTION:
            found.append(f"unsafe time step: dt = {self.rayleigh_fraction:.3g} T_R exceeds "
                         f"{MAX_SAFE_RAYLEIGH_FRACTION} T_R; lower simulation.rayleigh_fraction "
                         "or simulation.time_step")
        if self.steps_per_contact < MIN_STEPS_PER_CONTACT:
            found.append(f"unsafe time step: a contact at {self.max_impact_speed:.3g} m/s "
                         f"({self.hertz_pair}) lasts only {self.steps_per_contact:.1f} steps "
                         f"(< {MIN_STEPS_PER_CONTACT}); lower the time step")
        return found


def choose_time_step(case: CaseSpec, slots, type_pairs, wall_pairs, type_radius: np.ndarray,
                     impact_speed: float) -> TimeStep:
    """The time step (``simulation.time_step``, or ``rayleigh_fraction`` of the shortest Rayleigh
    time) beside the Rayleigh time of each type and the shortest contact of any pair at
    ``impact_speed`` (m/s): Hertz's, or Hooke's π/ω; a step beyond the Rayleigh time is refused
    unless the case accepts it. ``type_pairs``/``wall_pairs``: :class:`tdem.scene.build.PairTable`."""
    scale = case.simulation["stiffness_scale"]
    type_names = [kind.name for kind in case.particle_types]
    rayleigh = {}
    for index, kind in enumerate(case.particle_types):
        material = case.material(kind.material)
        rayleigh[kind.name] = rayleigh_time(type_radius[index], material.density,
                                            material.youngs_modulus * scale, material.poisson_ratio)
    rayleigh_min = min(rayleigh.values())

    def contact_time(table, a, b):
        if slots.normal == "hooke":
            stiffness, mass = table.hooke_stiffness[a, b], table.effective_mass[a, b]
            return hooke_contact_time(stiffness, hooke_damping(stiffness, table.damping_ratio[a, b], mass), mass)
        return hertz_contact_time(table.effective_mass[a, b], table.effective_radius[a, b],
                                  table.effective_youngs[a, b], impact_speed)

    contact_candidates = []
    wall_names = [wall.name for wall in case.plane_walls] + [mesh.name for mesh in case.mesh_walls]
    for a in range(len(type_names)):
        for b in range(a, len(type_names)):
            contact_candidates.append((contact_time(type_pairs, a, b), f"{type_names[a]}-{type_names[b]}"))
        for w, wall_name in enumerate(wall_names):
            contact_candidates.append((contact_time(wall_pairs, w, a), f"{type_names[a]}-wall {wall_name}"))
    hertz_min, hertz_pair = min(contact_candidates)
    if case.simulation["time_step"] == "auto":
        time_step = case.simulation["rayleigh_fraction"] * rayleigh_min
    else:
        time_step = case.simulation["time_step"]
    step = TimeStep(time_step, rayleigh, rayleigh_min, hertz_min, hertz_pair, impact_speed,
                    case.simulation["time_step"] == "auto")
    if step.rayleigh_fraction > 1.0 and not case.simulation["accept_time_step_beyond_rayleigh_time"]:
        raise CaseError(case.source, "[simulation].time_step",
                        f"{time_step:.6g} s is {step.rayleigh_fraction:.3g} Rayleigh times (T_R = {rayleigh_min:.3g} s): "
                        "a run at this step is unstable. Use at most "
                        f"{MAX_SAFE_RAYLEIGH_FRACTION} T_R ({MAX_SAFE_RAYLEIGH_FRACTION * rayleigh_min:.3g} s), or "
                        "time_step = \"auto\"; set [simulation].accept_time_step_beyond_rayleigh_time = true "
                        "if it is meant (e.g. to see an instability)")
    return step
