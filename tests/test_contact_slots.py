"""The optional physics of the contact model, each slot against its closed form, and proof that a
scene compiles only the slots it uses (``tdem.contact``).

Hooke: a damped linear oscillator lasts π/ω and rebounds at exactly e. Rolling resistance of
constant torque M = μ_r F_n R decelerates a rolling sphere at 5/7 μ_r g, so it stops after
7 v₀² / (10 μ_r g). The non-contact forces are read from the force pass of two spheres (or a
sphere and a plane) held at a gap h and compared with the thesis' equations 6 and 7 and Willett's
bridge; a liquid bridge's energy decides whether two separating spheres escape it.
"""
import math

import numpy as np
import pytest

from tdem.case import CaseError, parse_case
from tdem.contact import VACUUM_PERMITTIVITY, ContactSlots, pair_parameters
from tdem.run.simulation import Simulation
from tdem.study.verification import ElasticMaterial, impact_case, incline_case, measure_impact
from scenes import fine_powder_pour_case

GRAVITY = 9.81  # m/s², incline_case's
HAMAKER = 1e-19  # J
# a soft grain (700 MPa) keeps the rolling runs short; overlaps stay below 1e-4 of the radius
SOFT_GRAIN = ElasticMaterial(7e8, 0.3, 2700.0)


def relative_error(measured, expected):
    return abs(measured - expected) / abs(expected)


def by_id(sim, name) -> np.ndarray:
    data = sim.particles([name, "particle_id"])
    return data[name][np.argsort(data["particle_id"])]


def force_on_first(sim) -> np.ndarray:
    """The force on particle id 0 from the set-up force pass, N."""
    data = sim.particles(["force", "particle_id"])
    return data["force"][np.argsort(data["particle_id"])][0]


# ------------------------------------------------------------------ Hooke
@pytest.mark.parametrize("target, restitution", [("sphere", 1.0), ("sphere", 0.5), ("wall", 0.5)])
def test_hooke_impact_lasts_pi_over_omega_and_rebounds_at_the_restitution(target, restitution):
    """The linear spring-dashpot's closed form, from the case's own numbers (not the code's):
    k_n = 16/15 sqrt(R*) Y* (15 m* v_c² / (16 sqrt(R*) Y*))^⅕, γ = −2 β sqrt(m* k_n) with
    β = ln e / sqrt(ln² e + π²), contact time π / sqrt(k_n/m* − γ²/(4 m*²)), rebound e; an
    aluminium sphere on a steel wall or on an equal-sized steel sphere."""
    (youngs, poisson, density), (other_youngs, other_poisson, other_density) = (7e10, 0.3, 2700.0), (2.1e11, 0.29, 7850.0)
    diameter, characteristic_speed = 0.01, 1.0  # m, m/s
    steel = ElasticMaterial(other_youngs, other_poisson, other_density)
    sim = Simulation(impact_case(target, speed=1.0, restitution=restitution, rayleigh_fraction=0.02,
                                 particle=ElasticMaterial(youngs, poisson, density), wall=steel, other=steel,
                                 contact={"model": "hooke", "characteristic_velocity": characteristic_speed}))
    assert sim.slots.compiled[0] == "normal:hooke"
    mass, other_mass = (rho * math.pi * diameter ** 3 / 6.0 for rho in (density, other_density))
    # two equal-sized spheres: R* = r/2, m* = m1 m2/(m1 + m2); a sphere on a wall: R* = r, m* = m
    effective_radius, effective_mass = ((diameter / 4.0, mass * other_mass / (mass + other_mass)) if target == "sphere"
                                        else (diameter / 2.0, mass))
    effective_youngs = 1.0 / ((1.0 - poisson ** 2) / youngs + (1.0 - other_poisson ** 2) / other_youngs)
    stiffness = (16.0 / 15.0 * math.sqrt(effective_radius) * effective_youngs
                 * (15.0 * effective_mass * characteristic_speed ** 2
                    / (16.0 * math.sqrt(effective_radius) * effective_youngs)) ** 0.2)
    beta = math.log(restitution) / math.sqrt(math.log(restitution) ** 2 + math.pi ** 2)
    damping = -2.0 * beta * math.sqrt(effective_mass * stiffness)
    expected_duration = math.pi / math.sqrt(stiffness / effective_mass - damping ** 2 / (4.0 * effective_mass ** 2))
    measured = measure_impact(sim)
    if target == "wall":
        rebound = measured.velocity_after[0, 2] / -measured.velocity_before[0, 2]
    else:
        rebound = -(measured.velocity_after[1, 0] - measured.velocity_after[0, 0]) / (
            measured.velocity_before[1, 0] - measured.velocity_before[0, 0])
    q = sim.time_step / expected_duration
    print(f"\nHooke {target}, e = {restitution}: {measured.steps_in_contact} steps (q = {q:.3e}), contact time "
          f"{relative_error(measured.contact_duration, expected_duration):.2e}, restitution "
          f"{relative_error(rebound, restitution):.2e}")
    assert measured.steps_in_contact > 200
    # measure_impact interpolates the contact's ends between steps, so the duration is not
    # counted in whole steps; the tolerances are written in q = dt / t_c (1/307 to 1/314 here).
    # Elastic, the errors are second order: duration 4.4e-6 (0.41 q²), rebound 5.7e-6 (0.54 q²;
    # 1.23 q² with equal materials). With the dashpot, which sees the half-step velocities of
    # velocity Verlet (as LIGGGHTS'), first order, its coefficient set by where the contact's
    # start falls between steps: duration 1.05e-3, 1.09e-3 (sphere, wall: 0.33 q); rebound
    # 1.05e-3 on the wall (0.32 q), and 6e-6 between the spheres, a cancellation of this scene
    # (with the second sphere of equal, denser or stiffer material: 0.34 q to 0.93 q), so the
    # pair is held to the wall's first-order bound, not to its lucky 6e-6
    elastic = restitution == 1.0
    assert relative_error(measured.contact_duration, expected_duration) < (1.0 * q ** 2 if elastic else 0.7 * q)
    assert relative_error(rebound, restitution) < (2.0 * q ** 2 if elastic else 0.6 * q)


