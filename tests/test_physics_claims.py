"""The claims of docs/guide/physics.md that no other test held the code to, each against a closed
form written here from first principles (SI units throughout: m, kg, s, N, J, C).

- Cohesion acts in contact: van der Waals at its minimum separation h₀, the liquid bridge at
  h = 0, Coulomb's law at the centre distance, added to the Hertz force.
- The Coulomb limit of the tangential spring is μ times the contact normal force (Hertz and its
  dashpot) alone, whatever the cohesion.
- A liquid bridge between unequal spheres has R = 2R* (the harmonic mean radius); against a wall
  R* = r, so it pulls with 4π r γ cos θ.
- CDT and EPSD rolling resistance between two unequal spheres use the pair's R* (and EPSD's
  dashpot the pair's reduced I_r).
- Coulomb's law is cut off at ``cohesion_range``: felt just inside it, exactly zero beyond.
- The Rayleigh time T_R = π R √(ρ/G)/(0.1631 ν + 0.8766) per type, the automatic step
  ``rayleigh_fraction`` × the smallest, and the approximation against the exact Rayleigh wave.
- A tangential spring is deleted when its contact ends (pairs and walls) and a new contact
  starts from none.

Signs as the guide's: n points from j to i, δ is the overlap; in the two-sphere scenes of
:func:`tdem.study.verification.impact_case` particle 0 sits at −x and particle 1 at +x, so n = −x̂ for
particle 0 and a force pulling it toward particle 1 is along +x.
"""
import copy
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from tdem.case import parse_case
from tdem.contact import ContactSlots
from tdem.scene import build_scene
from tdem.run.simulation import Simulation
from tdem.study.verification import ElasticMaterial, case_dict, impact_case, material_entry
from law_harness import evaluate_law

# a glass-like grain: Young's modulus (Pa), Poisson's ratio, density (kg/m³)
YOUNGS, POISSON, DENSITY = 7e10, 0.3, 2700.0
GRAIN = ElasticMaterial(YOUNGS, POISSON, DENSITY)
VACUUM_PERMITTIVITY = 8.8541878128e-12  # ε₀, F/m (CODATA 2018)
HAMAKER = 1e-19  # A, J
MINIMUM_SEPARATION = 4e-10  # h₀, m: the documented default of [[interaction]] minimum_separation
SURFACE_TENSION = 0.072  # γ, N/m (water)
CONTACT_ANGLE_DEG = 20.0  # θ
BRIDGE_VOLUME = 1e-11  # V, m³
CAPILLARY = {"surface_tension": SURFACE_TENSION, "contact_angle": CONTACT_ANGLE_DEG,
             "liquid_bridge_volume": BRIDGE_VOLUME}


# ------------------------------------------------------------------ closed forms
def effective_youngs(youngs=YOUNGS, poisson=POISSON):
    """Y* of two bodies of the same material: 1/(2 (1 − ν²)/E), Pa."""
    return 1.0 / (2.0 * (1.0 - poisson ** 2) / youngs)


def harmonic_radius(r_i, r_j):
    """R* = r_i r_j / (r_i + r_j), m."""
    return r_i * r_j / (r_i + r_j)


def hertz_force(effective_radius, overlap, effective_youngs_modulus):
    """Hertz's elastic normal force 4/3 Y* √(R* δ) δ, N."""
    return 4.0 / 3.0 * effective_youngs_modulus * math.sqrt(effective_radius * overlap) * overlap


def sphere_mass(radius, density=DENSITY):
    return 4.0 / 3.0 * math.pi * radius ** 3 * density


def coulomb_force(charge_i, charge_j, distance):
    """Q_i Q_j / (4π ε₀ d²), N (repulsive when positive)."""
    return charge_i * charge_j / (4.0 * math.pi * VACUUM_PERMITTIVITY * distance ** 2)


def capillary_contact_force(bridge_radius):
    """Willett's bridge at h = 0: 2π R γ cos θ, N."""
    return 2.0 * math.pi * bridge_radius * SURFACE_TENSION * math.cos(math.radians(CONTACT_ANGLE_DEG))


def by_id(sim, name) -> np.ndarray:
    data = sim.particles([name, "particle_id"])
    return data[name][np.argsort(data["particle_id"])]


def pair_overlap(sim, r_0, r_1) -> float:
    """The overlap of particles 0 and 1 as the engine holds their positions, m."""
    position = by_id(sim, "position")
    return r_0 + r_1 - float(np.linalg.norm(position[1] - position[0]))


def relative_error(measured, expected):
    return abs(measured - expected) / abs(expected)


# ------------------------------------------------------------------ 1. cohesion in contact
@pytest.mark.parametrize("overlap", [1e-9, 1e-8])
def test_van_der_waals_in_contact_is_its_value_at_the_minimum_separation(overlap):
    """Two 10 mm spheres overlapping by δ (1 or 10 nm) at rest: the force on each is Hertz's
    4/3 Y* √(R* δ) δ apart plus A R*/(6 h₀²) together (h₀ = 0.4 nm, the default), R* = r/2;
    the cohesive part does not depend on δ."""
    radius = 0.005
    sim = Simulation(impact_case("sphere", speed=0.0, gap=-overlap, diameter=2.0 * radius, particle=GRAIN,
                                 contact={"cohesion": "van_der_waals"}, interaction={"hamaker_constant": HAMAKER}))
    assert sim.slots.cohesion == "van_der_waals"
    effective_radius = harmonic_radius(radius, radius)
    delta = pair_overlap(sim, radius, radius)
    hertz = hertz_force(effective_radius, delta, effective_youngs())
    cohesion = HAMAKER * effective_radius / (6.0 * MINIMUM_SEPARATION ** 2)
    force = by_id(sim, "force")
    print(f"\nδ = {delta:.3e} m: Hertz {hertz:.4e} N, van der Waals {cohesion:.4e} N, force {force[0, 0]:+.6e} N "
          f"({relative_error(force[0, 0], cohesion - hertz):.1e} off)")
    # measured 0 (δ = 1 nm) and 1.9e-16 (10 nm): round-off
    assert force[0, 0] == pytest.approx(cohesion - hertz, rel=2e-15, abs=0)
    assert np.array_equal(force[1], -force[0])


