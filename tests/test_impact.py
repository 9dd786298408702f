"""Single impacts against closed-form solutions (Chung & Ooi 2011 benchmark tests).

At a step that resolves the contact (0.02 T_R, ~300 steps per contact) the solver must match
Hertz theory to what it measures there (~1e-5); at the default 0.2 T_R (~30 steps) the error is
measured and bounded. The references are written here from the case's inputs (Y*, R*, m* by
hand, the Hertz time constant by quadrature), not read from the package's tables, and the
elastic impacts join two materials (aluminium on steel) so that Y* mixes two moduli.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from tdem.run.simulation import Simulation
from tdem.study.verification import ElasticMaterial, hertz_impact_theory, impact_case, measure_impact

RESOLVING_FRACTION = 0.02
DEFAULT_FRACTION = 0.2
ALUMINIUM = ElasticMaterial(youngs_modulus=7.0e10, poisson_ratio=0.3, density=2700.0)  # the sphere (first sphere)
STEEL = ElasticMaterial(youngs_modulus=2.1e11, poisson_ratio=0.29, density=7850.0)  # the wall, or the second sphere
ELASTIC_DIAMETER, ELASTIC_SPEED = 0.01, 1.0  # m, m/s


def relative_error(measured, expected):
    return abs(measured - expected) / abs(expected)


def normal_rebound_ratio(result, target):
    """Measured coefficient of restitution: relative normal speed after / before."""
    if target == "wall":
        return result.velocity_after[0, 2] / -result.velocity_before[0, 2]
    before = result.velocity_before[1, 0] - result.velocity_before[0, 0]
    after = result.velocity_after[1, 0] - result.velocity_after[0, 0]
    return -after / before


def hertz_time_integral():
    """∫₀¹ dx / √(1 − x^(5/2)) by quadrature, its (1 − x)^(−1/2) end singularity as the weight."""
    def smooth(x):  # √((1 − x) / (1 − x^(5/2))), → √(2/5) at x = 1
        return math.sqrt((1.0 - x) / (1.0 - x ** 2.5)) if x < 1.0 else math.sqrt(0.4)
    value, _ = quad(smooth, 0.0, 1.0, weight="alg", wvar=(0.0, -0.5), epsabs=0.0, epsrel=1e-13)
    return value


def elastic_hertz_reference(target, particle=ALUMINIUM, other=STEEL, diameter=ELASTIC_DIAMETER,
                            speed=ELASTIC_SPEED):
    """Hertz's elastic head-on impact from the scene's inputs alone: a ``particle`` sphere of
    ``diameter`` on a wall of ``other``, or on an equal-sized sphere of ``other`` (at relative
    speed ``speed``). m* δ'' = −4/3 Y* √R* δ^(3/2) gives δ_max = (15 m* v² / (16 Y* √R*))^(2/5),
    F_max = 4/3 Y* √R* δ_max^(3/2) and t_c = 2 (δ_max / v) ∫₀¹ dx / √(1 − x^(5/2))."""
    youngs = 1.0 / ((1.0 - particle.poisson_ratio ** 2) / particle.youngs_modulus
                    + (1.0 - other.poisson_ratio ** 2) / other.youngs_modulus)
    radius = 0.5 * diameter
    mass = particle.density * math.pi / 6.0 * diameter ** 3
    if target == "wall":
        effective_radius, effective_mass = radius, mass
    else:
        other_mass = other.density * math.pi / 6.0 * diameter ** 3
        effective_radius, effective_mass = radius / 2.0, mass * other_mass / (mass + other_mass)
    overlap = (15.0 * effective_mass * speed ** 2 / (16.0 * youngs * math.sqrt(effective_radius))) ** 0.4
    return {"contact_duration": 2.0 * overlap / speed * hertz_time_integral(), "max_overlap": overlap,
            "max_force": 4.0 / 3.0 * youngs * math.sqrt(effective_radius) * overlap ** 1.5,
            "effective_youngs": youngs, "effective_radius": effective_radius, "effective_mass": effective_mass}


def elastic_impact(target, fraction):
    return Simulation(impact_case(target, diameter=ELASTIC_DIAMETER, speed=ELASTIC_SPEED, restitution=1.0,
                                  rayleigh_fraction=fraction, particle=ALUMINIUM, wall=STEEL, other=STEEL))


def test_the_hertz_time_constant_is_the_quadrature_of_its_integral():
    """tdem's t_c = HERTZ_TIME_FACTOR (m*² / (R* Y*² v))^(1/5): the factor is
    2 (15/16)^(2/5) ∫₀¹ dx / √(1 − x^(5/2)) = 2.8683 (not the rounded 2.87)."""
    from tdem.contact.mechanics import HERTZ_TIME_FACTOR

    expected = 2.0 * (15.0 / 16.0) ** 0.4 * hertz_time_integral()
    print(f"\nHertz time factor {HERTZ_TIME_FACTOR!r}, quadrature {expected!r}")
    assert HERTZ_TIME_FACTOR == pytest.approx(expected, rel=4e-15, abs=0)  # round-off: measured 6.2e-16


@pytest.mark.parametrize("target", ["sphere", "wall"])
def test_the_package_hertz_theory_is_the_hand_written_one(target):
    """``hertz_impact_theory`` (from the scene's own tables) equals the reference written here."""
    theory, expected = hertz_impact_theory(elastic_impact(target, RESOLVING_FRACTION)), elastic_hertz_reference(target)
    for key, value in expected.items():
        assert theory[key] == pytest.approx(value, rel=4e-15, abs=0), key  # round-off: measured ≤ 6.7e-16


@pytest.mark.parametrize("target", ["sphere", "wall"])
def test_elastic_head_on_impact_matches_hertz_theory(target):
    sim = elastic_impact(target, RESOLVING_FRACTION)
    theory = elastic_hertz_reference(target)
    measured = measure_impact(sim)
    errors = {key: relative_error(getattr(measured, key), theory[key])
              for key in ("contact_duration", "max_overlap", "max_force")}
    errors["energy"] = relative_error(measured.kinetic_energy_after, measured.kinetic_energy_before)
    print(f"\n{target} at {RESOLVING_FRACTION} T_R, {measured.steps_in_contact} steps in contact: "
          + ", ".join(f"{key} {value:.2e}" for key, value in errors.items()))
    assert measured.steps_in_contact > 200
    # measure_impact interpolates both ends of the contact between steps (the overlap is linear
    # in t there), so the duration is not counted in whole steps; the largest overlap and force
    # are the largest at a step, so they fall up to 1.35 (dt/t_c)² short of the peak (midway
    # between two steps: ½ |δ''| (dt/2)² with |δ''| = 5 I² δ_max / t_c², I = 1.4716). The
    # errors are second order in q = dt/t_c (q² = 1.2e-5 sphere, 1.3e-5 wall here; 100× that at
    # 0.2 T_R), so the tolerances are written in q²:
    assert_hertz_errors(errors, (sim.time_step / theory["contact_duration"]) ** 2, ENERGY_TOLERANCE[RESOLVING_FRACTION])


# The tolerances of the elastic impacts in q² = (dt / t_c)²; measured (sphere, wall):
# duration 0.52 q², 0.52 q² at 0.02 T_R (6.2e-6, 6.7e-6), 0.53 q², 0.53 q² at 0.2 T_R;
# overlap +0.38 q², −0.78 q² (+4.6e-6, −1.0e-5) at 0.02 T_R, −0.25 q², +0.38 q² at 0.2 T_R: the
# sampling's up to −1.35 q² and the solver's own few tenths of q²; the force, F ∝ δ^(3/2), 1.5 ×
# the overlap's (measured so)
HERTZ_TOLERANCE_IN_Q2 = {"contact_duration": 1.0, "max_overlap": 2.0, "max_force": 3.0}
# the energy's error follows no single power of q (×300 and ×1500 for 10× the step), so it is
# held per step: measured 9.5e-7, 3.1e-7 at 0.02 T_R; 2.9e-4, 4.6e-4 at 0.2 T_R
ENERGY_TOLERANCE = {RESOLVING_FRACTION: 3e-6, DEFAULT_FRACTION: 1e-3}


def assert_hertz_errors(errors, q2, energy):
    for key, factor in HERTZ_TOLERANCE_IN_Q2.items():
        assert errors[key] < factor * q2, key
    assert errors["energy"] < energy


@pytest.mark.parametrize("target", ["sphere", "wall"])
def test_elastic_impact_at_the_default_step_stays_close_to_theory(target):
    sim = elastic_impact(target, DEFAULT_FRACTION)
    theory = elastic_hertz_reference(target)
    measured = measure_impact(sim)
    errors = {key: relative_error(getattr(measured, key), theory[key])
              for key in ("contact_duration", "max_overlap", "max_force")}
    errors["energy"] = relative_error(measured.kinetic_energy_after, measured.kinetic_energy_before)
    print(f"\n{target} at {DEFAULT_FRACTION} T_R, {measured.steps_in_contact} steps in contact: "
          + ", ".join(f"{key} error {100 * value:.4f} %" for key, value in errors.items()))
    assert 20 <= measured.steps_in_contact <= 40  # 28 sphere, 27 wall
    assert_hertz_errors(errors, (sim.time_step / theory["contact_duration"]) ** 2, ENERGY_TOLERANCE[DEFAULT_FRACTION])


# (target, diameter of the first sphere, of the second, impact speed m/s): two sizes, 0.1–5 m/s
RESTITUTION_SCENES = [("sphere", 0.01, 0.01, 0.1), ("sphere", 0.01, 0.02, 2.0), ("wall", 0.02, None, 5.0)]
# the rebound's relative error at 0.02 T_R grows with the damping (the dashpot sees the
# half-step velocities of velocity Verlet, first order in the step); by e, measured in the three
# scenes above: e = 0.15: 2.5e-3, 3.7e-3, 4.3e-3; e = 0.3: 1.0e-3, 7.3e-4, 1.6e-3;
# e = 0.9: 2.3e-5, 3.9e-5, 7.4e-5
RESTITUTION_TOLERANCE = {0.15: 8e-3, 0.3: 3e-3, 0.9: 1.5e-4}


@pytest.mark.parametrize("restitution", [0.15, 0.3, 0.9])
@pytest.mark.parametrize("target, diameter, other, speed", RESTITUTION_SCENES)
def test_measured_restitution_matches_the_input(restitution, target, diameter, other, speed):
    sim = Simulation(impact_case(target, diameter=diameter, other_diameter=other, speed=speed,
                                 restitution=restitution, rayleigh_fraction=RESOLVING_FRACTION))
    measured = normal_rebound_ratio(measure_impact(sim), target)
    print(f"\ne = {restitution}, {target} at {speed} m/s: rebound {measured:.6f}, "
          f"error {relative_error(measured, restitution):.2e}")
    assert relative_error(measured, restitution) < RESTITUTION_TOLERANCE[restitution]


DEFAULT_STEP_RESTITUTION_TOLERANCE = 0.015  # e = 0.3 at 0.2 T_R: measured 8.1e-3


def test_restitution_error_at_the_default_step_is_bounded():
    """At 0.2 T_R the damped contact lasts ~30 steps; the rebound of e = 0.3 on a wall (d = 10 mm,
    1 m/s) is measured 0.81 % low (first order in the step: 10× its error at 0.02 T_R)."""
    sim = Simulation(impact_case("wall", diameter=0.01, speed=1.0, restitution=0.3,
                                 rayleigh_fraction=DEFAULT_FRACTION))
    measured = normal_rebound_ratio(measure_impact(sim), "wall")
    print(f"\ne = 0.3 at 0.2 T_R: rebound {measured:.6f}, error {relative_error(measured, 0.3):.2e}")
    assert relative_error(measured, 0.3) < DEFAULT_STEP_RESTITUTION_TOLERANCE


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
    print(f"\noblique, e = {restitution}, {contact}: "
          + ", ".join(f"{key} error {relative_error(measured[key], expected[key]):.2e}" for key in expected))
    # nothing in the scene leaves the x–z plane: no spin about x, no velocity along y (measured 0)
    assert result.angular_velocity_after[0, 0] == 0.0
    assert result.velocity_after[0, 1] == 0.0
    return measured, expected


# (restitution, [contact] keys): the relative errors against the impulse solution the tests allow
OBLIQUE_TOLERANCE = {
    (0.9, None): {"tangential_velocity": 3e-3, "spin": 7e-3},  # measured 1.1e-3, 3.5e-3
    (0.5, (("tangential_damping", False), ("limit_force", True))):
        {"tangential_velocity": 3e-3, "spin": 1e-2},  # measured 1.0e-3, 5.6e-3
}
# LIGGGHTS' law as it is at e = 0.5: where it leaves the impulse solution, measured −3.16 % and
# +16.07 % (v_t', ω'), held to ±0.1 and ±0.3 points
LIGGGHTS_DEFAULT_DEVIATION = {"tangential_velocity": (-0.0316, 0.001), "spin": (0.1607, 0.003)}


def test_oblique_sliding_impact_matches_the_impulse_solution():
    """LIGGGHTS' law as it is (tangential damping on, no force limit), weakly damped (e = 0.9)."""
    measured, expected = oblique_wall_impact(0.9)
    for key in expected:
        assert relative_error(measured[key], expected[key]) < OBLIQUE_TOLERANCE[0.9, None][key], key


def test_strongly_damped_oblique_impact_with_liggghts_defaults_spins_16_percent_beyond_the_impulse_solution():
    """LIGGGHTS' law as it is at e = 0.5: its tangential dashpot acts at contact onset beyond
    μ|F_n| and |F_n| counts the attractive tail of the normal dashpot, so the sphere leaves
    spinning ~16 % faster (and sliding ~3 % slower) than the rigid-body impulse solution: the
    figure docs/verification.md and the physics page give."""
    measured, expected = oblique_wall_impact(0.5)
    for key, (deviation, tolerance) in LIGGGHTS_DEFAULT_DEVIATION.items():
        assert abs(measured[key] / expected[key] - 1.0 - deviation) < tolerance, key


def test_oblique_sliding_impact_with_pure_coulomb_friction_matches_the_impulse_solution():
    """Strongly damped (e = 0.5): with LIGGGHTS' defaults the viscous tangential term acts at
    contact onset beyond μ|F_n| and |F_n| counts the attractive tail, so the spin exceeds the
    impulse solution by ~16 % (the test above). Without the tangential dashpot and with the
    normal force limited to repulsion, friction is pure Coulomb and the impulse solution holds."""
    key_values = (("tangential_damping", False), ("limit_force", True))
    measured, expected = oblique_wall_impact(0.5, dict(key_values))
    for key in expected:
        assert relative_error(measured[key], expected[key]) < OBLIQUE_TOLERANCE[0.5, key_values][key], key


def test_frictionless_oblique_impact_keeps_the_tangential_velocity():
    sim = Simulation(impact_case("wall", speed=2.0, restitution=0.5, friction=0.0, angle_deg=45.0,
                                 rayleigh_fraction=RESOLVING_FRACTION))
    result = measure_impact(sim)
    # no tangential force at all: the tangential velocity is kept and no spin arises, exactly
    # (measured: both differences 0)
    assert result.velocity_after[0, 0] == result.velocity_before[0, 0]
    assert np.all(result.angular_velocity_after == 0.0)