def test_hooke_spring_matches_hertz_overlap_at_the_characteristic_speed():
    """LIGGGHTS' k_n = 16/15 sqrt(R*) Y* δ_H^½ is chosen so that an elastic impact at the
    characteristic speed reaches Hertz's maximum overlap δ_H = (15 m* v² / (16 Y* sqrt R*))^⅖:
    the linear spring's v sqrt(m*/k_n) = δ_H exactly."""
    speed, diameter = 0.7, 0.01  # m/s, m
    aluminium, steel = ElasticMaterial(7e10, 0.3, 2700.0), ElasticMaterial(2.1e11, 0.29, 7850.0)
    sim = Simulation(impact_case("wall", speed=1.0, diameter=diameter, particle=aluminium, wall=steel,
                                 contact={"model": "hooke", "characteristic_velocity": speed}))
    # a sphere on a wall: R* = r, m* = m; Y* from both materials, by hand
    radius, mass = diameter / 2.0, aluminium.density * math.pi * diameter ** 3 / 6.0
    youngs = 1.0 / ((1 - aluminium.poisson_ratio ** 2) / aluminium.youngs_modulus
                    + (1 - steel.poisson_ratio ** 2) / steel.youngs_modulus)
    scaled = 15.0 * mass * speed ** 2 / (16.0 * math.sqrt(radius) * youngs)
    hertz = scaled ** 0.4
    stiffness = sim.scene.wall_pairs.hooke_stiffness[0, 0]
    assert relative_error(stiffness, 16.0 / 15.0 * math.sqrt(radius) * youngs * scaled ** 0.2) < 5e-15  # round-off
    assert relative_error(speed * math.sqrt(mass / stiffness), hertz) < 5e-15  # round-off


# ------------------------------------------------------------------ rolling resistance
@pytest.mark.parametrize("model", ["cdt", "epsd"])
def test_rolling_resistance_stops_a_rolling_sphere_in_the_analytic_distance(model):
    speed, radius, rolling_friction = 0.1, 0.005, 0.2
    sim = Simulation(incline_case(0.0, friction=0.5, restitution=0.5, rayleigh_fraction=0.2,
                                  particle=SOFT_GRAIN, contact={"rolling": model},
                                  interaction={"rolling_friction": rolling_friction},
                                  velocity=(speed, 0.0, 0.0), angular_velocity=(0.0, speed / radius, 0.0)))
    assert f"rolling:{model}" in sim.slots.compiled
    expected = 7.0 * speed ** 2 / (10.0 * rolling_friction * GRAVITY)
    stop_time = speed / (5.0 / 7.0 * rolling_friction * GRAVITY)
    moving = []  # (t, v) every 20 steps while it still rolls
    for _ in range(int(2.0 * stop_time / sim.time_step / 20)):
        sim.advance(20)
        state = sim.particles(["position", "velocity"])
        if state["velocity"][0, 0] <= 1e-3 * speed:
            break
        moving.append((sim.time, state["velocity"][0, 0]))
    else:
        pytest.fail("the sphere never stopped")
    # the stop is seen up to 20 steps (0.3 % of the time) late: the time the speed reaches 0 is
    # extrapolated from the last two samples while it rolled (the deceleration is constant)
    (t0, v0), (t1, v1) = moving[-2], moving[-1]
    stopped_at = t1 + v1 * (t1 - t0) / (v0 - v1)
    distance_error = relative_error(state["position"][0, 0], expected)
    time_error = relative_error(stopped_at, stop_time)
    print(f"\n{model}: stopped after {state['position'][0, 0]:.6g} m (theory {expected:.6g} m, "
          f"{100 * (state['position'][0, 0] / expected - 1):+.3f} %) at t = {stopped_at:.6g} s "
          f"(theory {stop_time:.6g} s, {100 * (stopped_at / stop_time - 1):+.4f} %)")
    assert distance_error < ROLLING_TOLERANCE[model]["distance"]
    assert time_error < ROLLING_TOLERANCE[model]["time"]


# measured (0.2 T_R): CDT +0.251 % and +0.123 %, EPSD −0.0028 % and −0.0038 % (distance, time)
ROLLING_TOLERANCE = {"cdt": {"distance": 5e-3, "time": 3e-3}, "epsd": {"distance": 1e-4, "time": 1.5e-4}}


def test_rolling_resistance_left_at_zero_is_not_compiled():
    sim = Simulation(incline_case(0.0, friction=0.5, contact={"rolling": "cdt"}))
    assert sim.slots.rolling == "none"
    assert not any(part.startswith("rolling") for part in sim.slots.compiled)