@pytest.mark.parametrize("r_0, r_1", [(0.001, 0.001), (0.001, 0.003)], ids=["equal 2 mm spheres", "2 and 6 mm"])
def test_a_liquid_bridge_in_contact_is_willetts_force_at_zero_gap_with_twice_the_harmonic_radius(r_0, r_1):
    """Two spheres overlapping by 1 nm: Hertz apart plus 2π R γ cos θ together, R = 2R* =
    2 r_i r_j/(r_i + r_j): r for equal spheres, 1.5 mm for a 2 and a 6 mm sphere (not R* = 0.75 mm,
    nor the mean radius 2 mm)."""
    overlap = 1e-9
    sim = Simulation(impact_case("sphere", speed=0.0, gap=-overlap, diameter=2.0 * r_0, other_diameter=2.0 * r_1,
                                 particle=GRAIN, contact={"cohesion": "capillary"}, interaction=CAPILLARY))
    effective_radius = harmonic_radius(r_0, r_1)
    delta = pair_overlap(sim, r_0, r_1)
    hertz = hertz_force(effective_radius, delta, effective_youngs())
    bridge = capillary_contact_force(2.0 * effective_radius)
    force = by_id(sim, "force")
    print(f"\nHertz {hertz:.4e} N, bridge {bridge:.4e} N: {relative_error(force[0, 0], bridge - hertz):.1e} off")
    assert force[0, 0] == pytest.approx(bridge - hertz, rel=2e-15, abs=0)  # measured 0 (a few ulp allowed)


# Coulomb's force must be comparable with Hertz's at an overlap large enough that the centre
# distance differs from the contact distance by 1 %: a soft grain (10 MPa) and 0.1 µC.
SOFT_GRAIN = ElasticMaterial(1e7, POISSON, DENSITY)
LARGE_CHARGE = 1e-7  # C


def test_coulombs_law_in_contact_is_evaluated_at_the_centre_distance():
    """Two 10 mm spheres of 0.1 µC overlapping by 0.1 mm (1 % of d): the force on each is Hertz
    plus Q²/(4π ε₀ d²) apart, d = 2r − δ the centre distance (at the contact distance 2r it would
    be 2 % weaker)."""
    radius, overlap = 0.005, 1e-4
    sim = Simulation(impact_case("sphere", speed=0.0, gap=-overlap, diameter=2.0 * radius, particle=SOFT_GRAIN,
                                 charge=LARGE_CHARGE, contact={"cohesion": "electrostatic", "cohesion_range": 0.01}))
    delta = pair_overlap(sim, radius, radius)
    hertz = hertz_force(harmonic_radius(radius, radius), delta, effective_youngs(SOFT_GRAIN.youngs_modulus))
    coulomb = coulomb_force(LARGE_CHARGE, LARGE_CHARGE, 2.0 * radius - delta)
    force = by_id(sim, "force")
    print(f"\nHertz {hertz:.4e} N, Coulomb {coulomb:.4e} N: {relative_error(-force[0, 0], hertz + coulomb):.1e} off")
    assert -force[0, 0] == pytest.approx(hertz + coulomb, rel=2e-15, abs=0)  # measured 3.5e-16


# ------------------------------------------------------------------ 3. bridges to walls
def test_van_der_waals_to_a_wall_in_contact_is_the_sphere_plane_value_at_the_minimum_separation():
    """A 10 mm sphere 1 nm into a plane of its own material: Hertz with R* = r pushes it off,
    van der Waals pulls it with A r/(6 h₀²)."""
    radius, overlap = 0.005, 1e-9
    sim = Simulation(impact_case("wall", speed=0.0, gap=-overlap, diameter=2.0 * radius, particle=GRAIN,
                                 wall=GRAIN, contact={"cohesion": "van_der_waals"},
                                 interaction={"hamaker_constant": HAMAKER}))
    delta = radius - float(by_id(sim, "position")[0, 2])
    hertz = hertz_force(radius, delta, effective_youngs())
    cohesion = HAMAKER * radius / (6.0 * MINIMUM_SEPARATION ** 2)
    force = by_id(sim, "force")[0]
    print(f"\nHertz {hertz:.4e} N, van der Waals {cohesion:.4e} N: "
          f"{relative_error(force[2], hertz - cohesion):.1e} off")
    assert force[2] == pytest.approx(hertz - cohesion, rel=2e-15, abs=0)  # measured 0
    assert force[0] == 0.0 and force[1] == 0.0


