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

RNG = np.random.default_rng(11)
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


def random_states():
    overlap = RNG.uniform(1e-8, 1e-5, N)  # m
    normal = RNG.normal(size=(N, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal_speed = RNG.uniform(-1.0, 1.0, N)  # m/s
    tangential = RNG.normal(size=(N, 3))
    tangential -= np.sum(tangential * normal, axis=1, keepdims=True) * normal  # in the contact plane
    return overlap, normal, normal_speed, tangential * RNG.uniform(0.0, 0.5, (N, 1))


def test_the_hertz_normal_force_is_the_closed_form_along_the_normal():
    overlap, normal, normal_speed, _ = random_states()
    result = evaluate_law(ContactSlots(tangential="none"), hertz_parameters(), overlap, normal, normal_speed)
    contact_stiffness = 2.0 * Y_STAR * np.sqrt(R_STAR * overlap)  # S_n = dF/dδ
    damping = -2.0 * math.sqrt(5.0 / 6.0) * BETA * np.sqrt(contact_stiffness * M_STAR)
    elastic, viscous = 4.0 / 3.0 * Y_STAR * math.sqrt(R_STAR) * overlap ** 1.5, -damping * normal_speed
    expected = (elastic + viscous)[:, None] * normal
    scale = (elastic + np.abs(viscous))[:, None]  # the parts, which may nearly cancel
    assert np.all(np.abs(result["force"] - expected) <= 1e-14 * scale)
    assert np.all(result["tangential_force"] == 0.0)


def test_the_mindlin_spring_after_one_step_and_its_coulomb_cap():
    overlap, normal, normal_speed, tangential = random_states()
    dt = 1e-6
    friction = 0.3
    result = evaluate_law(ContactSlots(), hertz_parameters(friction), overlap, normal, normal_speed,
                          tangential_velocity=tangential, time_step=dt)
    root = np.sqrt(R_STAR * overlap)[:, None]
    normal_force = (4.0 / 3.0 * Y_STAR * root[:, 0] * overlap
                    + 2.0 * math.sqrt(5.0 / 6.0) * BETA * np.sqrt(2.0 * Y_STAR * root[:, 0] * M_STAR) * normal_speed)
    spring = -8.0 * G_STAR * root * tangential * dt
    damping = -2.0 * math.sqrt(5.0 / 6.0) * BETA * np.sqrt(8.0 * G_STAR * root * M_STAR)
    sticking = spring - damping * tangential
    limit = friction * np.abs(normal_force)[:, None]
    slides = np.linalg.norm(spring, axis=1, keepdims=True) > limit
    capped = spring * limit / np.maximum(np.linalg.norm(spring, axis=1, keepdims=True), 1e-300)
    expected = np.where(slides, capped, sticking)
    assert 0.1 < slides.mean() < 0.9  # both regimes are exercised
    scale = np.linalg.norm(expected, axis=1, keepdims=True) + 1e-300
    assert np.all(np.abs(result["tangential_force"] - expected) <= 1e-13 * scale)
    # the spring kept: the slid one shortened to the cap, along the slip
    kept = np.where(slides, tangential * dt * (limit / np.maximum(np.linalg.norm(spring, axis=1, keepdims=True), 1e-300)),
                    tangential * dt)
    assert np.allclose(result["history"][:, :3], kept, rtol=1e-13, atol=1e-30)


def test_the_hooke_normal_force_is_linear():
    overlap, normal, normal_speed, _ = random_states()
    stiffness, damping = 2.0e6, 3.0  # N/m, N·s/m
    parameters = {"effective_radius": R_STAR, "normal_stiffness": stiffness, "normal_damping": damping}
    result = evaluate_law(ContactSlots(normal="hooke", tangential="none"), parameters, overlap, normal, normal_speed)
    expected = (stiffness * overlap - damping * normal_speed)[:, None] * normal
    scale = (stiffness * overlap + damping * np.abs(normal_speed))[:, None]
    assert np.all(np.abs(result["force"] - expected) <= 1e-14 * scale)


@pytest.mark.parametrize("spin_scale", [1e-3, 10.0])
def test_the_constant_directional_rolling_torque_opposes_the_spin(spin_scale):
    overlap, normal, normal_speed, _ = random_states()
    spin = RNG.normal(size=(N, 3)) * spin_scale  # rad/s
    rolling_friction = 0.2
    result = evaluate_law(ContactSlots(tangential="none", rolling="cdt"),
                          hertz_parameters(rolling_friction=rolling_friction), overlap, normal, normal_speed, spin=spin)
    stiffness = 4.0 / 3.0 * Y_STAR * np.sqrt(R_STAR * overlap)
    torque = (rolling_friction * stiffness * overlap * R_STAR)[:, None] * spin / np.linalg.norm(spin, axis=1, keepdims=True)
    expected = -(torque - np.sum(torque * normal, axis=1, keepdims=True) * normal)
    scale = np.linalg.norm(torque, axis=1, keepdims=True)
    assert np.all(np.abs(result["rolling_torque"] - expected) <= 1e-13 * scale)