# ------------------------------------------------------------------ non-contact forces
@pytest.mark.parametrize("target", ["sphere", "wall"])
@pytest.mark.parametrize("gap", [1e-9, 4e-9])
def test_van_der_waals_force_matches_hamaker(target, gap):
    """Thesis eq. 6, F = A d_p / (24 h²) for equal spheres: A R*/(6 h²), and A r/(6 h²) on a plane."""
    diameter = 0.01
    sim = Simulation(impact_case(target, speed=0.0, gap=gap, diameter=diameter,
                                 contact={"cohesion": "van_der_waals"},
                                 interaction={"hamaker_constant": HAMAKER}))
    force = force_on_first(sim)
    if target == "sphere":
        expected = HAMAKER * diameter / (24.0 * gap ** 2)
        # the gap is a difference of 5 mm coordinates, each rounded to ~4e-19 m: up to ~2e-9 of
        # 1 nm in 1/h² (measured 1.05e-9 between spheres, 6.8e-10 on the plane, at 1 nm)
        assert relative_error(force[0], expected) < 5e-9  # toward the other sphere, along +x
        assert force[1] == 0.0 and force[2] == 0.0  # both on the x axis: measured 0
    else:
        expected = HAMAKER * 0.5 * diameter / (6.0 * gap ** 2)
        assert relative_error(-force[2], expected) < 5e-9  # toward the floor


def test_van_der_waals_is_cut_off_beyond_its_range():
    """The reach is where A R*/(6 h²) falls to 10⁻³ of its contact value (at the minimum
    separation h₀ = 0.4 nm): h₀ √1000 = 12.65 nm; just within it the force is still the closed
    form, just beyond it 0."""
    near = Simulation(impact_case("sphere", speed=0.0, gap=1e-9, contact={"cohesion": "van_der_waals"},
                                  interaction={"hamaker_constant": HAMAKER}))
    reach = near.slots.reach
    minimum_separation, effective_radius = 4e-10, 0.0025  # m: the case's default h₀; R* of two 10 mm spheres
    reach_error = relative_error(reach, minimum_separation * math.sqrt(1e3))
    beyond = Simulation(impact_case("sphere", speed=0.0, gap=1.01 * reach, contact={"cohesion": "van_der_waals"},
                                    interaction={"hamaker_constant": HAMAKER}))
    assert np.all(force_on_first(beyond) == 0.0)
    within = Simulation(impact_case("sphere", speed=0.0, gap=0.99 * reach, contact={"cohesion": "van_der_waals"},
                                    interaction={"hamaker_constant": HAMAKER}))
    expected = HAMAKER * effective_radius / (6.0 * (0.99 * reach) ** 2)
    force_error = relative_error(force_on_first(within)[0], expected)
    print(f"\nreach {reach:.6e} m: {reach_error:.1e} from h0 √1000; force at 0.99 of it {force_error:.1e} "
          "from the closed form")
    assert reach_error < 1e-14  # bisected on a log scale to round-off: measured 0
    # the gap is a difference of 5 mm coordinates (rounding ~1e-18 m of 12.5 nm, twice in 1/h²)
    assert force_error < 1e-9  # measured 1.3e-10


CHARGED_DIAMETER = 0.01  # m
CHARGED_DENSITY = 2700.0  # kg/m³ (ElasticMaterial()'s)


def charged_pair_case(charges, separation, walls=(), position=None, contact=None):
    """Charged spheres (d = 10 mm) at rest, no gravity: two on the x axis ``separation`` (m)
    apart (centres), or one at ``position`` with ``walls``; Coulomb's law out to 0.3 m."""
    from tdem.case import parse_case

    types = [{"name": f"q{k}", "diameter": CHARGED_DIAMETER, "material": "grain", "charge": q}
             for k, q in enumerate(charges)]
    if position is None:
        particles = [{"particle_type": "q0", "positions": [[-0.5 * separation, 0.0, 0.0]]},
                     {"particle_type": "q1", "positions": [[0.5 * separation, 0.0, 0.0]]}]
    else:
        particles = [{"particle_type": "q0", "positions": [list(position)]}]
    raw = {"simulation": {"duration": 1.0, "gravity": [0.0, 0.0, 0.0], "rayleigh_fraction": 0.2,
                          "domain_min": [-0.5, -0.5, -0.5], "domain_max": [0.5, 0.5, 0.5]},
           "contact": {"cohesion": "electrostatic", "cohesion_range": 0.3, **(contact or {})},
           "material": [{"name": "grain", "youngs_modulus": 7e10, "poisson_ratio": 0.3,
                         "density": CHARGED_DENSITY}],
           "interaction": [{"materials": ["grain", "grain"], "restitution": 0.5, "friction": 0.0}],
           "particle_type": types, "wall": list(walls), "particles": particles}
    return parse_case(raw, source="<charged spheres>")


def coulomb_separation_time(start, end, strength, reduced_mass):
    """Time for two charges at rest ``start`` apart (m) to reach ``end`` under F = k/r² (k > 0
    repulsive, < 0 attractive; N·m²), the closed form of the radial Kepler problem, s."""
    scale = math.sqrt(reduced_mass * start ** 3 / (2.0 * abs(strength)))
    x = end / start
    if strength > 0:  # flying apart: r' = sqrt(2k/μ (1/r0 − 1/r))
        return scale * (math.sqrt(x * (x - 1.0)) + math.log(math.sqrt(x) + math.sqrt(x - 1.0)))
    return scale * (math.sqrt(x * (1.0 - x)) + math.acos(math.sqrt(x)))  # falling together