def test_a_liquid_bridge_to_a_wall_pulls_with_the_sphere_plane_force():
    """A 2 mm sphere 1 nm into a plane of its own material: Hertz with R* = r pushes it off,
    the bridge pulls it with 4π r γ cos θ (R* = r, R = 2R*)."""
    radius, overlap = 0.001, 1e-9
    sim = Simulation(impact_case("wall", speed=0.0, gap=-overlap, diameter=2.0 * radius, particle=GRAIN,
                                 wall=GRAIN, contact={"cohesion": "capillary"}, interaction=CAPILLARY))
    delta = radius - float(by_id(sim, "position")[0, 2])
    hertz = hertz_force(radius, delta, effective_youngs())
    bridge = 4.0 * math.pi * radius * SURFACE_TENSION * math.cos(math.radians(CONTACT_ANGLE_DEG))
    force = by_id(sim, "force")[0]
    print(f"\nHertz {hertz:.4e} N, bridge {bridge:.4e} N: {relative_error(force[2], hertz - bridge):.1e} off")
    assert force[2] == pytest.approx(hertz - bridge, rel=2e-15, abs=0)  # measured 0
    assert force[0] == 0.0 and force[1] == 0.0


# ------------------------------------------------------------------ 5. the electrostatic cut-off
CHARGE = 1e-9  # C
COHESION_RANGE = 0.005  # m, the gap at which Coulomb's law is cut off


@pytest.mark.parametrize("fraction", [0.999, 1.001])
def test_coulombs_law_is_cut_off_at_the_cohesion_range(fraction):
    """Two 1 nC spheres (d = 10 mm) at a gap of 0.999 or 1.001 times ``cohesion_range`` (5 mm):
    inside, Q²/(4π ε₀ (2r + h)²) apart; beyond, exactly nothing, though the pair is still in
    the neighbour list (whose cut-off adds the skin to the range)."""
    radius, gap = 0.005, fraction * COHESION_RANGE
    sim = Simulation(impact_case("sphere", speed=0.0, gap=gap, diameter=2.0 * radius, particle=GRAIN, charge=CHARGE,
                                 contact={"cohesion": "electrostatic", "cohesion_range": COHESION_RANGE}))
    assert sim.slots.reach == COHESION_RANGE
    owner, neighbour, _ = sim.neighbors.pairs_numpy(sim.n_particles)
    assert len(owner) == 2  # the pair is listed (once from each side)
    force = by_id(sim, "force")
    distance = -pair_overlap(sim, radius, radius) + 2.0 * radius
    if fraction < 1.0:
        expected = coulomb_force(CHARGE, CHARGE, distance)
        print(f"\ngap {gap:.4e} m: {-force[0, 0]:.6e} N, Coulomb {expected:.6e} N "
              f"({relative_error(-force[0, 0], expected):.1e} off)")
        assert -force[0, 0] == pytest.approx(expected, rel=2e-15, abs=0)  # measured 1.7e-16
    else:
        assert np.all(force == 0.0)


# ------------------------------------------------------------------ 6. the Rayleigh time
RAYLEIGH_SLOPE, RAYLEIGH_INTERCEPT = 0.1631, 0.8766  # c_R/c_s ≈ 0.1631 ν + 0.8766


def rayleigh_time_closed_form(radius, density, youngs, poisson):
    """T_R = π R √(ρ/G) / (0.1631 ν + 0.8766), G = E / (2 (1 + ν)), s."""
    shear = youngs / (2.0 * (1.0 + poisson))
    return math.pi * radius * math.sqrt(density / shear) / (RAYLEIGH_SLOPE * poisson + RAYLEIGH_INTERCEPT)


def rayleigh_speed_ratio(poisson):
    """The exact c_R/c_s: the root ξ in (0, 1) of Rayleigh's equation
    (2 − ξ²)² = 4 √(1 − ξ²) √(1 − κ² ξ²), κ² = c_s²/c_p² = (1 − 2ν)/(2 (1 − ν))."""
    kappa_squared = (1.0 - 2.0 * poisson) / (2.0 * (1.0 - poisson))

    def rayleigh(xi):
        return (2.0 - xi ** 2) ** 2 - 4.0 * math.sqrt(1.0 - xi ** 2) * math.sqrt(1.0 - kappa_squared * xi ** 2)

    return brentq(rayleigh, 0.5, 1.0 - 1e-12, xtol=1e-15, rtol=1e-15)


def two_type_case(rayleigh_fraction):
    """A 4 mm glass sphere and a 1 mm rubber-like one (E = 10 MPa, ν = 0.45, ρ = 1100 kg/m³),
    apart: the larger glass sphere has the smaller T_R (2.2 µs against 29 µs), so the step is
    set by the material, not by the smallest size. Returns the case and each type's (r, material)."""
    rubber = ElasticMaterial(1e7, 0.45, 1100.0)
    raw = case_dict(1.0, rayleigh_fraction, (0.0, 0.0, 0.0), ([-0.1] * 3, [0.1] * 3),
                    [material_entry("glass", GRAIN), material_entry("rubber", rubber)],
                    [{"materials": ["glass", "glass"], "restitution": 0.5, "friction": 0.3},
                     {"materials": ["glass", "rubber"], "restitution": 0.5, "friction": 0.3},
                     {"materials": ["rubber", "rubber"], "restitution": 0.5, "friction": 0.3}],
                    [{"name": "glass", "diameter": 0.004, "material": "glass"},
                     {"name": "rubber", "diameter": 0.001, "material": "rubber"}], [],
                    [{"particle_type": "glass", "positions": [[-0.01, 0.0, 0.0]]},
                     {"particle_type": "rubber", "positions": [[0.01, 0.0, 0.0]]}])
    return parse_case(raw, source="<two types>"), {"glass": (0.002, GRAIN), "rubber": (0.0005, rubber)}


