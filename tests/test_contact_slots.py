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

from tdem.case import CaseError
from tdem.contact import VACUUM_PERMITTIVITY, ContactSlots, cohesion_force_numpy, hooke_contact_time, \
    hooke_damping, pair_parameters
from tdem.model import hertz_max_overlap
from tdem.simulation import Simulation
from tdem.verification import Material, fine_powder_pour_case, impact_case, incline_case, measure_impact

GRAVITY = 9.81  # m/s², incline_case's
HAMAKER = 1e-19  # J
# a soft grain (700 MPa) keeps the rolling runs short; overlaps stay below 1e-4 of the radius
SOFT_GRAIN = Material(7e8, 0.3, 2700.0)


def relative_error(measured, expected):
    return abs(measured - expected) / abs(expected)


def force_on_first(sim) -> np.ndarray:
    """The force on particle id 0 from the set-up force pass, N."""
    data = sim.particles(["force", "particle_id"])
    return data["force"][np.argsort(data["particle_id"])][0]


# ------------------------------------------------------------------ Hooke
@pytest.mark.parametrize("target, restitution", [("sphere", 1.0), ("sphere", 0.5), ("wall", 0.5)])
def test_hooke_impact_lasts_pi_over_omega_and_rebounds_at_the_restitution(target, restitution):
    sim = Simulation(impact_case(target, speed=1.0, restitution=restitution, rayleigh_fraction=0.02,
                                 contact={"model": "hooke"}))
    assert sim.slots.compiled[0] == "normal:hooke"
    table = sim.model.type_pairs if target == "sphere" else sim.model.wall_pairs
    stiffness, mass = table.hooke_stiffness[0, 0], table.effective_mass[0, 0]
    damping = hooke_damping(stiffness, table.damping_ratio[0, 0], mass)
    measured = measure_impact(sim)
    expected_duration = hooke_contact_time(stiffness, damping, mass)
    if target == "wall":
        rebound = measured.velocity_after[0, 2] / -measured.velocity_before[0, 2]
    else:
        rebound = -(measured.velocity_after[1, 0] - measured.velocity_after[0, 0]) / (
            measured.velocity_before[1, 0] - measured.velocity_before[0, 0])
    print(f"\nHooke {target}, e = {restitution}: {measured.steps_in_contact} steps, contact time "
          f"{100 * (measured.contact_duration / expected_duration - 1):+.3f} %, restitution "
          f"{100 * (rebound / restitution - 1):+.3f} %")
    assert measured.steps_in_contact > 200
    assert relative_error(measured.contact_duration, expected_duration) < 0.005
    assert relative_error(rebound, restitution) < 0.005


def test_hooke_spring_matches_hertz_overlap_at_the_characteristic_speed():
    """LIGGGHTS' k_n = 16/15 sqrt(R*) Y* δ_H^½ is chosen so that an elastic impact at the
    characteristic speed reaches Hertz's maximum overlap δ_H = (15 m* v² / (16 Y* sqrt R*))^⅖:
    the linear spring's v sqrt(m*/k_n) = δ_H exactly."""
    speed = 0.7
    sim = Simulation(impact_case("wall", speed=1.0, contact={"model": "hooke", "characteristic_velocity": speed}))
    table = sim.model.wall_pairs
    hertz = hertz_max_overlap(table.effective_mass[0, 0], table.effective_radius[0, 0],
                              table.effective_youngs[0, 0], speed)
    linear = speed * math.sqrt(table.effective_mass[0, 0] / table.hooke_stiffness[0, 0])
    assert relative_error(linear, hertz) < 1e-12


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
    for _ in range(int(2.0 * stop_time / sim.time_step / 20)):
        sim.advance(20)
        state = sim.particles(["position", "velocity"])
        if state["velocity"][0, 0] <= 1e-3 * speed:
            break
    else:
        pytest.fail("the sphere never stopped")
    print(f"\n{model}: stopped after {state['position'][0, 0]:.6g} m (theory {expected:.6g} m, "
          f"{100 * (state['position'][0, 0] / expected - 1):+.3f} %) at t = {sim.time:.4g} s "
          f"(theory {stop_time:.4g} s)")
    assert relative_error(state["position"][0, 0], expected) < 0.01
    assert relative_error(sim.time, stop_time) < 0.02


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
        # the gap is a difference of 5 mm coordinates: rounding of ~1e-18 m, so 1e-6 of 1 nm is tight
        assert relative_error(force[0], expected) < 1e-6  # toward the other sphere, along +x
        assert abs(force[1]) + abs(force[2]) < 1e-12 * expected
    else:
        expected = HAMAKER * 0.5 * diameter / (6.0 * gap ** 2)
        assert relative_error(-force[2], expected) < 1e-6  # toward the floor


