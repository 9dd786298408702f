"""Single impacts against closed-form solutions (Chung & Ooi 2011 benchmark tests).

At a step that resolves the contact (0.02 T_R, ~300 steps per contact) the solver must match
Hertz theory within 1 %; at the default 0.2 T_R (~30 steps) the error is measured and bounded.
"""
import math

import numpy as np
import pytest

from tdem.simulation import Simulation
from tdem.verification import hertz_impact_theory, impact_case, measure_impact

RESOLVING_FRACTION = 0.02
DEFAULT_FRACTION = 0.2


def relative_error(measured, expected):
    return abs(measured - expected) / abs(expected)


def normal_rebound_ratio(result, target):
    """Measured coefficient of restitution: relative normal speed after / before."""
    if target == "wall":
        return result.velocity_after[0, 2] / -result.velocity_before[0, 2]
    before = result.velocity_before[1, 0] - result.velocity_before[0, 0]
    after = result.velocity_after[1, 0] - result.velocity_after[0, 0]
    return -after / before


@pytest.mark.parametrize("target", ["sphere", "wall"])
def test_elastic_head_on_impact_matches_hertz_theory(target):
    sim = Simulation(impact_case(target, speed=1.0, restitution=1.0,
                                 rayleigh_fraction=RESOLVING_FRACTION))
    theory = hertz_impact_theory(sim)
    measured = measure_impact(sim)
    assert measured.steps_in_contact > 200
    # at 0.02 T_R the largest overlap and force are within 2.3e-6 of Hertz's closed form and the
    # energy within 9e-7 (measured); the duration is counted in whole steps (1/283 of it) against
    # t_c = 2.87 (...)^(1/5), the constant rounded to three figures: 6e-4 measured
    assert relative_error(measured.contact_duration, theory["contact_duration"]) < 2e-3
    assert relative_error(measured.max_overlap, theory["max_overlap"]) < 1e-5
    assert relative_error(measured.max_force, theory["max_force"]) < 1e-5
    assert relative_error(measured.kinetic_energy_after, measured.kinetic_energy_before) < 1e-5


@pytest.mark.parametrize("target", ["sphere", "wall"])
def test_elastic_impact_at_the_default_step_stays_close_to_theory(target):
    sim = Simulation(impact_case(target, speed=1.0, restitution=1.0, rayleigh_fraction=DEFAULT_FRACTION))
    theory = hertz_impact_theory(sim)
    measured = measure_impact(sim)
    errors = {key: relative_error(getattr(measured, key), theory[key])
              for key in ("contact_duration", "max_overlap", "max_force")}
    print(f"\n{target} at {DEFAULT_FRACTION} T_R, {measured.steps_in_contact} steps in contact: "
          + ", ".join(f"{key} error {100 * value:.3f} %" for key, value in errors.items()))
    assert 20 <= measured.steps_in_contact <= 40
    assert all(value < 0.01 for value in errors.values())
    assert relative_error(measured.kinetic_energy_after, measured.kinetic_energy_before) < 1e-3


# (target, diameter of the first sphere, of the second, impact speed m/s): two sizes, 0.1–5 m/s
RESTITUTION_SCENES = [("sphere", 0.01, 0.01, 0.1), ("sphere", 0.01, 0.02, 2.0), ("wall", 0.02, None, 5.0)]


@pytest.mark.parametrize("restitution", [0.15, 0.3, 0.9])
@pytest.mark.parametrize("target, diameter, other, speed", RESTITUTION_SCENES)
def test_measured_restitution_matches_the_input(restitution, target, diameter, other, speed):
    sim = Simulation(impact_case(target, diameter=diameter, other_diameter=other, speed=speed,
                                 restitution=restitution, rayleigh_fraction=RESOLVING_FRACTION))
    measured = normal_rebound_ratio(measure_impact(sim), target)
    assert relative_error(measured, restitution) < 0.01


def test_restitution_error_at_the_default_step_is_bounded():
    """At 0.2 T_R the damped contact lasts ~30 steps; the rebound is measured to be within 3 %
    for e = 0.3 (see README, 'Accuracy at the default time step')."""
    sim = Simulation(impact_case("wall", diameter=0.01, speed=1.0, restitution=0.3,
                                 rayleigh_fraction=DEFAULT_FRACTION))
    measured = normal_rebound_ratio(measure_impact(sim), "wall")
    assert relative_error(measured, 0.3) < 0.03


def oblique_wall_impact(restitution, contact=None):
    """Sphere (d = 10 mm) hits a plane at 2 m/s, 70° from the normal, μ = 0.3. tan 70° = 2.75
    exceeds 7/2 μ (1 + e) (≤ 2.0 for e ≤ 0.9), so it slides throughout, and the rigid-body
    impulse solution is v_t' = v_t − μ (1 + e) v_n, ω' = 5 μ (1 + e) v_n / (2 R) about +y,
    with e the measured normal restitution."""
    friction, speed, angle, diameter = 0.3, 2.0, math.radians(70.0), 0.01
    sim = Simulation(impact_case("wall", diameter=diameter, speed=speed, restitution=restitution,
                                 friction=friction, angle_deg=70.0, contact=contact,
                                 rayleigh_fraction=RESOLVING_FRACTION))
    result = measure_impact(sim)
    normal_speed, tangential_speed = speed * math.cos(angle), speed * math.sin(angle)
    measured_restitution = result.velocity_after[0, 2] / normal_speed
    impulse_per_mass = friction * (1.0 + measured_restitution) * normal_speed
    expected = {"tangential_velocity": tangential_speed - impulse_per_mass,
                "spin": 5.0 * impulse_per_mass / diameter}
    measured = {"tangential_velocity": result.velocity_after[0, 0],
                "spin": result.angular_velocity_after[0, 1]}
    assert abs(result.angular_velocity_after[0, 0]) < 1e-9 * expected["spin"]
    assert abs(result.velocity_after[0, 1]) < 1e-12
    return measured, expected


def test_oblique_sliding_impact_matches_the_impulse_solution():
    """LIGGGHTS' law as it is (tangential damping on, no force limit), weakly damped (e = 0.9)."""
    measured, expected = oblique_wall_impact(0.9)
    for key in expected:
        assert relative_error(measured[key], expected[key]) < 0.01, key


def test_oblique_sliding_impact_with_pure_coulomb_friction_matches_the_impulse_solution():
    """Strongly damped (e = 0.5): with LIGGGHTS' defaults the viscous tangential term acts at
    contact onset beyond μ|F_n| and |F_n| counts the attractive tail, so the spin exceeds the
    impulse solution by ~16 % (README). Without the tangential dashpot and with the normal force
    limited to repulsion, friction is pure Coulomb and the impulse solution holds."""
    measured, expected = oblique_wall_impact(0.5, {"tangential_damping": False, "limit_force": True})
    for key in expected:
        assert relative_error(measured[key], expected[key]) < 0.01, key


def test_frictionless_oblique_impact_keeps_the_tangential_velocity():
    sim = Simulation(impact_case("wall", speed=2.0, restitution=0.5, friction=0.0, angle_deg=45.0,
                                 rayleigh_fraction=RESOLVING_FRACTION))
    result = measure_impact(sim)
    assert result.velocity_after[0, 0] == pytest.approx(result.velocity_before[0, 0], rel=1e-12)
    assert np.allclose(result.angular_velocity_after, 0.0, atol=1e-12)