def test_the_automatic_step_is_the_rayleigh_fraction_of_the_smallest_rayleigh_time():
    fraction = 0.15
    case, types = two_type_case(fraction)
    assert case.simulation["time_step"] == "auto"
    step = build_scene(case).step
    expected = {name: rayleigh_time_closed_form(radius, material.density, material.youngs_modulus,
                                                material.poisson_ratio)
                for name, (radius, material) in types.items()}
    print("\n" + ", ".join(f"T_R {name} {value:.6e} s ({relative_error(step.rayleigh_times[name], value):.1e} off)"
                           for name, value in expected.items()))
    for name, value in expected.items():
        assert step.rayleigh_times[name] == pytest.approx(value, rel=1e-15, abs=0)  # measured 0 (both)
    assert expected["glass"] < expected["rubber"]  # the larger sphere sets the step
    assert step.time_step == pytest.approx(fraction * expected["glass"], rel=1e-15, abs=0)  # measured 0


def test_the_rayleigh_time_approximation_is_within_0_3_percent_of_the_exact_rayleigh_wave():
    """T_R is the time a Rayleigh wave takes over half the sphere's circumference, π R / c_R,
    with c_R/c_s = ξ(ν) the root of Rayleigh's equation and c_s = √(G/ρ); the guide's
    0.1631 ν + 0.8766 is a linear fit of ξ. Over ν in [0, 0.5] it is measured here against the
    exact root; and tdem's T_R of a 4 mm glass sphere against π R / (ξ c_s)."""
    poissons = np.linspace(0.0, 0.5, 501)
    exact = np.array([rayleigh_speed_ratio(nu) for nu in poissons])
    assert rayleigh_speed_ratio(0.25) == pytest.approx(math.sqrt(2.0 - 2.0 / math.sqrt(3.0)), rel=1e-13, abs=0)
    fit = RAYLEIGH_SLOPE * poissons + RAYLEIGH_INTERCEPT
    # T_R ∝ 1/ξ: the fit's relative error in T_R is exact/fit − 1
    errors = exact / fit - 1.0
    worst = float(np.max(np.abs(errors)))
    print(f"\nc_R/c_s: exact {exact[0]:.5f} (ν = 0) … {exact[-1]:.5f} (ν = 0.5); the fit's T_R is off by "
          f"at most {worst:.2e} (at ν = {poissons[np.argmax(np.abs(errors))]:.3f})")
    assert worst < 3.5e-3  # measured 2.96e-3 at ν = 0.5 (2.93e-3 at ν = 0, 2.03e-3 at ν = 0.3)
    case, types = two_type_case(0.15)
    radius, material = types["glass"]
    shear = material.youngs_modulus / (2.0 * (1.0 + material.poisson_ratio))
    wave_speed = rayleigh_speed_ratio(material.poisson_ratio) * math.sqrt(shear / material.density)  # c_R, m/s
    exact_time = math.pi * radius / wave_speed
    tdem_time = build_scene(case).step.rayleigh_times["glass"]
    assert tdem_time == pytest.approx(exact_time, rel=3e-3, abs=0)  # measured 2.03e-3 (ν = 0.3)


# ------------------------------------------------------------------ 2. the friction cap
def shear_modulus_effective(youngs=YOUNGS, poisson=POISSON):
    """G* of two bodies of the same material: 1/(2 · 2 (2 − ν)(1 + ν)/E) (LIGGGHTS' definition), Pa."""
    return 1.0 / (2.0 * 2.0 * (2.0 - poisson) * (1.0 + poisson) / youngs)


def damping_ratio(restitution):
    """β = ln e / √(ln² e + π²)."""
    return math.log(restitution) / math.sqrt(math.log(restitution) ** 2 + math.pi ** 2)


def hertz_law_parameters(effective_radius, effective_mass, restitution, friction):
    """The Hertz–Mindlin parameters the compiled law reads, from Y*, G*, β and m*: its stiffnesses
    per √(R* δ) (kn = 4/3 Y* √(R* δ), kt = 8 G* √(R* δ)) and its dashpots per (R* δ)^¼
    (γ = −2 √(5/6) β √(S m*), Sn = 2 Y* √(R* δ), St = kt)."""
    beta = damping_ratio(restitution)
    youngs, shear = effective_youngs(), shear_modulus_effective()
    return {"effective_radius": effective_radius, "friction": friction,
            "normal_stiffness": 4.0 / 3.0 * youngs, "tangential_stiffness": 8.0 * shear,
            "normal_damping": -2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(2.0 * youngs * effective_mass),
            "tangential_damping": -2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(8.0 * shear * effective_mass)}


# The cohesive slots, each strong (≈10–20 times the contact force below), for two 10 mm glass
# spheres: (slot, its parameters, its contact value in N, attractive positive).
PAIR_RADIUS = 0.005  # m
PAIR_R_STAR = 0.5 * PAIR_RADIUS
FRICTION_OVERLAP = 1e-9  # m
STRONG_HAMAKER = 5e-19  # J
OPPOSITE_CHARGES = (5e-9, -5e-9)  # C
STRONG_COHESION = {
    "van_der_waals": ({"hamaker_constant": STRONG_HAMAKER, "minimum_separation": MINIMUM_SEPARATION},
                      STRONG_HAMAKER * PAIR_R_STAR / (6.0 * MINIMUM_SEPARATION ** 2)),
    "capillary": ({"capillary_force": capillary_contact_force(2.0 * PAIR_R_STAR),
                   "bridge_scale": math.sqrt(2.0 * PAIR_R_STAR / BRIDGE_VOLUME),
                   "rupture_distance": (1.0 + 0.5 * math.radians(CONTACT_ANGLE_DEG)) * BRIDGE_VOLUME ** (1 / 3)},
                  capillary_contact_force(2.0 * PAIR_R_STAR)),
    # in contact: Coulomb's law at the centre distance 2r − δ (attractive: the opposite of its repulsion)
    "electrostatic": ({"coulomb_constant": OPPOSITE_CHARGES[0] * OPPOSITE_CHARGES[1]
                       / (4.0 * math.pi * VACUUM_PERMITTIVITY), "contact_distance": 2.0 * PAIR_RADIUS},
                      -coulomb_force(*OPPOSITE_CHARGES, 2.0 * PAIR_RADIUS - FRICTION_OVERLAP)),
}