def test_van_der_waals_is_cut_off_beyond_its_range_and_saturates_in_contact():
    near = Simulation(impact_case("sphere", speed=0.0, gap=1e-9, contact={"cohesion": "van_der_waals"},
                                  interaction={"hamaker_constant": HAMAKER}))
    reach = near.slots.reach
    beyond = Simulation(impact_case("sphere", speed=0.0, gap=1.01 * reach, contact={"cohesion": "van_der_waals"},
                                    interaction={"hamaker_constant": HAMAKER}))
    assert np.all(force_on_first(beyond) == 0.0)
    # at the reach the force is COHESION_CUTOFF_FRACTION of its contact value
    at_contact = HAMAKER * 0.0025 / (6.0 * 4e-10 ** 2)
    within = Simulation(impact_case("sphere", speed=0.0, gap=0.99 * reach, contact={"cohesion": "van_der_waals"},
                                    interaction={"hamaker_constant": HAMAKER}))
    assert 0.9e-3 < force_on_first(within)[0] / at_contact < 1.1e-3


def test_electrostatic_pair_force_matches_thesis_equation_7():
    """F = Q² / (16 π ε₀ h²) (1 − h / sqrt(R² + h²)), attracting, for two spheres of charge Q."""
    charge, diameter = 1e-9, 0.002
    radius = 0.5 * diameter
    for gap in (1e-5, 2e-4):
        sim = Simulation(impact_case("sphere", speed=0.0, gap=gap, diameter=diameter, charge=charge,
                                     contact={"cohesion": "electrostatic", "cohesion_range": 1e-3}))
        expected = (charge ** 2 / (16.0 * math.pi * VACUUM_PERMITTIVITY * gap ** 2)
                    * (1.0 - gap / math.sqrt(radius ** 2 + gap ** 2)))
        assert relative_error(force_on_first(sim)[0], expected) < 1e-9


CAPILLARY = {"surface_tension": 0.072, "contact_angle": 20.0, "liquid_bridge_volume": 1e-11}


