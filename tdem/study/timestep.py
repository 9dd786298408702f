"""The time-step study (``tdem study timestep``): what a larger time step costs in accuracy.

:func:`timestep_study` sweeps the time step, as a fraction of the Rayleigh time, over the
verification scenes (:mod:`tdem.study.verification`) and measures each against theory: an
elastic head-on impact of two spheres (Hertz contact duration and maximum overlap), a damped
impact on a wall (restitution against the case's coefficient), an oblique sliding impact on a
wall (rebound spin against the Coulomb impulse theory) and a sphere rolling down an incline
(acceleration 5/7 g sin θ). :mod:`tdem.study.report` writes it.
"""
from __future__ import annotations

import math
import time

from tdem.case import STANDARD_GRAVITY
from tdem.run.simulation import Simulation
from tdem.study.verification import hertz_impact_theory, impact_case, incline_case, measure_impact

DEFAULT_FRACTIONS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5)
# the verification scenes of the time-step study
IMPACT_SPEED = 1.0  # m/s, head-on elastic impact of two 10 mm spheres
WALL_IMPACT = {"diameter": 0.02, "speed": 5.0, "restitution": 0.5}  # damped impact on a wall
# oblique sliding impact, with pure Coulomb friction (LIGGGHTS' default tangential damping and
# attractive normal force at e = 0.5 deviate from the impulse theory by 16 % at any step: a
# property of the law, README "Physics"; this study is after the step's error)
OBLIQUE = {"diameter": 0.01, "speed": 2.0, "angle_deg": 70.0, "restitution": 0.5, "friction": 0.3,
           "contact": {"tangential_damping": False, "limit_force": True}}
INCLINE = {"angle_deg": 20.0, "friction": 0.5, "settle_s": 0.01, "measure_s": 0.05}


def relative_error(measured: float, expected: float) -> float:
    return abs(measured - expected) / abs(expected)


def timestep_row(fraction: float) -> dict:
    """Errors against theory of every verification scene at dt = ``fraction`` · T_R, with the
    steps and the wall time of stepping (s, compilation excluded) they took together."""
    row = {"rayleigh_fraction": fraction, "steps": 0, "wall_seconds": 0.0}

    def timed(make, measure):
        sim = Simulation(make())
        start = time.perf_counter()
        value = measure(sim)
        # stepping only: the first launch's compilation is taken out
        row["wall_seconds"] += time.perf_counter() - start - (sim.first_step_seconds or 0.0)
        row["steps"] += sim.step_count
        return sim, value

    sim, result = timed(lambda: impact_case("sphere", speed=IMPACT_SPEED, restitution=1.0,
                                            rayleigh_fraction=fraction), measure_impact)
    theory = hertz_impact_theory(sim)
    row["contact_duration"] = relative_error(result.contact_duration, theory["contact_duration"])
    row["max_overlap"] = relative_error(result.max_overlap, theory["max_overlap"])
    row["steps_per_contact"] = result.steps_in_contact

    wall = WALL_IMPACT
    _, result = timed(lambda: impact_case("wall", diameter=wall["diameter"], speed=wall["speed"],
                                          restitution=wall["restitution"], rayleigh_fraction=fraction),
                      measure_impact)
    row["restitution"] = relative_error(result.velocity_after[0, 2] / -result.velocity_before[0, 2],
                                        wall["restitution"])

    oblique = OBLIQUE
    _, result = timed(lambda: impact_case("wall", diameter=oblique["diameter"], speed=oblique["speed"],
                                          restitution=oblique["restitution"], friction=oblique["friction"],
                                          angle_deg=oblique["angle_deg"], contact=oblique["contact"],
                                          rayleigh_fraction=fraction),
                      measure_impact)
    normal_speed = oblique["speed"] * math.cos(math.radians(oblique["angle_deg"]))
    restitution = result.velocity_after[0, 2] / normal_speed
    impulse_per_mass = oblique["friction"] * (1.0 + restitution) * normal_speed  # sliding throughout
    spin = 5.0 * impulse_per_mass / oblique["diameter"]  # ω' = J r / I = 5 J / (2 m r)
    row["rebound_spin"] = relative_error(result.angular_velocity_after[0, 1], spin)

    incline = INCLINE

    def roll(sim):
        sim.advance(int(incline["settle_s"] / sim.time_step))
        start_time, start_speed = sim.time, sim.particles(["velocity"])["velocity"][0, 0]
        sim.advance(int(incline["measure_s"] / sim.time_step))
        return (sim.particles(["velocity"])["velocity"][0, 0] - start_speed) / (sim.time - start_time)

    _, acceleration = timed(lambda: incline_case(incline["angle_deg"], incline["friction"],
                                                 rayleigh_fraction=fraction), roll)
    row["rolling_acceleration"] = relative_error(
        acceleration, 5.0 / 7.0 * STANDARD_GRAVITY * math.sin(math.radians(incline["angle_deg"])))
    return row


TIMESTEP_QUANTITIES = ("contact_duration", "max_overlap", "restitution", "rebound_spin",
                       "rolling_acceleration")


def timestep_study(fractions=DEFAULT_FRACTIONS) -> dict:
    rows = [timestep_row(float(fraction)) for fraction in sorted(fractions)]
    return {"kind": "timestep", "quantities": list(TIMESTEP_QUANTITIES), "rows": rows}