@pytest.mark.parametrize("cohesion", sorted(STRONG_COHESION))
def test_the_coulomb_limit_of_the_spring_is_mu_times_the_contact_normal_force_alone(cohesion):
    """Two 10 mm glass spheres (e = 0.5, μ = 0.5) 1 nm into each other, sliding: their spring
    (10 µm, far beyond the limit) is cut to |F_t| = μ |F_n|, F_n = kn δ − γn v_n the Hertz
    force and its dashpot (approaching, at rest, separating, and separating fast enough that F_n
    is attractive), however strong the cohesion that pulls them together besides — not
    μ |F_n − F_cohesion|. The normal force on i is F_n − F_cohesion along n all the same."""
    overlap, friction, restitution, time_step = FRICTION_OVERLAP, 0.5, 0.5, 1e-7
    mass = sphere_mass(PAIR_RADIUS)
    parameters = hertz_law_parameters(PAIR_R_STAR, 0.5 * mass, restitution, friction)
    extra, cohesive = STRONG_COHESION[cohesion]
    parameters.update(extra)
    slots = ContactSlots(cohesion=cohesion, reach=1e-6)
    normal_speeds = np.array([-1e-5, 0.0, 1e-5, 5e-5])  # m/s
    count = len(normal_speeds)
    spring = np.zeros((count, slots.history_size))
    spring[:, 0] = 1e-5  # m, along x
    law = evaluate_law(slots, parameters, np.full(count, overlap), np.array([0.0, 0.0, 1.0]), normal_speeds,
                       tangential_velocity=np.array([0.1, 0.0, 0.0]), history=spring, time_step=time_step)
    # the closed form
    root = math.sqrt(PAIR_R_STAR * overlap)
    youngs, beta = effective_youngs(), damping_ratio(restitution)
    normal_damping = -2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(2.0 * youngs * root * 0.5 * mass)
    contact_normal = 4.0 / 3.0 * youngs * root * overlap - normal_damping * normal_speeds  # N, Fn
    assert contact_normal[-1] < 0.0 < contact_normal[0]
    assert np.all(cohesive > 8.0 * np.abs(contact_normal))  # strong cohesion
    limit = friction * np.abs(contact_normal)
    tangential = law["tangential_force"]
    print(f"\n{cohesion}: F_n {contact_normal} N, cohesion {cohesive:.3e} N, |F_t| / μ|F_n| − 1 = "
          f"{np.linalg.norm(tangential, axis=1) / limit - 1.0}, normal force off by "
          f"{np.abs(law['force'][:, 2] / (contact_normal - cohesive) - 1.0).max():.1e}, spring off by "
          f"{np.abs(law['history'][:, 0] / (limit / (8.0 * shear_modulus_effective() * root)) - 1.0).max():.1e}")
    # measured 5.6e-16 (round-off)
    assert np.allclose(np.linalg.norm(tangential, axis=1), limit, rtol=4e-15, atol=0)
    assert np.all(tangential[:, 0] < 0.0) and np.all(tangential[:, 1:] == 0.0)  # against the spring
    assert np.allclose(law["force"][:, 2], contact_normal - cohesive, rtol=4e-15, atol=0)  # measured 4.4e-16
    # the spring is left at the limit's length, μ |F_n| / kt
    stiffness = 8.0 * shear_modulus_effective() * root
    assert np.allclose(law["history"][:, 0], limit / stiffness, rtol=4e-15, atol=0)  # measured 6.7e-16


# ------------------------------------------------------------------ 4. rolling between two spheres
ROLLING_FRICTION = 0.2  # μ_r
ROLLING_DAMPING = 0.3  # η_r (EPSD)
LARGE_RADIUS, SMALL_RADIUS = 0.005, 0.003  # m
ROLLING_OVERLAP = 1e-6  # m
SPIN_LARGE = (5.0, 20.0, -4.0)  # rad/s, of particle 0 (at −x)
SPIN_SMALL = (-3.0, -10.0, 6.0)  # of particle 1 (at +x)


def spinning_pair(rolling, interaction):
    """A 10 mm and a 6 mm glass sphere 1 µm into each other, at rest but spinning (each spin has
    a part along the line of centres), no tangential dashpot: in the set-up force pass (the
    springs not advanced) the tangential force is nil and each torque is the rolling torque."""
    case = impact_case("sphere", speed=0.0, gap=-ROLLING_OVERLAP, diameter=2.0 * LARGE_RADIUS,
                       other_diameter=2.0 * SMALL_RADIUS, particle=GRAIN, restitution=0.5, friction=0.5,
                       contact={"rolling": rolling, "tangential_damping": False},
                       interaction={"rolling_friction": ROLLING_FRICTION, **interaction})
    raw = copy.deepcopy(case.resolved)
    for block, spin in zip(raw["particles"], (SPIN_LARGE, SPIN_SMALL)):
        block["angular_velocities"] = [list(spin)]
    sim = Simulation(parse_case(raw, source=f"<spinning pair, {rolling}>"))
    assert f"rolling:{rolling}" in sim.slots.compiled
    return sim