@pytest.mark.parametrize("charges, separation", [((1e-9, 1e-9), 0.02), ((1e-9, -1e-9), 0.03)],
                         ids=["like charges repel", "opposite charges attract"])
def test_two_charges_move_as_coulombs_law_says(charges, separation):
    """Two +1 nC spheres 20 mm apart fly apart and a +1/−1 nC pair 30 mm apart falls together,
    as Coulomb's F = Q_i Q_j / (4π ε₀ r²) integrates: the separation after 0.2 s is the radial
    Kepler closed form's, and the speed the energy's √(2k/μ |1/r₀ − 1/r|)."""
    sim = Simulation(charged_pair_case(charges, separation))
    sim.advance(int(round(0.2 / sim.time_step)))
    position, velocity = (by_id(sim, name) for name in ("position", "velocity"))
    distance = position[1, 0] - position[0, 0]
    strength = charges[0] * charges[1] / (4.0 * math.pi * VACUUM_PERMITTIVITY)
    reduced_mass = 0.5 * CHARGED_DENSITY * math.pi / 6.0 * CHARGED_DIAMETER ** 3
    expected_time = coulomb_separation_time(separation, distance, strength, reduced_mass)
    expected_speed = math.sqrt(2.0 * abs(strength) / reduced_mass * abs(1.0 / separation - 1.0 / distance))
    print(f"\n{charges}: r {separation} → {distance:.6f} m in {sim.time:.6f} s (closed form "
          f"{expected_time:.6f} s), relative speed {velocity[1, 0] - velocity[0, 0]:+.6f} m/s")
    assert (distance > separation) == (strength > 0)
    assert abs(distance - separation) > 0.005 * separation  # it moved far beyond round-off
    # 0.2 s is ~10⁴ steps of 0.2 T_R, on a motion slow beside them: measured 1.4e-12 and 1.3e-12
    assert relative_error(expected_time, sim.time) < 1e-11
    assert relative_error(abs(velocity[1, 0] - velocity[0, 0]), expected_speed) < 1e-11


def test_a_charged_pair_falling_together_runs_to_its_end_under_the_speed_guard(tmp_path):
    """A +1/−1 nC pair 30 mm apart at rest, no gravity: Coulomb's attraction brings them to
    within half a millimetre of touching at 20 mm/s each, beyond the 3 mm/s (3 × 1 mm/s) that the
    speed guard allowed a scene at rest without gravity before it counted such forces. The speed guard counts the energy the compiled-in force can
    supply (k Q² / r at the closest approach), so the run ends "completed", not "unstable"; its
    bound stays above the real speed (found by the energy) and within the ratio of that energy
    to the one actually released."""
    import h5py

    from tdem.scene.bounds import RESTING_SCENE_IMPACT_SPEED, fastest_possible_speed

    charges, separation, closest = (1e-9, -1e-9), 0.03, CHARGED_DIAMETER + 0.0005
    strength = charges[0] * charges[1] / (4.0 * math.pi * VACUUM_PERMITTIVITY)
    reduced_mass = 0.5 * CHARGED_DENSITY * math.pi / 6.0 * CHARGED_DIAMETER ** 3
    case = charged_pair_case(charges, separation)
    duration = coulomb_separation_time(separation, closest, strength, reduced_mass)
    raw = dict(case.resolved)
    raw["simulation"] = dict(raw["simulation"], duration=duration, stop_when_settled=False)
    raw["output"] = {"log_interval": duration / 50}
    sim = Simulation(parse_case(raw))
    sim.run(tmp_path / "run", progress=False)
    with h5py.File(tmp_path / "run" / "run.h5", "r") as h5:
        assert h5["final"].attrs["status"] == "completed"
        speed = np.linalg.norm(h5["final"]["velocity"][()], axis=1)
    each = 0.5 * math.sqrt(2.0 * abs(strength) / reduced_mass * (1.0 / closest - 1.0 / separation))
    assert relative_error(speed.max(), each) < 1e-5  # each sphere has half the relative speed: measured 1.3e-6
    assert speed.max() > sim.case.simulation["max_speed_ratio"] * RESTING_SCENE_IMPACT_SPEED  # once stopped
    bound = fastest_possible_speed(sim.case, sim.scene)
    assert each < bound < 5.0 * each


