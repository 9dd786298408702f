"""A scene as the solver sees it: a validated case converted once into what the kernels use.

CaseSpec (E, ν, e, μ per material, SI) → :class:`Scene` with dense pair tables
(effective Young's and shear moduli Y*, G*, damping ratio β, friction μ) per pair of particle
types and per (wall, particle type), the time step (:mod:`tdem.scene.timestep`) and the initial
particles. Formulas are those of LIGGGHTS ``pair_style gran model hertz tangential history``
(see ``shared/spec/contact-model.md``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from tdem.case import CaseError, CaseSpec
from tdem.contact import registry
from tdem.contact.mechanics import damping_ratio, effective_shear_modulus, effective_youngs_modulus, hooke_stiffness
from tdem.contact.slots import (ROLLING_INERTIA_FACTOR, VACUUM_PERMITTIVITY, ContactSlots, cohesion_force_numpy,
                                pair_parameters)
from tdem.scene.bounds import expected_impact_speed
from tdem.scene.timestep import TimeStep, choose_time_step

# Default neighbour skin as a fraction of the smallest particle diameter (0.25 → 0.5 cut the
# Model F pour from 390 to 309 ns per particle-step mid-pour and 351 → 309 late: fewer rebuilds;
# bench/profile.py).
DEFAULT_SKIN_FRACTION = 0.5

# Neighbour cells a periodic axis needs at least (each the largest diameter + skin long): the
# neighbour walk's three cells (−1, 0, +1) must be three different ones, or a pair would be
# listed twice.
MIN_PERIODIC_CELLS = 3

# cohesion_range = "auto": the gap where the cohesive force has fallen to this fraction of its
# value at contact (van der Waals: 31.6 minimum separations).
COHESION_CUTOFF_FRACTION = 1e-3

# Log-scale bisections of that reach: 60 halve the ratio high/low to within 1 + 1e-18 of 1, below
# double precision.
COHESION_REACH_BISECTIONS = 60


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
class Scene:
    """Everything static about a scene. Arrays are NumPy; the solver copies them to fields."""

    case: CaseSpec
    type_names: tuple[str, ...]
    # m, per type: its one radius, or the smallest its size distribution draws (the time step's)
    type_radius: np.ndarray
    type_radius_max: np.ndarray  # m, per type: the largest radius it draws (= type_radius if one size)
    type_sizes: tuple  # per type, its tdem.case.sizes.SizeDistribution
    type_density: np.ndarray  # kg/m³
    type_pairs: PairTable  # [type, type], at the types' smallest sizes (their one size if fixed)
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
    initial_radius: np.ndarray  # (N,) m
    # the pair tables at the types' largest sizes: what a cohesion's reach and work are bounded by
    type_pairs_largest: PairTable | None = None
    wall_pairs_largest: PairTable | None = None
    characteristic_speed: float = 0.0  # m/s: the impact speed that sets Hooke's spring
    periodic_axes: tuple[int, ...] = ()  # axes (0 x, 1 y, 2 z) along which the domain repeats

    @property
    def sized_per_particle(self) -> bool:
        """Whether a type draws its sizes from a distribution: contacts then take R*, m* and
        what follows from them from the two particles, not from a table per pair of types."""
        return not all(sizes.is_fixed for sizes in self.type_sizes)

    @property
    def period(self) -> np.ndarray:
        """The domain's extent along each axis, m (the period along a periodic one)."""
        return self.domain_max - self.domain_min

    @property
    def type_counts(self) -> np.ndarray:
        """Particles of each type the scene will hold: its explicit ones and every stream's count."""
        counts = np.bincount(self.initial_type, minlength=self.n_types).astype(float)
        for insertion in self.case.insertions:
            counts[self.type_names.index(insertion.particle_type)] += insertion.count
        return counts

    def size_sample(self, draws: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Radii (m) drawn from each type's sizes (``draws`` per type of drawn sizes, seeded)
        and their number shares in the scene (its explicit and inserted particles)."""
        counts = self.type_counts
        if not counts.any():  # a scene with no particle yet: every type alike
            counts[:] = 1.0
        rng = np.random.default_rng(seed)
        radii, weights = [], []
        for sizes, count in zip(self.type_sizes, counts):
            if count:
                drawn = 0.5 * sizes.draw(rng, 1 if sizes.is_fixed else draws)
                radii.append(drawn)
                weights.append(np.full(len(drawn), count / len(drawn)))
        return np.concatenate(radii), np.concatenate(weights)

    def particle_mass(self, types: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """kg of spheres of ``types`` and ``radii`` (m)."""
        return 4.0 / 3.0 * math.pi * np.asarray(radii, dtype=np.float64) ** 3 * self.type_density[types]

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
                            f"{kind.sizes.largest:.6g} m with the density {density:.6g} kg/m³ of material "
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
    type_radius = np.array([0.5 * kind.sizes.smallest for kind in case.particle_types])
    type_density = np.array([case.material(name).density for name in type_materials])
    with np.errstate(over="ignore", invalid="ignore"):  # refused just below, naming the key
        type_mass = 4.0 / 3.0 * math.pi * type_radius ** 3 * type_density
    largest_radius = np.array([0.5 * kind.sizes.largest for kind in case.particle_types])
    with np.errstate(over="ignore", invalid="ignore"):
        largest_mass = 4.0 / 3.0 * math.pi * largest_radius ** 3 * type_density
    _refuse_overflowing_values(case, largest_radius, largest_mass, scale)
    type_charge = np.array([kind.charge for kind in case.particle_types])
    speed = expected_impact_speed(case)
    characteristic_speed = (speed if case.contact["characteristic_velocity"] == "auto"
                            else case.contact["characteristic_velocity"])
    wall_conducting = ([wall.conducting for wall in case.plane_walls]
                       + [mesh.conducting for mesh in case.mesh_walls])

    def tables(radius, mass):
        return (_pair_table(case, type_materials, type_materials, scale, characteristic_speed,
                            radius, mass, type_charge, radius, mass, type_charge),
                _pair_table(case, wall_materials, type_materials, scale, characteristic_speed,
                            radius, mass, type_charge, conducting_a=wall_conducting))

    type_pairs, wall_pairs = tables(type_radius, type_mass)
    sized = not all(kind.sizes.is_fixed for kind in case.particle_types)
    type_pairs_largest, wall_pairs_largest = tables(largest_radius, largest_mass) if sized else (type_pairs, wall_pairs)
    slots = contact_slots(case, type_pairs_largest, wall_pairs_largest)

    step = choose_time_step(case, slots, type_pairs, wall_pairs, type_radius, speed)

    skin = case.simulation["neighbor_skin"]
    if skin == "auto":
        skin = DEFAULT_SKIN_FRACTION * 2.0 * type_radius.min()

    _refuse_short_periods(case, 2.0 * float(largest_radius.max()) + float(skin) + slots.reach)
    types, positions, velocities, spins, diameters = _initial_particles(case, type_names)

    return Scene(
        case=case,
        type_names=type_names,
        type_radius=type_radius,
        type_radius_max=largest_radius,
        type_sizes=tuple(kind.sizes for kind in case.particle_types),
        type_density=type_density,
        type_pairs=type_pairs,
        wall_pairs=wall_pairs,
        type_pairs_largest=type_pairs_largest,
        wall_pairs_largest=wall_pairs_largest,
        wall_points=_vectors([wall.point for wall in case.plane_walls]),
        wall_normals=_vectors([wall.normal for wall in case.plane_walls]),
        wall_names=tuple(wall.name for wall in case.plane_walls),
        gravity=np.asarray(case.simulation["gravity"], dtype=np.float64),
        domain_min=np.asarray(case.simulation["domain_min"], dtype=np.float64),
        domain_max=np.asarray(case.simulation["domain_max"], dtype=np.float64),
        skin=float(skin),
        step=step,
        slots=slots,
        initial_type=types,
        initial_position=positions,
        initial_velocity=velocities,
        initial_angular_velocity=spins,
        initial_radius=0.5 * diameters,
        characteristic_speed=float(characteristic_speed),
        periodic_axes=case.periodic_axes,
    )


def _refuse_short_periods(case: CaseSpec, cell_edge: float):
    """A period must hold MIN_PERIODIC_CELLS neighbour cells of ``cell_edge`` (m)."""
    for axis in case.periodic_axes:
        period = case.simulation["domain_max"][axis] - case.simulation["domain_min"][axis]
        if period < MIN_PERIODIC_CELLS * cell_edge:
            raise CaseError(case.source, "[simulation].periodic",
                            f"the period along {'xyz'[axis]} ({period:g} m, the domain's extent) must be at least "
                            f"{MIN_PERIODIC_CELLS} × (largest diameter + neighbour skin) = "
                            f"{MIN_PERIODIC_CELLS * cell_edge:g} m: widen the domain along {'xyz'[axis]}")


def _vectors(values) -> np.ndarray:
    """(N, 3) float64 from a list of 3-vectors (an empty list too)."""
    return np.asarray(values, dtype=np.float64).reshape(-1, 3)


def _initial_particles(case: CaseSpec, type_names):
    """The explicit particles of ``[[particles]]``: type index (N,), position (N, 3) m,
    velocity (N, 3) m/s, angular velocity (N, 3) rad/s and diameter (N,) m."""
    types, positions, velocities, spins, diameters = [], [], [], [], []
    for block in case.particles:
        type_index = type_names.index(block.particle_type)
        types.extend([type_index] * len(block.positions))
        positions.extend(block.positions)
        velocities.extend(block.velocities)
        spins.extend(block.angular_velocities)
        diameters.extend(block.diameters)
    return (np.asarray(types, dtype=np.int32), _vectors(positions), _vectors(velocities), _vectors(spins),
            np.asarray(diameters, dtype=np.float64))
