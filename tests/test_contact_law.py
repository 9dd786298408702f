"""The contact law itself, over thousands of contact states, against its closed forms
(``tests/law_harness.py`` runs the compiled law on arrays; no scene is built).

- Hertz normal force F_n = 4/3 Y* sqrt(R*) δ^(3/2) − γ_n v_n with LIGGGHTS' damping
  γ_n = −2 sqrt(5/6) β sqrt(2 Y* sqrt(R* δ) m*), along n;
- the Mindlin spring after one step from rest, −k_t v_t dt with k_t = 8 G* sqrt(R* δ), minus
  its dashpot, and capped at μ |F_n| when it slides (no dashpot then);
- Hooke's F_n = k_n δ − γ_n v_n;
- the constant directional rolling torque μ_r k_n δ R* against the spin, its normal part removed.
"""
import math

import numpy as np
import pytest

from law_harness import evaluate_law
from tdem.contact import ContactSlots

SEED = 11  # each test draws its own states from it, whatever runs before it
N = 4000
R_STAR, M_STAR = 2.5e-3, 1.4e-4  # m, kg
Y_STAR, G_STAR = 3.8e10, 1.5e10  # Pa
BETA = math.log(0.5) / math.sqrt(math.log(0.5) ** 2 + math.pi ** 2)


def hertz_parameters(friction=0.5, **more):
    root_five_sixths = math.sqrt(5.0 / 6.0)
    return {"effective_radius": R_STAR, "normal_stiffness": 4.0 / 3.0 * Y_STAR,
            "normal_damping": -2.0 * root_five_sixths * BETA * math.sqrt(2.0 * Y_STAR * M_STAR),
            "tangential_stiffness": 8.0 * G_STAR,
            "tangential_damping": -2.0 * root_five_sixths * BETA * math.sqrt(8.0 * G_STAR * M_STAR),
            "friction": friction, **more}