def rolling_geometry(sim):
    """(δ, n, ω_rel, ω_rel less its part along n, R*, kn): n from particle 1 to particle 0."""
    position = by_id(sim, "position")
    separation = position[0] - position[1]
    normal = separation / np.linalg.norm(separation)
    overlap = LARGE_RADIUS + SMALL_RADIUS - float(np.linalg.norm(separation))
    relative_spin = np.subtract(SPIN_LARGE, SPIN_SMALL)
    rolling_spin = relative_spin - relative_spin.dot(normal) * normal
    effective_radius = harmonic_radius(LARGE_RADIUS, SMALL_RADIUS)
    stiffness = 4.0 / 3.0 * effective_youngs() * math.sqrt(effective_radius * overlap)  # kn, N/m
    return overlap, normal, relative_spin, rolling_spin, effective_radius, stiffness


def test_cdt_rolling_between_unequal_spheres_uses_the_pairs_effective_radius():
    """M = −μ_r kn δ R* ω_rel/|ω_rel| less its part along n, R* = r_i r_j/(r_i + r_j) = 1.875 mm,
    on particle 0; its opposite on particle 1."""
    sim = spinning_pair("cdt", {})
    overlap, normal, relative_spin, _, effective_radius, stiffness = rolling_geometry(sim)
    torque = -ROLLING_FRICTION * stiffness * overlap * effective_radius * relative_spin / np.linalg.norm(relative_spin)
    torque -= torque.dot(normal) * normal
    measured = by_id(sim, "torque")
    print(f"\nCDT: {measured[0]} N·m, closed form {torque} "
          f"({np.max(np.abs(measured[0] - torque)) / np.linalg.norm(torque):.1e} of |M| apart)")
    scale = float(np.linalg.norm(torque))
    assert np.allclose(measured[0], torque, rtol=0, atol=2e-15 * scale)  # measured 6.7e-17 |M|
    assert np.allclose(measured[1], -torque, rtol=0, atol=2e-15 * scale)
    assert np.all(by_id(sim, "force")[:, 1:] == 0.0)  # no tangential force


def test_epsd_rolling_dashpot_between_unequal_spheres_uses_the_pairs_radius_and_reduced_inertia():
    """Set-up pass (the rolling spring not advanced, so nil): EPSD's torque is its dashpot alone,
    M = −η_r 2 √(I_r kr) ω_t with kr = 2.25 kn μ_r² R*², R* the pair's, and I_r the reduced
    rolling inertia I_0 I_1/(I_0 + I_1) of I = 7/5 m r² about each contact point."""
    sim = spinning_pair("epsd", {"rolling_viscous_damping": ROLLING_DAMPING})
    _, _, _, rolling_spin, effective_radius, stiffness = rolling_geometry(sim)
    inertia = [1.4 * sphere_mass(r) * r ** 2 for r in (LARGE_RADIUS, SMALL_RADIUS)]
    reduced_inertia = inertia[0] * inertia[1] / (inertia[0] + inertia[1])
    rolling_stiffness = 2.25 * stiffness * ROLLING_FRICTION ** 2 * effective_radius ** 2
    torque = -ROLLING_DAMPING * 2.0 * math.sqrt(reduced_inertia * rolling_stiffness) * rolling_spin
    measured = by_id(sim, "torque")
    scale = float(np.linalg.norm(torque))
    print(f"\nEPSD dashpot: {measured[0]} N·m, closed form {torque} "
          f"({np.max(np.abs(measured[0] - torque)) / scale:.1e} of |M| apart)")
    assert np.allclose(measured[0], torque, rtol=0, atol=2e-15 * scale)  # measured 1.1e-16 |M|
    assert np.allclose(measured[1], -torque, rtol=0, atol=2e-15 * scale)


