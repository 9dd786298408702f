"""A scene as the solver sees it: a validated case converted once into what the kernels use.

CaseSpec (E, ν, e, μ per material, SI) → :class:`Scene` with dense pair tables
(effective Young's and shear moduli Y*, G*, damping ratio β, friction μ) per pair of particle
types and per (wall, particle type), the time step from the Rayleigh and Hertz times, and the
initial particles. Formulas are those of LIGGGHTS ``pair_style gran model hertz tangential
history`` (see ``shared/spec/contact-model.md``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .case import CaseError, CaseSpec
from .contact import registry
from .contact import (ContactSlots, ROLLING_INERTIA_FACTOR, VACUUM_PERMITTIVITY, cohesion_force_numpy, hooke_contact_time,
                      hooke_damping, hooke_stiffness, pair_parameters)

# Rayleigh-wave speed approximation c_R ≈ (0.1631 ν + 0.8766) c_S (Ning & Ghadiri 1994 /
# Thornton 1991; as in LIGGGHTS fix check/timestep/gran and EDEM's Rayleigh time).
RAYLEIGH_SLOPE = 0.1631
RAYLEIGH_INTERCEPT = 0.8766
# Hertz elastic contact duration t_c = HERTZ_TIME_FACTOR (m*² / (R* Y*² v))^(1/5): from
# m* δ'' = −4/3 Y* √R* δ^(3/2), t_c = 2 (δ_max / v) ∫₀¹ dx / √(1 − x^(5/2)) with
# δ_max = (15 m* v² / (16 Y* √R*))^(2/5) (Johnson, Contact Mechanics 1985, §11.4), and the
# integral is a Beta function, (2/5) B(2/5, 1/2) = √π Γ(7/5) / Γ(9/10) = 1.47164: the factor is
# 2 (15/16)^(2/5) √π Γ(7/5) / Γ(9/10) = 2.868266 (it was rounded to 2.87 before, 6e-4 high).
HERTZ_TIME_FACTOR = 2.0 * (15.0 / 16.0) ** 0.4 * math.sqrt(math.pi) * math.gamma(1.4) / math.gamma(0.9)
# Steps that a contact must last at least for the step to count as safe.
MIN_STEPS_PER_CONTACT = 10
# Largest step as a fraction of the Rayleigh time that counts as safe (LIGGGHTS' documentation
# recommends 0.2–0.3 of the Rayleigh time for dense systems).
MAX_SAFE_RAYLEIGH_FRACTION = 0.3
# Default neighbour skin as a fraction of the smallest particle diameter (0.25 → 0.5 cut the
# Model F pour from 390 to 309 ns per particle-step mid-pour and 351 → 309 late: fewer rebuilds;
# bench/profile.py).
DEFAULT_SKIN_FRACTION = 0.5
# cohesion_range = "auto": the gap where the cohesive force has fallen to this fraction of its
# value at contact (van der Waals: 31.6 minimum separations).
COHESION_CUTOFF_FRACTION = 1e-3
# Log-scale bisections of that reach: 60 halve the ratio high/low to within 1 + 1e-18 of 1, below
# double precision.
COHESION_REACH_BISECTIONS = 60
# A scene where nothing moves (no gravity, every particle at rest) still needs an impact speed
# for its Hertz contact time: this one, m/s.
RESTING_SCENE_IMPACT_SPEED = 1e-3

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


def effective_youngs_modulus(youngs_a, poisson_a, youngs_b, poisson_b):
    """Y* = 1 / ((1 − νa²)/Ya + (1 − νb²)/Yb), Pa."""
    return 1.0 / ((1.0 - poisson_a ** 2) / youngs_a + (1.0 - poisson_b ** 2) / youngs_b)


def effective_shear_modulus(youngs_a, poisson_a, youngs_b, poisson_b):
    """G* = 1 / (2(2 − νa)(1 + νa)/Ya + 2(2 − νb)(1 + νb)/Yb), Pa (LIGGGHTS' definition)."""
    return 1.0 / (2.0 * (2.0 - poisson_a) * (1.0 + poisson_a) / youngs_a
                  + 2.0 * (2.0 - poisson_b) * (1.0 + poisson_b) / youngs_b)


def damping_ratio(restitution):
    """β = ln e / sqrt(ln² e + π²) (≤ 0; 0 for e = 1)."""
    log_e = math.log(restitution)
    return log_e / math.sqrt(log_e ** 2 + math.pi ** 2)


def rayleigh_time(radius, density, youngs_modulus, poisson_ratio):
    """T_R = π R sqrt(ρ/G) / (0.1631 ν + 0.8766), s, with G = Y / (2(1 + ν))."""
    shear_modulus = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
    return (math.pi * radius * math.sqrt(density / shear_modulus)
            / (RAYLEIGH_SLOPE * poisson_ratio + RAYLEIGH_INTERCEPT))


def hertz_contact_time(effective_mass, effective_radius, effective_youngs, impact_speed):
    """Elastic Hertz contact duration t_c = 2.8683 (m*² / (R* Y*² v))^(1/5), s (HERTZ_TIME_FACTOR)."""
    return HERTZ_TIME_FACTOR * (effective_mass ** 2
                                / (effective_radius * effective_youngs ** 2 * impact_speed)) ** 0.2


def hertz_max_overlap(effective_mass, effective_radius, effective_youngs, impact_speed):
    """Maximum overlap of an elastic head-on Hertz impact δ = (15 m* v² / (16 Y* √R*))^(2/5), m."""
    return (15.0 * effective_mass * impact_speed ** 2
            / (16.0 * effective_youngs * math.sqrt(effective_radius))) ** 0.4


@dataclass(frozen=True)
class PairTable:
    """Contact parameters per pair; arrays indexed [a, b] (symmetric for particle pairs)."""

    effective_youngs: np.ndarray  # Y*, Pa
    effective_shear: np.ndarray  # G*, Pa
    damping_ratio: np.ndarray  # β (≤ 0)
    friction: np.ndarray  # μ
    rolling_friction: np.ndarray  # μ_r
    restitution: np.ndarray  # e, kept for reports
    effective_radius: np.ndarray  # R* = r_a r_b / (r_a + r_b), m; against a wall the particle's r
    effective_mass: np.ndarray  # m* = m_a m_b / (m_a + m_b), kg; against a wall the particle's m
    hooke_stiffness: np.ndarray  # k_n of the Hooke slot at the characteristic speed, N/m
    rolling_viscous_damping: np.ndarray  # η_r (EPSD), 1
    rolling_inertia: np.ndarray  # I_r about the contact point (EPSD), kg·m²
    hamaker_constant: np.ndarray  # A, J
    minimum_separation: np.ndarray  # h_0, m
    # Coulomb's F = coulomb_constant / d² along the line of centres, repulsive when > 0, N·m²:
    # Q_a Q_b / (4π ε₀) between particles; against a conducting wall the image charge's
    # −Q_b² / (16π ε₀) (d the centre-to-wall distance), 0 against other walls
    coulomb_constant: np.ndarray
    contact_distance: np.ndarray  # centre distance at first touch: r_a + r_b, m; against a wall r_b
    surface_tension: np.ndarray  # γ, N/m
    contact_angle: np.ndarray  # θ, degrees
    liquid_bridge_volume: np.ndarray  # V, m³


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


@dataclass(frozen=True)
class Scene:
    """Everything static about a scene. Arrays are NumPy; the solver copies them to fields."""

    case: CaseSpec
    type_names: tuple[str, ...]
    type_radius: np.ndarray  # m, per type
    type_density: np.ndarray  # kg/m³
    type_pairs: PairTable  # [type, type]
    wall_pairs: PairTable  # [wall, type]: plane walls, then mesh walls
    wall_points: np.ndarray  # (W, 3) m
    wall_normals: np.ndarray  # (W, 3)
    wall_names: tuple[str, ...]
    gravity: np.ndarray  # m/s²
    domain_min: np.ndarray  # m
    domain_max: np.ndarray  # m
    skin: float  # m, neighbour-list skin
    step: TimeStep
    slots: ContactSlots  # the compiled physics: the case's choices less what no pair uses
    initial_type: np.ndarray  # (N,) type index of the explicit particles
    initial_position: np.ndarray  # (N, 3) m
    initial_velocity: np.ndarray  # (N, 3) m/s
    initial_angular_velocity: np.ndarray  # (N, 3) rad/s

    @property
    def n_types(self) -> int:
        return len(self.type_names)

    @property
    def n_plane_walls(self) -> int:
        return len(self.wall_names)

    def plane_distances(self, position: np.ndarray) -> np.ndarray:
        """Signed distance (m) of each centre (P, 3) to each plane wall: (P, W), < 0 behind it."""
        return np.einsum("pwk,wk->pw", np.asarray(position)[:, None, :] - self.wall_points[None], self.wall_normals)

    @property
    def type_mass(self) -> np.ndarray:
        """kg, per type."""
        return 4.0 / 3.0 * math.pi * self.type_radius ** 3 * self.type_density



def _pair_table(case: CaseSpec, materials_a, materials_b, scale, characteristic_speed, radius_b, mass_b,
                charge_b, radius_a=None, mass_a=None, charge_a=None, conducting_a=None):
    """Parameters of every pair [a, b]; the b side are particle types (radii m, masses kg,
    charges C), the a side types too or, without ``radius_a``/``mass_a``, rigid fixed walls
    (``conducting_a``: which of them attract charges by their image)."""
    shape = (len(materials_a), len(materials_b))
    table = {name: np.zeros(shape) for name in PairTable.__dataclass_fields__}
    for a, name_a in enumerate(materials_a):
        for b, name_b in enumerate(materials_b):
            material_a, material_b = case.material(name_a), case.material(name_b)
            interaction = case.interaction(name_a, name_b)
            table["effective_youngs"][a, b] = effective_youngs_modulus(
                material_a.youngs_modulus * scale, material_a.poisson_ratio,
                material_b.youngs_modulus * scale, material_b.poisson_ratio)
            table["effective_shear"][a, b] = effective_shear_modulus(
                material_a.youngs_modulus * scale, material_a.poisson_ratio,
                material_b.youngs_modulus * scale, material_b.poisson_ratio)
            table["damping_ratio"][a, b] = damping_ratio(interaction.restitution)
            table["friction"][a, b] = interaction.friction
            table["rolling_friction"][a, b] = interaction.rolling_friction
            table["restitution"][a, b] = interaction.restitution
            for name in ("rolling_viscous_damping", "hamaker_constant", "minimum_separation",
                         "surface_tension", "contact_angle", "liquid_bridge_volume"):
                table[name][a, b] = getattr(interaction, name)
            inertia_b = ROLLING_INERTIA_FACTOR * mass_b[b] * radius_b[b] ** 2
            if radius_a is None:
                table["effective_radius"][a, b], table["effective_mass"][a, b] = radius_b[b], mass_b[b]
                table["contact_distance"][a, b] = radius_b[b]
                if conducting_a is not None and conducting_a[a]:
                    table["coulomb_constant"][a, b] = -charge_b[b] ** 2 / (16.0 * math.pi * VACUUM_PERMITTIVITY)
                table["rolling_inertia"][a, b] = inertia_b
            else:
                table["effective_radius"][a, b] = radius_a[a] * radius_b[b] / (radius_a[a] + radius_b[b])
                table["effective_mass"][a, b] = mass_a[a] * mass_b[b] / (mass_a[a] + mass_b[b])
                table["contact_distance"][a, b] = radius_a[a] + radius_b[b]
                table["coulomb_constant"][a, b] = charge_a[a] * charge_b[b] / (4.0 * math.pi * VACUUM_PERMITTIVITY)
                inertia_a = ROLLING_INERTIA_FACTOR * mass_a[a] * radius_a[a] ** 2
                table["rolling_inertia"][a, b] = inertia_a * inertia_b / (inertia_a + inertia_b)
    table["hooke_stiffness"] = hooke_stiffness(table["effective_radius"], table["effective_youngs"],
                                               table["effective_mass"], characteristic_speed)
    return PairTable(**table)


def contact_slots(case: CaseSpec, type_pairs: PairTable, wall_pairs: PairTable) -> ContactSlots:
    """The compiled physics: the case's [contact] choices, less a rolling or cohesion slot that
    no pair uses (every μ_r, Hamaker constant, charge or liquid bridge 0), with the cohesion's
    reach (m) from ``[contact].cohesion_range``."""
    contact = case.contact
    def used(name):
        return bool(np.any(getattr(type_pairs, name) != 0) or np.any(getattr(wall_pairs, name) != 0))
    chosen = {slot: registry.from_case_value(slot, contact[registry.CASE_KEY[slot]]) for slot in registry.SLOTS}
    rolling, cohesion = (chosen[slot].name if chosen[slot].used_if is None or used(chosen[slot].used_if) else "none"
                         for slot in ("rolling", "cohesion"))
    slots = ContactSlots(normal=chosen["normal"].name, tangential=chosen["tangential"].name, rolling=rolling,
                         limit_force=contact["limit_force"], tangential_damping=contact["tangential_damping"],
                         history_rotation=contact["history_rotation"])
    if cohesion == "none":
        return slots
    if contact["cohesion_range"] != "auto":
        reach = contact["cohesion_range"]
    else:
        with_cohesion = replace(slots, cohesion=cohesion, reach=1.0)  # any reach: only the law is read
        reach = max(cohesion_reach(with_cohesion, table) for table in (type_pairs, wall_pairs))
    return replace(slots, cohesion=cohesion, reach=float(reach))


def cohesion_reach(slots: ContactSlots, table: PairTable) -> float:
    """The largest gap over the pairs of ``table`` at which the cohesive force is still above
    COHESION_CUTOFF_FRACTION of its contact value (capillary: the rupture distance), m."""
    parameters = pair_parameters(slots, table)
    reach = 0.0
    for index in np.ndindex(table.effective_radius.shape):
        pair = {name: values[index] for name, values in parameters.items()}
        if slots.cohesion == "capillary":
            if pair["capillary_force"] > 0.0:
                reach = max(reach, float(pair["rupture_distance"]))
            continue
        at_contact = float(cohesion_force_numpy(slots, pair, 0.0))
        if at_contact <= 0.0:
            continue
        # the force falls monotonically with the gap: bisect on a log scale
        low, high = float(pair["minimum_separation"]), float(pair["minimum_separation"])
        while cohesion_force_numpy(slots, pair, high) > COHESION_CUTOFF_FRACTION * at_contact:
            low, high = high, high * 2.0
        for _ in range(COHESION_REACH_BISECTIONS):
            middle = math.sqrt(low * high)
            if cohesion_force_numpy(slots, pair, middle) > COHESION_CUTOFF_FRACTION * at_contact:
                low = middle
            else:
                high = middle
        reach = max(reach, high)
    return reach


def expected_impact_speed(case: CaseSpec) -> float:
    """Largest impact speed to expect, m/s: ``simulation.max_impact_speed``, or when "auto"
    :func:`fastest_possible_speed`."""
    if case.simulation["max_impact_speed"] != "auto":
        return case.simulation["max_impact_speed"]
    return fastest_possible_speed(case)


def fastest_possible_speed(case: CaseSpec, scene: "Scene | None" = None) -> float:
    """The fastest a particle of the scene can move, m/s, when no energy is created: the
    fastest initial or inserted particle plus free fall across the domain's height along
    gravity (the walls do not move, contacts only dissipate) and, given the built ``scene``,
    the energy its non-contact forces can supply (:func:`non_contact_energy_bound`), all of it
    given to the lightest particle."""
    simulation = case.simulation
    speeds = [0.0]
    for block in case.particles:
        speeds.extend(float(np.linalg.norm(velocity)) for velocity in block.velocities)
    speeds.extend(float(np.linalg.norm(insertion.velocity)) for insertion in case.insertions)
    gravity = np.asarray(simulation["gravity"])
    g = float(np.linalg.norm(gravity))
    squared = max(speeds) ** 2
    if g > 0:
        extent = np.asarray(simulation["domain_max"]) - np.asarray(simulation["domain_min"])
        squared += 2.0 * g * float(abs(extent @ gravity) / g)
    else:
        squared = max(squared, RESTING_SCENE_IMPACT_SPEED ** 2)
    if scene is not None and scene.slots.cohesion != "none":
        squared += 2.0 * non_contact_energy_bound(scene) / float(scene.type_mass.min())
    return math.sqrt(squared)


def non_contact_energy_bound(scene: "Scene") -> float:
    """The most kinetic energy the scene's compiled-in non-contact force (van der Waals,
    Coulomb's, a liquid bridge; also toward a wall) can supply, J: every pair that can interact
    at once doing the most work its law can (:func:`tdem.contact.slots.cohesion_work_bound`),
    counted per pair of types — all pairs of a long-range force, at most as many neighbours as fit
    around a sphere within the reach for a short one — and every particle against every wall."""
    from .contact.slots import cohesion_work_bound, pair_parameters

    case, slots = scene.case, scene.slots
    overlap = case.simulation["max_overlap_ratio"] * 2.0 * float(scene.type_radius.max())
    counts = np.bincount(scene.initial_type, minlength=len(scene.type_names)).astype(float)
    for insertion in case.insertions:
        counts[scene.type_names.index(insertion.particle_type)] += insertion.count
    pair_work = cohesion_work_bound(slots, pair_parameters(slots, scene.type_pairs), overlap)
    wall_work = cohesion_work_bound(slots, pair_parameters(slots, scene.wall_pairs), overlap)
    radius = scene.type_radius
    energy = 0.0
    for a in range(len(counts)):
        for b in range(a, len(counts)):
            pairs = counts[a] * (counts[a] - 1.0) / 2.0 if a == b else counts[a] * counts[b]
            # spheres b whose centres fit in the shell around a within the reach (volume bound)
            outer = radius[a] + 2.0 * radius[b] + slots.reach
            fit = (outer ** 3 - max(radius[a] - overlap, 0.0) ** 3) / radius[b] ** 3
            pairs = min(pairs, counts[a] * fit, counts[b] * fit)
            energy += pairs * float(pair_work[a, b])
    if wall_work.size:
        energy += float((wall_work * counts[None, :]).sum())
    return energy


def _refuse_overflowing_values(case: CaseSpec, type_radius, type_mass, scale: float):
    """Refuse, naming the key, values so large that a quantity derived from them (a mass, the
    products m_a·m_b and I_a·I_b of the effective mass and rolling inertia, E*² in the Hertz
    time) is beyond 64-bit floats: the run would compute with infinities. Units are SI."""
    for index, kind in enumerate(case.particle_types):
        mass = float(type_mass[index])
        inertia = ROLLING_INERTIA_FACTOR * mass * float(type_radius[index]) ** 2
        if not all(math.isfinite(value) for value in (mass, mass * mass, inertia * inertia)):
            density = case.material(kind.material).density
            raise CaseError(case.source, f"[[particle_type]] {kind.name!r}.diameter",
                            f"{kind.diameter:.6g} m with the density {density:.6g} kg/m³ of material "
                            f"{kind.material!r} gives a mass (or its square) beyond 64-bit floats; give SI units "
                            "(m, kg/m³)")
    for material in case.materials:
        youngs = material.youngs_modulus * scale
        if not math.isfinite(youngs * youngs):
            raise CaseError(case.source, f"[[material]] {material.name!r}.youngs_modulus",
                            f"{material.youngs_modulus:.6g} Pa (× stiffness_scale {scale:g}) squared is beyond "
                            "64-bit floats; give it in Pa")


def build_scene(case: CaseSpec) -> Scene:
    """Convert a validated case into the static model (pair tables, time step, particles)."""
    scale = case.simulation["stiffness_scale"]
    type_names = tuple(kind.name for kind in case.particle_types)
    type_materials = [kind.material for kind in case.particle_types]
    # walls in one table: plane walls first, then mesh walls
    wall_materials = ([wall.material for wall in case.plane_walls]
                      + [mesh.material for mesh in case.mesh_walls])
    type_radius = np.array([0.5 * kind.diameter for kind in case.particle_types])
    type_density = np.array([case.material(name).density for name in type_materials])
    with np.errstate(over="ignore", invalid="ignore"):  # refused just below, naming the key
        type_mass = 4.0 / 3.0 * math.pi * type_radius ** 3 * type_density
    _refuse_overflowing_values(case, type_radius, type_mass, scale)
    type_charge = np.array([kind.charge for kind in case.particle_types])
    speed = expected_impact_speed(case)
    characteristic_speed = (speed if case.contact["characteristic_velocity"] == "auto"
                            else case.contact["characteristic_velocity"])
    type_pairs = _pair_table(case, type_materials, type_materials, scale, characteristic_speed,
                             type_radius, type_mass, type_charge, type_radius, type_mass, type_charge)
    wall_conducting = ([wall.conducting for wall in case.plane_walls]
                       + [mesh.conducting for mesh in case.mesh_walls])
    wall_pairs = _pair_table(case, wall_materials, type_materials, scale, characteristic_speed,
                             type_radius, type_mass, type_charge, conducting_a=wall_conducting)
    slots = contact_slots(case, type_pairs, wall_pairs)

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
                                  table.effective_youngs[a, b], speed)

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
    step = TimeStep(time_step, rayleigh, rayleigh_min, hertz_min, hertz_pair, speed,
                    case.simulation["time_step"] == "auto")
    if step.rayleigh_fraction > 1.0 and not case.simulation["accept_time_step_beyond_rayleigh_time"]:
        raise CaseError(case.source, "[simulation].time_step",
                        f"{time_step:.6g} s is {step.rayleigh_fraction:.3g} Rayleigh times (T_R = {rayleigh_min:.3g} s): "
                        "a run at this step is unstable. Use at most "
                        f"{MAX_SAFE_RAYLEIGH_FRACTION} T_R ({MAX_SAFE_RAYLEIGH_FRACTION * rayleigh_min:.3g} s), or "
                        "time_step = \"auto\"; set [simulation].accept_time_step_beyond_rayleigh_time = true "
                        "if it is meant (e.g. to see an instability)")

    skin = case.simulation["neighbor_skin"]
    if skin == "auto":
        skin = DEFAULT_SKIN_FRACTION * 2.0 * type_radius.min()

    types, positions, velocities, spins = [], [], [], []
    for block in case.particles:
        type_index = type_names.index(block.particle_type)
        types.extend([type_index] * len(block.positions))
        positions.extend(block.positions)
        velocities.extend(block.velocities)
        spins.extend(block.angular_velocities)

    def as_vectors(values):
        return np.asarray(values, dtype=np.float64).reshape(-1, 3)

    return Scene(
        case=case,
        type_names=type_names,
        type_radius=type_radius,
        type_density=type_density,
        type_pairs=type_pairs,
        wall_pairs=wall_pairs,
        wall_points=as_vectors([wall.point for wall in case.plane_walls]),
        wall_normals=as_vectors([wall.normal for wall in case.plane_walls]),
        wall_names=tuple(wall.name for wall in case.plane_walls),
        gravity=np.asarray(case.simulation["gravity"], dtype=np.float64),
        domain_min=np.asarray(case.simulation["domain_min"], dtype=np.float64),
        domain_max=np.asarray(case.simulation["domain_max"], dtype=np.float64),
        skin=float(skin),
        step=step,
        slots=slots,
        initial_type=np.asarray(types, dtype=np.int32),
        initial_position=as_vectors(positions),
        initial_velocity=as_vectors(velocities),
        initial_angular_velocity=as_vectors(spins),
    )