def random_states(rng):
    overlap = rng.uniform(1e-8, 1e-5, N)  # m
    normal = rng.normal(size=(N, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal_speed = rng.uniform(-1.0, 1.0, N)  # m/s
    tangential = rng.normal(size=(N, 3))
    tangential -= np.sum(tangential * normal, axis=1, keepdims=True) * normal  # in the contact plane
    return overlap, normal, normal_speed, tangential * rng.uniform(0.0, 0.5, (N, 1))


def test_the_hertz_normal_force_is_the_closed_form_along_the_normal():
    overlap, normal, normal_speed, _ = random_states(np.random.default_rng(SEED))
    result = evaluate_law(ContactSlots(tangential="none"), hertz_parameters(), overlap, normal, normal_speed)
    contact_stiffness = 2.0 * Y_STAR * np.sqrt(R_STAR * overlap)  # S_n = dF/dδ
    damping = -2.0 * math.sqrt(5.0 / 6.0) * BETA * np.sqrt(contact_stiffness * M_STAR)
    elastic, viscous = 4.0 / 3.0 * Y_STAR * math.sqrt(R_STAR) * overlap ** 1.5, -damping * normal_speed
    expected = (elastic + viscous)[:, None] * normal
    scale = (elastic + np.abs(viscous))[:, None]  # the parts, which may nearly cancel
    assert np.all(np.abs(result["force"] - expected) <= 3e-15 * scale)  # round-off: measured 4.4e-16
    assert np.all(result["tangential_force"] == 0.0)


def test_the_mindlin_spring_after_one_step_and_its_coulomb_cap():
    overlap, normal, normal_speed, tangential = random_states(np.random.default_rng(SEED))
    dt = 1e-6
    friction = 0.3
    result = evaluate_law(ContactSlots(), hertz_parameters(friction), overlap, normal, normal_speed,
                          tangential_velocity=tangential, time_step=dt)
    root = np.sqrt(R_STAR * overlap)[:, None]
    elastic = 4.0 / 3.0 * Y_STAR * root[:, 0] * overlap
    viscous = 2.0 * math.sqrt(5.0 / 6.0) * BETA * np.sqrt(2.0 * Y_STAR * root[:, 0] * M_STAR) * normal_speed
    normal_force = elastic + viscous
    spring = -8.0 * G_STAR * root * tangential * dt
    damping = -2.0 * math.sqrt(5.0 / 6.0) * BETA * np.sqrt(8.0 * G_STAR * root * M_STAR)
    sticking = spring - damping * tangential
    limit = friction * np.abs(normal_force)[:, None]
    slides = np.linalg.norm(spring, axis=1, keepdims=True) > limit
    capped = spring * limit / np.maximum(np.linalg.norm(spring, axis=1, keepdims=True), 1e-300)
    expected = np.where(slides, capped, sticking)
    assert 0.1 < slides.mean() < 0.9  # both regimes are exercised
    # the parts, which may nearly cancel: the spring and its dashpot when it sticks; when it
    # slides, the cap μ|F_n| of a normal force whose elastic and viscous parts may (it is then
    # their round-off, up to 1.7e-13 of |F_n| in some draws, that the cap carries)
    parts = np.where(slides, friction * (elastic + np.abs(viscous))[:, None],
                     np.linalg.norm(spring, axis=1, keepdims=True) + np.linalg.norm(damping * tangential, axis=1, keepdims=True))
    error = np.max(np.abs(result["tangential_force"] - expected) / parts)
    print(f"\nMindlin spring: largest error {error:.1e} of its parts")
    assert error <= 3e-15  # round-off: measured 4.2e-16
    # the spring kept: the slid one shortened to the cap, along the slip
    kept = np.where(slides, tangential * dt * (limit / np.maximum(np.linalg.norm(spring, axis=1, keepdims=True), 1e-300)),
                    tangential * dt)
    # its length, when slid, is the cap's over k_t: the same parts as the force's
    slip = np.linalg.norm(tangential, axis=1, keepdims=True) * dt
    kept_parts = np.where(slides, slip * parts / np.maximum(np.linalg.norm(spring, axis=1, keepdims=True), 1e-300), slip)
    history_error = np.max(np.abs(result["history"][:, :3] - kept) / kept_parts)
    print(f"spring kept: largest error {history_error:.1e} of its parts")
    assert history_error <= 3e-15  # round-off: measured 4.7e-16


def test_the_hooke_normal_force_is_linear():
    overlap, normal, normal_speed, _ = random_states(np.random.default_rng(SEED))
    stiffness, damping = 2.0e6, 3.0  # N/m, N·s/m
    parameters = {"effective_radius": R_STAR, "normal_stiffness": stiffness, "normal_damping": damping}
    result = evaluate_law(ContactSlots(normal="hooke", tangential="none"), parameters, overlap, normal, normal_speed)
    expected = (stiffness * overlap - damping * normal_speed)[:, None] * normal
    scale = (stiffness * overlap + damping * np.abs(normal_speed))[:, None]
    assert np.all(np.abs(result["force"] - expected) <= 3e-15 * scale)  # round-off: measured 0


@pytest.mark.parametrize("spin_scale", [1e-3, 10.0])
def test_the_constant_directional_rolling_torque_opposes_the_spin(spin_scale):
    rng = np.random.default_rng(SEED)
    overlap, normal, normal_speed, _ = random_states(rng)
    spin = rng.normal(size=(N, 3)) * spin_scale  # rad/s
    rolling_friction = 0.2
    result = evaluate_law(ContactSlots(tangential="none", rolling="cdt"),
                          hertz_parameters(rolling_friction=rolling_friction), overlap, normal, normal_speed, spin=spin)
    stiffness = 4.0 / 3.0 * Y_STAR * np.sqrt(R_STAR * overlap)
    torque = (rolling_friction * stiffness * overlap * R_STAR)[:, None] * spin / np.linalg.norm(spin, axis=1, keepdims=True)
    expected = -(torque - np.sum(torque * normal, axis=1, keepdims=True) * normal)
    scale = np.linalg.norm(torque, axis=1, keepdims=True)
    assert np.all(np.abs(result["rolling_torque"] - expected) <= 3e-15 * scale)  # round-off: measured 3.0e-16