def test_epsd_rolling_spring_between_unequal_spheres_grows_by_kr_and_is_capped_at_mu_r_r_star_fn():
    """The law itself for the 10 mm–6 mm pair (R* = 1.875 mm, δ = 1 µm, e = 0.5): from no spring,
    one step of ω_t leaves the spring kr ω_t dt (kr = 2.25 kn μ_r² R*²) and the torque −(spring +
    η_r 2 √(I_r kr) ω_t); a spring already beyond the limit is cut to μ_r R* |F_n| (|F_n| with the
    dashpot, attractive or not), along itself, and then no dashpot acts."""
    overlap, time_step = ROLLING_OVERLAP, 1e-6
    effective_radius = harmonic_radius(LARGE_RADIUS, SMALL_RADIUS)
    masses = [sphere_mass(r) for r in (LARGE_RADIUS, SMALL_RADIUS)]
    effective_mass = masses[0] * masses[1] / (masses[0] + masses[1])
    inertia = [1.4 * m * r ** 2 for m, r in zip(masses, (LARGE_RADIUS, SMALL_RADIUS))]
    reduced_inertia = inertia[0] * inertia[1] / (inertia[0] + inertia[1])
    parameters = hertz_law_parameters(effective_radius, effective_mass, 0.5, 0.5)
    parameters.update(rolling_friction=ROLLING_FRICTION,
                      rolling_damping=ROLLING_DAMPING * 2.0 * math.sqrt(reduced_inertia))  # η_r 2 √I_r
    slots = ContactSlots(rolling="epsd")
    normal = np.array([-1.0, 0.0, 0.0])
    relative_spin = np.array([[5.0, 2.0, -1.0], [5.0, 2.0, -1.0], [-3.0, 0.0, 4.0], [-3.0, 0.0, 4.0]])  # rad/s
    normal_speeds = np.array([0.0, -1e-3, 0.0, 0.3])  # m/s; the last: the dashpot outpulls the spring
    history = np.zeros((4, slots.history_size))
    history[2:, 3:6] = [[0.0, 1.0, 1.0], [0.0, 1.0, 1.0]]  # N·m: far beyond the limit
    law = evaluate_law(slots, parameters, np.full(4, overlap), normal, normal_speeds, spin=relative_spin,
                       history=history, time_step=time_step)
    root = math.sqrt(effective_radius * overlap)
    stiffness = 4.0 / 3.0 * effective_youngs() * root  # kn, N/m
    rolling_stiffness = 2.25 * stiffness * ROLLING_FRICTION ** 2 * effective_radius ** 2
    rolling_spin = relative_spin - (relative_spin @ normal)[:, None] * normal
    beta = damping_ratio(0.5)
    normal_damping = -2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(2.0 * effective_youngs() * root * effective_mass)
    normal_force = stiffness * overlap - normal_damping * normal_speeds
    assert normal_force[3] < 0.0
    # below the limit: spring kr ω_t dt, torque −(spring + dashpot)
    spring = rolling_stiffness * time_step * rolling_spin[:2]
    dashpot = ROLLING_DAMPING * 2.0 * math.sqrt(reduced_inertia * rolling_stiffness) * rolling_spin[:2]
    assert np.all(np.linalg.norm(spring, axis=1) < ROLLING_FRICTION * effective_radius * np.abs(normal_force[:2]))
    assert np.allclose(law["history"][:2, 3:6], spring, rtol=0, atol=2e-15 * np.abs(spring).max())  # measured 0
    assert np.allclose(law["rolling_torque"][:2], -(spring + dashpot), rtol=0,
                       atol=2e-15 * np.abs(dashpot).max())  # measured 2.3e-16
    # beyond it: the advanced spring cut to μ_r R* |F_n| along itself, no dashpot
    advanced = history[2:, 3:6] + rolling_stiffness * time_step * rolling_spin[2:]
    limit = ROLLING_FRICTION * effective_radius * np.abs(normal_force[2:])
    capped = advanced * (limit / np.linalg.norm(advanced, axis=1))[:, None]
    print(f"\nEPSD: kr = {rolling_stiffness:.4e} N·m, limits {limit} N·m, spring off by "
          f"{np.abs(law['history'][:2, 3:6] - spring).max() / np.abs(spring).max():.1e}, capped off by "
          f"{np.abs(law['history'][2:, 3:6] - capped).max() / limit.min():.1e}, torques off by "
          f"{np.abs(law['rolling_torque'][:2] + spring + dashpot).max() / np.abs(dashpot).max():.1e} and "
          f"{np.abs(law['rolling_torque'][2:] + capped).max() / limit.min():.1e}")
    assert np.allclose(law["history"][2:, 3:6], capped, rtol=0, atol=2e-15 * limit.min())  # measured 0
    assert np.allclose(law["rolling_torque"][2:], -capped, rtol=0, atol=2e-15 * limit.min())  # measured 0


# ------------------------------------------------------------------ 7. springs end with their contacts
SPRING_GRAIN = ElasticMaterial(7e8, POISSON, DENSITY)  # soft: ~20 steps a contact at 0.2 T_R
SPRING_RADIUS = 0.005  # m
SPRING_GAP = 1e-4  # m, between the spheres and between each sphere and its wall at the start
SPRING_SPEED = 0.25  # m/s, each sphere toward the other
SPRING_SPIN = (0.0, 0.0, 20.0)  # rad/s, both: their surfaces slide past each other and the walls
WALL_X = 2.0 * SPRING_RADIUS + 0.5 * SPRING_GAP + SPRING_GAP  # m, the walls at x = ±WALL_X


def spring_case(positions, velocities, spins, walls="plane"):
    """Two soft 10 mm spheres on the x axis between two walls x = ±WALL_X facing each other
    (``walls``: planes, or square triangle-mesh plates 40 mm wide), no gravity, e = 0.9, μ = 0.5:
    each spinning sphere slides on the other and on its wall, sticks, and slides again as the
    contact unloads."""
    sides = (("left", -1.0), ("right", 1.0))
    if walls == "plane":
        surfaces = [{"plane": {"point": [side * WALL_X, 0.0, 0.0], "normal": [-side, 0.0, 0.0]}} for _, side in sides]
    else:
        half = 0.02  # m
        surfaces = [{"builder": "plate", "builder_params": {"corners": [
            [side * WALL_X, -half, -half], [side * WALL_X, half, -half], [side * WALL_X, half, half],
            [side * WALL_X, -half, half]]}} for _, side in sides]
    raw = case_dict(1.0, 0.2, (0.0, 0.0, 0.0), ([-0.03] * 3, [0.03] * 3),
                    [material_entry("grain", SPRING_GRAIN)],
                    [{"materials": ["grain", "grain"], "restitution": 0.9, "friction": 0.5}],
                    [{"name": "ball", "diameter": 2.0 * SPRING_RADIUS, "material": "grain"}],
                    [{"name": name, "material": "grain", **surface} for (name, _), surface in zip(sides, surfaces)],
                    [{"particle_type": "ball", "positions": [list(map(float, p))], "velocities": [list(map(float, v))],
                      "angular_velocities": [list(map(float, w))]} for p, v, w in zip(positions, velocities, spins)])
    return parse_case(raw, source=f"<two spheres between two {walls} walls>")