@pytest.mark.parametrize("wall", ["plane", "mesh"])
def test_a_conducting_wall_attracts_a_charge_by_its_image(wall):
    """A sphere of charge Q at distance D from a conducting wall feels Q² / (16π ε₀ D²) toward
    it (the image charge −Q at 2D; thesis eq. 7's form); a wall not marked conducting, nothing."""
    charge, distance = 2e-9, 0.012
    if wall == "plane":
        surface = {"plane": {"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}}
    else:
        surface = {"builder": "plate", "builder_params": {"corners": [[-0.2, -0.2, 0], [0.2, -0.2, 0],
                                                                      [0.2, 0.2, 0], [-0.2, 0.2, 0]]}}
    forces = []
    for conducting in (True, False):
        walls = [{"name": "floor", "material": "grain", "conducting": conducting, **surface}]
        sim = Simulation(charged_pair_case((charge,), 0.0, walls=walls, position=(0.03, 0.01, distance)))
        forces.append(force_on_first(sim))
    expected = charge ** 2 / (16.0 * math.pi * VACUUM_PERMITTIVITY * distance ** 2)
    assert relative_error(-forces[0][2], expected) < 2e-15  # round-off: measured 2.2e-16
    assert np.allclose(forces[0][:2], 0.0, rtol=0, atol=2e-14 * expected)  # N; round-off: measured 5e-15 of it
    assert np.all(forces[1] == 0.0)


def test_electrostatics_needs_an_explicit_range_and_conducting_walls_need_electrostatics():
    with pytest.raises(CaseError) as error:
        charged_pair_case((1e-9, 1e-9), 0.02, contact={"cohesion_range": "auto"})
    assert error.value.key == "[contact].cohesion_range" and "1/r²" in str(error.value)
    floor = {"name": "floor", "material": "grain", "conducting": True,
             "plane": {"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}}
    with pytest.raises(CaseError) as error:
        charged_pair_case((0.0,), 0.0, walls=[floor], position=(0.0, 0.0, 0.01),
                          contact={"cohesion": "none", "cohesion_range": "auto"})
    assert error.value.key.endswith(".conducting") and 'cohesion = "electrostatic"' in str(error.value)


CAPILLARY = {"surface_tension": 0.072, "contact_angle": 20.0, "liquid_bridge_volume": 1e-11}
# explicit particles may touch to within round-off: this overlap (m) makes two 2 mm spheres touch
TOUCHING_GAP = -1e-15


def willett_force(gap, diameter):
    """Willett et al. (2000) for equal spheres: 2πRγ cos θ / (1 + 1.05 ŝ + 2.5 ŝ²), R = the
    radius, ŝ = h sqrt(R/V), N."""
    radius = 0.5 * diameter
    scaled = gap * math.sqrt(radius / CAPILLARY["liquid_bridge_volume"])
    return (2.0 * math.pi * radius * CAPILLARY["surface_tension"] * math.cos(math.radians(CAPILLARY["contact_angle"]))
            / (1.0 + 1.05 * scaled + 2.5 * scaled ** 2))


def test_a_capillary_bridge_forms_at_contact_follows_willett_and_breaks_at_the_rupture_distance():
    """Approaching spheres feel no bridge before they touch (the bridge forms at contact);
    touching spheres separating fast feel Willett's force at every gap up to h_c = (1 + θ/2) V^⅓
    (to 10⁻⁹), and nothing beyond."""
    diameter = 0.002
    rupture = (1.0 + 0.5 * math.radians(CAPILLARY["contact_angle"])) * CAPILLARY["liquid_bridge_volume"] ** (1 / 3)
    approaching = Simulation(impact_case("sphere", speed=0.5, gap=0.5 * rupture, diameter=diameter,
                                         rayleigh_fraction=0.2, contact={"cohesion": "capillary"},
                                         interaction=CAPILLARY))
    assert relative_error(approaching.slots.reach, rupture) < 5e-15  # round-off: measured 6.4e-16
    while True:
        approaching.advance(1)
        position = by_id(approaching, "position")
        if position[1, 0] - position[0, 0] - diameter <= 0.0:
            break
        assert force_on_first(approaching)[0] == 0.0  # within h_c but not yet touched: no bridge
    separating = Simulation(impact_case("sphere", speed=-2.0, gap=TOUCHING_GAP, diameter=diameter,
                                        restitution=0.5, rayleigh_fraction=0.2, contact={"cohesion": "capillary"},
                                        interaction=CAPILLARY))
    checked = beyond = 0
    for _ in range(5000):
        separating.advance(1)
        position = by_id(separating, "position")
        gap = position[1, 0] - position[0, 0] - diameter
        if gap <= 0.0:
            continue
        if gap < rupture:
            # measured 4.4e-16 (the kernel and this test compute the gap alike); 1e-12 leaves room for
            # a last-bit difference in the 2 mm centre distance, ~1e-13 of the smallest gaps
            assert relative_error(force_on_first(separating)[0], willett_force(gap, diameter)) < 1e-12
            checked += 1
        else:
            assert force_on_first(separating)[0] == 0.0
            beyond += 1
            if beyond > 10:
                break
    assert checked > 20 and beyond > 10


@pytest.mark.parametrize("energy_ratio", [0.5, 2.0])
def test_capillary_bridge_holds_two_spheres_unless_they_carry_more_than_its_energy(energy_ratio):
    """Two touching spheres separating at speed v escape the bridge only if ½ m* v² exceeds the
    work W = ∫₀^h_c F dh to stretch it to rupture, and then leave at sqrt(v² − 2W/m*). W is
    Willett's force (``willett_force``, written here) integrated to h_c = (1 + θ/2) V^⅓."""
    from scipy.integrate import quad

    diameter = 0.002
    rupture = (1.0 + 0.5 * math.radians(CAPILLARY["contact_angle"])) * CAPILLARY["liquid_bridge_volume"] ** (1 / 3)
    work, _ = quad(willett_force, 0.0, rupture, args=(diameter,), epsabs=0.0, epsrel=1e-12)  # J
    mass = 0.5 * ElasticMaterial().density * math.pi / 6.0 * diameter ** 3  # m* of two equal spheres, kg
    speed = math.sqrt(2.0 * energy_ratio * work / mass)
    sim = Simulation(impact_case("sphere", speed=-speed, gap=TOUCHING_GAP, diameter=diameter, restitution=0.5,
                                 rayleigh_fraction=0.2, contact={"cohesion": "capillary"},
                                 interaction=CAPILLARY))
    widest = 0.0
    for _ in range(2000):
        sim.advance(20)
        data = sim.particles(["position", "velocity", "particle_id"])
        order = np.argsort(data["particle_id"])
        position, velocity = data["position"][order], data["velocity"][order]
        gap = position[1, 0] - position[0, 0] - diameter
        widest = max(widest, gap)
        if widest > 2.0 * rupture or (widest > 0.0 and gap <= 0.0):  # escaped, or back in contact
            break
    relative_speed = velocity[1, 0] - velocity[0, 0]
    if energy_ratio < 1.0:
        assert 0.0 < widest < rupture and gap <= 0.0  # pulled back before the bridge broke
    else:
        assert widest > rupture
        escape_error = relative_error(relative_speed, math.sqrt(speed ** 2 - 2.0 * work / mass))
        print(f"\nescape speed {relative_speed:.6f} m/s, {escape_error:.2e} from sqrt(v² − 2W/m*)")
        assert escape_error < 1e-3  # measured 2.6e-4 (the bridge integrated at 0.2 T_R)


def settled_bulk_packing_density(diameter, hamaker_constant):
    """Solid fraction of a settled :func:`fine_powder_pour_case` bed: the spheres' volume over
    the box's floor area times the bed height (the 90th percentile of the centres' heights plus
    a radius)."""
    case = fine_powder_pour_case(diameter, hamaker_constant, layers=10)
    sim = Simulation(case)
    while not sim.is_settled() and sim.time < case.simulation["duration"]:
        sim.advance(1000)
    assert sim.is_settled()
    heights = sim.particles(["position"])["position"][:, 2]
    side = case.plane_walls[2].point[0]
    bed_height = np.percentile(heights, 90) + 0.5 * diameter
    return len(heights) * math.pi / 6.0 * diameter ** 3 / (side ** 2 * bed_height)


def test_van_der_waals_loosens_a_fine_powder_as_yang_et_al_found():
    """Yang et al. (2000)'s trend, as the thesis reproduces it in its Figure 3: with van der
    Waals attraction (A = 6.5e-20 J) the porosity of a poured bed rises as the size falls below
    ~100 µm; without it the scaled scene packs alike at any size. The thesis gives the figure as
    an image only (its text states the trend, no porosity values; /work/shared/reference has no
    table of it), so there is no thesis number to compare with: the test checks the trend.
    Measured (360 spheres, seed 1): φ = 0.536 at 1 mm, 0.332 at 50 µm, and 0.538 at 50 µm
    without cohesion."""
    hamaker = 6.5e-20
    coarse = settled_bulk_packing_density(1e-3, hamaker)
    fine = settled_bulk_packing_density(5e-5, hamaker)
    fine_without_cohesion = settled_bulk_packing_density(5e-5, 0.0)
    print(f"\npacking density: 1 mm {coarse:.3f}, 50 µm {fine:.3f}, 50 µm without van der Waals "
          f"{fine_without_cohesion:.3f}")
    # a trend, not a figure, on one poured bed of 360 spheres each: over seeds 1–4 the loosening
    # is 0.204, 0.214, 0.241, 0.193 (asserted > 0.1) and the scale alone moves φ by 0.002,
    # 0.007, 0.010, 0.007 (asserted < 0.03): the tolerances are the seed spread's, not this
    # seed's figures
    assert fine < coarse - 0.1
    assert abs(fine_without_cohesion - coarse) < 0.03


# ------------------------------------------------------------------ what is compiled
def test_a_scene_without_rolling_or_cohesion_compiles_neither():
    sim = Simulation(impact_case("wall", speed=1.0))
    assert sim.forces.slots.compiled == ("normal:hertz", "tangential:history:rescale")
    read = set(sim.forces.names)
    assert read == {"effective_radius", "normal_stiffness", "normal_damping", "tangential_stiffness",
                    "tangential_damping", "friction"}
    assert sim.slots.reach == 0.0 and sim.slots.history_size == 3
    assert sim.neighbors.skin == sim.scene.skin  # no cohesion range in the cut-off


def test_each_slot_reads_only_its_own_parameters():
    sim = Simulation(impact_case("wall", speed=1.0, contact={"model": "hooke", "rolling": "epsd",
                                                             "cohesion": "van_der_waals"},
                                 interaction={"rolling_friction": 0.1, "hamaker_constant": HAMAKER}))
    assert sim.slots.compiled == ("normal:hooke", "tangential:history:rescale", "rolling:epsd",
                                  "cohesion:van_der_waals")
    assert set(sim.forces.names) >= {"rolling_friction", "rolling_damping", "hamaker_constant"}
    assert "coulomb_constant" not in sim.forces.names
    assert sim.slots.history_size == 6  # EPSD's rolling spring torque beside the tangential spring
    assert sim.neighbors.skin == sim.scene.skin + sim.slots.reach  # the same sum (measured equal)


def test_every_registered_choice_is_complete():
    """The contact registry's entries are the whole story of a slot choice: the case accepts
    exactly its case values, every case key it names exists in its table, every parameter it
    reads is computed, and its history parts sit after the tangential spring in slot order."""
    from tdem.case import schema as case_module
    from tdem.contact import registry
    from tdem.scene import build_scene

    tables = {registry.INTERACTION: case_module.INTERACTION_KEYS, registry.PARTICLE_TYPE:
              case_module.PARTICLE_TYPE_KEYS, registry.WALL: case_module.WALL_KEYS}
    table = build_scene(impact_case("wall")).type_pairs
    for slot in registry.SLOTS:
        key = case_module.CONTACT_KEYS[registry.CASE_KEY[slot]]
        assert key.kind == registry.case_values(slot) and key.default == registry.case_values(slot)[0]
        for entry in registry.choices(slot):
            assert all(name in tables[where] for where, name in entry.case_keys), entry
            slots = ContactSlots(**{slot: entry.name}, reach=1.0 if slot == "cohesion" and entry.name != "none"
                                 else 0.0)
            assert set(entry.parameters) <= set(pair_parameters(slots, table)), entry
            columns = [column for part in slots.history_parts for column in range(part[1], part[2])]
            assert columns == list(range(slots.history_size))
            assert slots.history_size == 3 + sum(size for _, size in entry.history)


@pytest.mark.parametrize("contact, extra, key", [
    ({}, {"rolling_friction": 0.1}, "rolling_friction"),
    ({"rolling": "cdt"}, {"rolling_friction": 0.1, "rolling_viscous_damping": 0.3}, "rolling_viscous_damping"),
    ({}, {"hamaker_constant": 1e-20}, "hamaker_constant"),
    ({"cohesion": "van_der_waals"}, {"surface_tension": 0.07}, "surface_tension"),
    ({"cohesion": "capillary"}, {"surface_tension": 0.07}, "liquid_bridge_volume"),
])
def test_a_parameter_of_a_slot_left_out_is_refused_naming_the_key(contact, extra, key):
    with pytest.raises(CaseError) as error:
        impact_case("wall", contact=contact, interaction=extra)
    assert key in error.value.key
    assert "[contact]" in error.value.reason or "needs" in error.value.reason


def test_a_charge_without_the_electrostatic_slot_is_refused():
    with pytest.raises(CaseError) as error:
        impact_case("sphere", charge=1e-9)
    assert error.value.key.endswith(".charge")


def test_the_epsd_rolling_springs_survive_a_snapshot_and_restore():
    """EPSD's rolling spring torque is contact history (pairs and walls): a run restored from a
    snapshot continues bit-identically to the run that wrote it."""
    from tdem.case import parse_case
    from scenes import lattice_bed_case

    bed = lattice_bed_case("fcc", columns=3, layers=3, particle=SOFT_GRAIN, wall=SOFT_GRAIN)
    raw = dict(bed.resolved)
    raw["contact"] = {**raw["contact"], "rolling": "epsd"}
    raw["interaction"] = [{**entry, "rolling_friction": 0.1, "rolling_viscous_damping": 0.3}
                          for entry in raw["interaction"]]
    case = parse_case(raw, source="<epsd bed>")
    sim = Simulation(case)
    sim.advance(300)
    data = sim.snapshot_data()
    snapshot = {**{key: value for key, value in data.items() if key not in ("extra", "attrs")},
                **data["extra"], **data["attrs"], "step": sim.step_count}
    assert np.any(snapshot["contact_rolling_torque"] != 0.0) and np.any(snapshot["wall_rolling_torque"] != 0.0)
    twin = Simulation(case)
    twin.restore(snapshot)
    sim.advance(200)
    twin.advance(200)
    ours, theirs = sim.snapshot_data(), twin.snapshot_data()
    for key in ("position", "velocity", "angular_velocity"):
        assert np.array_equal(ours[key], theirs[key]), key
    def by_pair(snapshot):  # the pairs in memory order, which a restore may change
        order = np.lexsort(snapshot["extra"]["contact_pair_id"].T)
        return snapshot["extra"]["contact_rolling_torque"][order]
    assert np.array_equal(by_pair(ours), by_pair(theirs))


# ------------------------------------------------------------------ tangential history rule
def spring_after_rigid_rotation(history_rotation: str, steps: int, start) -> tuple[np.ndarray, np.ndarray]:
    """Apply the compiled law to a contact that turns rigidly about z by one revolution in
    ``steps`` steps with no slip (a touching pair spinning as one body, or a sphere rolling round
    a fixed one: the contact point does not slide, only the contact plane turns), the normal
    starting along x and the spring at ``start`` (m; tangent to it). Returns the spring after
    each step (N, 3) and the normals (N, 3)."""
    from tdem.backend.taichi_api import ti

    from tdem.contact.laws import make_contact_law

    slots = ContactSlots(history_rotation=history_rotation)
    law = make_contact_law(slots)
    parameters = ti.types.struct(**{name: ti.f64 for name in slots.parameter_names})
    springs = ti.Vector.field(3, ti.f64, shape=steps)
    normals = ti.Vector.field(3, ti.f64, shape=steps)
    turn_per_step = 2.0 * math.pi / steps

    @ti.kernel
    def turn(first: ti.types.vector(3, ti.f64)):
        pair = parameters(effective_radius=0.0025, normal_stiffness=1e9, normal_damping=0.0,
                          tangential_stiffness=1e9, tangential_damping=0.0, friction=1e3)
        history = first
        zero = ti.Vector([0.0, 0.0, 0.0], dt=ti.f64)
        ti.loop_config(serialize=True)
        for step in range(steps):
            angle = (step + 1) * turn_per_step
            normal = ti.Vector([ti.cos(angle), ti.sin(angle), 0.0], dt=ti.f64)
            _, _, _, history = law(1e-6, normal, 0.0, zero, zero, pair, history, 1e-6)
            springs[step] = history
            normals[step] = normal

    turn(ti.Vector(list(start), dt=ti.f64))
    return springs.to_numpy(), normals.to_numpy()


def test_a_rigidly_turning_contact_keeps_its_friction_force_with_rescale_and_loses_it_with_project():
    """A contact that turns rigidly must carry its friction force round with it unchanged
    (objectivity). With the spring in the plane of turning (a spinning pair, a sphere rolling
    round another), "rescale" (tdem's default, the thesis scenes') does so to round-off over a
    whole revolution, always along the turned tangent; "project" (LIGGGHTS 3.8) shrinks it by
    cos(turn) every step, to cos(2π/N)^N = 0.9902 after a revolution of N = 2000 steps."""
    steps, start = 2000, np.array([0.0, 1e-6, 0.0])
    springs, normals = spring_after_rigid_rotation("rescale", steps, start)
    tangents = np.stack([-normals[:, 1], normals[:, 0], np.zeros(len(normals))], axis=1)
    assert np.allclose(np.sum(springs * tangents, axis=1), 1e-6, rtol=3e-13, atol=0)  # round-off: 6.2e-14
    assert np.allclose(np.sum(springs * normals, axis=1), 0.0, rtol=0, atol=1e-21)  # m; round-off: 2.1e-22
    projected, _ = spring_after_rigid_rotation("project", steps, start)
    shrink = math.cos(2.0 * math.pi / steps) ** steps
    print(f"\none revolution in {steps} steps: rescale keeps the spring to "
          f"{np.abs(np.linalg.norm(springs[-1]) / 1e-6 - 1):.1e}; project leaves "
          f"{np.linalg.norm(projected[-1]) / 1e-6:.6f} of it (cos^N: {shrink:.6f})")
    assert relative_error(np.linalg.norm(projected[-1]), 1e-6 * shrink) < 5e-13  # 2000 steps' round-off: 9.4e-14


def test_with_a_spring_along_the_turning_axis_both_rules_err_at_first_order_in_the_step():
    """A spring with a part along the axis of turning (a pair spinning about its line's normal
    while sheared sideways): "rescale" keeps its length exactly but tilts it toward the axis,
    "project" keeps the axial part but shrinks the rest; neither is exact, and both errors halve
    when the step halves (first order in ω dt: both converge to the objective answer)."""
    start = np.array([0.0, 1e-6, 1e-6])
    errors = {}
    for rule in ("rescale", "project"):
        for steps in (1000, 2000):
            springs, _ = spring_after_rigid_rotation(rule, steps, start)
            errors[rule, steps] = np.linalg.norm(springs[-1] - start) / np.linalg.norm(start)
        springs, _ = spring_after_rigid_rotation(rule, 1000, start)
        if rule == "rescale":
            assert relative_error(np.linalg.norm(springs[-1]), np.linalg.norm(start)) < 5e-15  # round-off: 6.0e-16
        else:
            assert springs[-1][2] == 1e-6  # exactly: the normals have no part along z (measured so)
    print("\nerror after one revolution, 1000 / 2000 steps: "
          + ", ".join(f"{rule} {errors[rule, 1000]:.2e} / {errors[rule, 2000]:.2e}" for rule in ("rescale", "project")))
    for rule in ("rescale", "project"):
        assert 1e-4 < errors[rule, 1000] < 0.05
        # first order, but not only: the ratio is 2 to 4.9e-3 (measured, the larger of the two rules)
        assert errors[rule, 1000] / errors[rule, 2000] == pytest.approx(2.0, rel=0.01, abs=0)


def test_the_set_up_force_pass_does_not_advance_the_springs():
    """At t = 0 the force pass only evaluates (LIGGGHTS' set-up runs with shearupdate = 0): a
    sphere pressed 1 µm into a plane and sliding along it at 0.1 m/s starts with the dashpot's
    tangential force −γ_t v_t alone, and an unstretched spring."""
    aluminium, steel = ElasticMaterial(7e10, 0.3, 2700.0), ElasticMaterial(2.1e11, 0.29, 7850.0)
    diameter, overlap, restitution = 0.01, 1e-6, 0.5  # m, m, 1
    sim = Simulation(impact_case("wall", speed=0.1, angle_deg=90.0, gap=-overlap, restitution=restitution,
                                 friction=0.5, diameter=diameter, particle=aluminium, wall=steel))
    # LIGGGHTS' γ_t = 2 sqrt(5/6) |β| sqrt(k_t m*), k_t = 8 G* sqrt(R* δ), by hand: R* = r, m* = m
    radius, mass = diameter / 2.0, aluminium.density * math.pi * diameter ** 3 / 6.0
    shear = 1.0 / sum(2.0 * (2.0 - m.poisson_ratio) * (1.0 + m.poisson_ratio) / m.youngs_modulus
                      for m in (aluminium, steel))
    beta = math.log(restitution) / math.sqrt(math.log(restitution) ** 2 + math.pi ** 2)
    damping = 2.0 * math.sqrt(5.0 / 6.0) * abs(beta) * math.sqrt(8.0 * shear * math.sqrt(radius * overlap) * mass)
    force = force_on_first(sim)
    assert force[0] == pytest.approx(-damping * 0.1, rel=3e-13, abs=0)  # round-off: measured 3.3e-14
    assert np.all(sim.state.wall_history.to_numpy()[0] == 0.0)