def test_capillary_bridge_force_follows_willett_and_breaks_at_the_rupture_distance():
    diameter = 0.002
    radius = 0.5 * diameter
    bridge_radius = radius  # 2 R* for equal spheres
    theta = math.radians(CAPILLARY["contact_angle"])
    rupture = (1.0 + 0.5 * theta) * CAPILLARY["liquid_bridge_volume"] ** (1.0 / 3.0)
    for fraction in (0.0, 0.3, 0.99, 1.01):
        gap = fraction * rupture
        sim = Simulation(impact_case("sphere", speed=0.0, gap=gap, diameter=diameter,
                                     contact={"cohesion": "capillary"}, interaction=CAPILLARY))
        assert relative_error(sim.slots.reach, rupture) < 1e-12
        scaled = gap * math.sqrt(bridge_radius / CAPILLARY["liquid_bridge_volume"])
        expected = (2.0 * math.pi * bridge_radius * CAPILLARY["surface_tension"] * math.cos(theta)
                    / (1.0 + 1.05 * scaled + 2.5 * scaled ** 2)) if fraction < 1.0 else 0.0
        assert force_on_first(sim)[0] == pytest.approx(expected, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("energy_ratio", [0.5, 2.0])
def test_capillary_bridge_holds_two_spheres_unless_they_carry_more_than_its_energy(energy_ratio):
    """Two touching spheres separating at speed v escape the bridge only if ½ m* v² exceeds the
    work W = ∫₀^h_c F dh to stretch it to rupture, and then leave at sqrt(v² − 2W/m*)."""
    diameter = 0.002
    sim_probe = Simulation(impact_case("sphere", speed=0.0, gap=0.0, diameter=diameter,
                                       contact={"cohesion": "capillary"}, interaction=CAPILLARY))
    slots, table = sim_probe.slots, sim_probe.model.type_pairs
    parameters = {name: values[0, 0] for name, values in pair_parameters(slots, table).items()}
    gaps = np.linspace(0.0, slots.reach, 20001)[:-1]  # the force is 0 at the rupture distance itself
    forces = cohesion_force_numpy(slots, parameters, gaps)
    work = float(np.sum(0.5 * (forces[1:] + forces[:-1]) * np.diff(gaps)))  # trapezoid rule, J
    mass = table.effective_mass[0, 0]
    speed = math.sqrt(2.0 * energy_ratio * work / mass)
    sim = Simulation(impact_case("sphere", speed=-speed, gap=0.0, diameter=diameter, restitution=0.5,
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
        if widest > 2.0 * slots.reach or (widest > 0.0 and gap <= 0.0):  # escaped, or back in contact
            break
    relative_speed = velocity[1, 0] - velocity[0, 0]
    if energy_ratio < 1.0:
        assert 0.0 < widest < slots.reach and gap <= 0.0  # pulled back before the bridge broke
    else:
        assert widest > slots.reach
        assert relative_error(relative_speed, math.sqrt(speed ** 2 - 2.0 * work / mass)) < 0.01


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


def test_van_der_waals_loosens_a_fine_powder_as_in_thesis_figure_3():
    """Yang et al. (2000), thesis Figure 3: with van der Waals attraction (A = 6.5e-20 J) the
    porosity of a poured bed rises as the size falls below ~100 µm; without it the scaled scene
    packs alike at any size. Measured (360 spheres): φ = 0.537 at 1 mm, 0.332 at 50 µm, and
    0.543 at 50 µm without cohesion."""
    hamaker = 6.5e-20
    coarse = settled_bulk_packing_density(1e-3, hamaker)
    fine = settled_bulk_packing_density(5e-5, hamaker)
    fine_without_cohesion = settled_bulk_packing_density(5e-5, 0.0)
    print(f"\npacking density: 1 mm {coarse:.3f}, 50 µm {fine:.3f}, 50 µm without van der Waals "
          f"{fine_without_cohesion:.3f}")
    assert fine < coarse - 0.1
    assert abs(fine_without_cohesion - coarse) < 0.03


# ------------------------------------------------------------------ what is compiled
def test_a_scene_without_rolling_or_cohesion_compiles_neither():
    sim = Simulation(impact_case("wall", speed=1.0))
    assert sim.forces.slots.compiled == ("normal:hertz", "tangential:history:rescale")
    read = set(sim.forces.type_table.names) | set(sim.forces.wall_table.names)
    assert read == {"effective_radius", "normal_stiffness", "normal_damping", "tangential_stiffness",
                    "tangential_damping", "friction"}
    assert sim.slots.reach == 0.0 and sim.slots.history_size == 3
    assert sim.neighbors.skin == sim.model.skin  # no cohesion range in the cut-off


def test_each_slot_reads_only_its_own_parameters():
    sim = Simulation(impact_case("wall", speed=1.0, contact={"model": "hooke", "rolling": "epsd",
                                                             "cohesion": "van_der_waals"},
                                 interaction={"rolling_friction": 0.1, "hamaker_constant": HAMAKER}))
    assert sim.slots.compiled == ("normal:hooke", "tangential:history:rescale", "rolling:epsd",
                                  "cohesion:van_der_waals")
    assert set(sim.forces.wall_table.names) >= {"rolling_friction", "rolling_damping", "hamaker_constant"}
    assert "charge_product" not in sim.forces.wall_table.names
    assert sim.slots.history_size == 6  # EPSD's rolling spring torque beside the tangential spring
    assert sim.neighbors.skin == pytest.approx(sim.model.skin + sim.slots.reach)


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
    from tdem.verification import lattice_bed_case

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