def contact_histories(sim):
    """The engine's tangential springs (m) by particle id: the pair's, from the neighbour list
    (``sim.neighbors.pairs``; zero if the pair is not listed), and every wall contact's of each
    particle (n, places, 3): its plane walls' (``sim.state.wall_history``) then its mesh contacts'
    (``sim.state.mesh_history``)."""
    ids = sim.state.to_numpy(["particle_id"])["particle_id"]
    row, neighbour, history = sim.neighbors.pairs_numpy(sim.n_particles)
    pair = np.zeros(3)
    for r, j, h in zip(row, neighbour, history):
        if ids[r] == 0 and ids[j] == 1:
            pair = h[:3].copy()
    order, n = np.argsort(ids), sim.n_particles
    # of the plane walls the scene's own (an engine taken from the pool may have room for more)
    planes = sim.state.wall_history.to_numpy()[:n, :sim.scene.n_plane_walls][order]
    walls = np.concatenate([planes, sim.state.mesh_history.to_numpy()[:n][order]], axis=1)[:, :, :3]
    return pair, walls


def springs_of_the_contacts(sim) -> np.ndarray:
    """The length of the spring (m) of the pair, sphere 0's wall contact and sphere 1's."""
    pair, walls = contact_histories(sim)
    return np.array([np.linalg.norm(pair), *np.linalg.norm(walls, axis=2).max(axis=1)])


def kinematics(sim) -> dict:
    """Positions, velocities, spins, forces and torques by particle id."""
    data = sim.particles(["position", "velocity", "angular_velocity", "force", "torque", "particle_id"])
    order = np.argsort(data.pop("particle_id"))
    return {name: values[order] for name, values in data.items()}


def contact_overlaps(position):
    """Overlaps (m) of the pair, sphere 0 with the left wall, sphere 1 with the right wall."""
    x = position[:, 0]
    return np.array([2.0 * SPRING_RADIUS - (x[1] - x[0]), SPRING_RADIUS - (x[0] + WALL_X),
                     SPRING_RADIUS - (WALL_X - x[1])])


@pytest.mark.parametrize("walls", ["plane", "mesh"])
def test_a_tangential_spring_is_deleted_when_its_contact_ends_and_a_new_contact_starts_without_one(walls):
    """Two spinning spheres collide, separate, bounce off their walls (planes or triangle
    meshes) and collide again. Each contact (the pair, each sphere with its wall) builds a
    tangential spring, and the step it ends its history in the engine's storage
    (``sim.neighbors.pairs``, ``sim.state.wall_history`` / ``mesh_history``) is exactly zero.
    Then, all apart, a fresh scene is started from the same positions and velocities (no history
    by construction): the re-contacts — the pair, then each wall — run bit for bit as in the fresh
    scene, so each starts from no spring."""
    start = SPRING_RADIUS + 0.5 * SPRING_GAP
    sim = Simulation(spring_case([(-start, 0.0, 0.0), (start, 0.0, 0.0)],
                                 [(SPRING_SPEED, 0.0, 0.0), (-SPRING_SPEED, 0.0, 0.0)], [SPRING_SPIN, SPRING_SPIN],
                                 walls))
    touching = np.zeros(3, dtype=bool)  # the pair, sphere 0 on the left wall, sphere 1 on the right
    contacts = np.zeros(3, dtype=int)  # contacts begun
    largest = np.zeros(3)  # the largest spring each contact built, m
    ended = []
    for _ in range(2000):
        sim.advance(1)
        now = contact_overlaps(by_id(sim, "position")) > 0.0
        if not (now.any() or touching.any()):
            continue  # in flight: nothing begins or ends
        springs = springs_of_the_contacts(sim)
        contacts += now & ~touching
        largest = np.where(now, np.maximum(largest, springs), largest)
        for k in np.flatnonzero(touching & ~now):  # this contact has just ended
            assert springs[k] == 0.0, f"contact {k}: a spring of {springs[k]:.3e} m outlived it"
            ended.append(k)
        touching = now
        if sorted(ended) == [0, 1, 2] and not touching.any():
            break
    else:
        pytest.fail(f"the contacts did not all end: {contacts} begun, {ended} ended")
    print(f"\n{walls}: largest springs: pair {largest[0]:.3e} m, walls {largest[1]:.3e} m, {largest[2]:.3e} m")
    assert np.all(largest > 1e-7)  # each contact built a spring worth deleting (measured ≥ 4.8e-6 m)
    pair, wall_springs = contact_histories(sim)
    assert np.all(pair == 0.0) and np.all(wall_springs == 0.0)
    state = kinematics(sim)
    fresh = Simulation(spring_case(state["position"], state["velocity"], state["angular_velocity"], walls))
    assert fresh.time_step == sim.time_step
    again = np.zeros(3, dtype=int)
    largest = np.zeros(3)
    for _ in range(2000):
        sim.advance(1)
        fresh.advance(1)
        position = by_id(sim, "position")
        assert np.array_equal(position, by_id(fresh, "position"))
        now = contact_overlaps(position) > 0.0
        if not (now.any() or touching.any()):
            continue  # in flight: the same positions are the same motion
        again += now & ~touching
        touching = now
        ours, theirs = kinematics(sim), kinematics(fresh)
        for name, values in ours.items():
            assert np.array_equal(values, theirs[name]), name
        for mine, other in zip(contact_histories(sim), contact_histories(fresh)):
            assert np.array_equal(mine, other)
        largest = np.maximum(largest, springs_of_the_contacts(sim))
        if np.all(again > 0) and not touching.any():
            break
    else:
        pytest.fail(f"not every contact began again: {again}")
    print(f"re-contacts' largest springs: pair {largest[0]:.3e} m, walls {largest[1]:.3e} m, {largest[2]:.3e} m")
    assert np.all(largest > 1e-7)  # measured ≥ 3.2e-6 m
