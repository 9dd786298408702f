"""The validated case: frozen dataclasses, SI units, what the rest of tdem reads of a case."""
from __future__ import annotations

from dataclasses import dataclass, field

from tdem.case.sizes import SizeDistribution


@dataclass(frozen=True)
class Material:
    name: str
    youngs_modulus: float  # Pa
    poisson_ratio: float  # 1
    density: float  # kg/m³


@dataclass(frozen=True)
class Interaction:
    materials: tuple[str, str]
    restitution: float  # 1, coefficient of normal restitution
    friction: float  # 1, Coulomb sliding friction coefficient
    rolling_friction: float  # 1
    rolling_viscous_damping: float = 0.0  # 1
    hamaker_constant: float = 0.0  # J
    minimum_separation: float = 4e-10  # m
    surface_tension: float = 0.0  # N/m
    contact_angle: float = 0.0  # degrees
    liquid_bridge_volume: float = 0.0  # m³


@dataclass(frozen=True)
class ParticleType:
    name: str
    sizes: SizeDistribution  # the diameters (m) its particles draw: one, or a distribution
    material: str
    charge: float = 0.0  # C

    @property
    def diameter(self) -> float:
        """The type's one diameter, m (a type with a size distribution has none: read ``sizes``)."""
        if not self.sizes.is_fixed:
            raise ValueError(f"particle type {self.name!r} draws its diameters from a {self.sizes.kind} distribution: "
                             "read .sizes (smallest, largest, draw)")
        return self.sizes.smallest


@dataclass(frozen=True)
class PlaneWall:
    name: str
    material: str
    point: tuple[float, float, float]  # m, a point on the plane
    normal: tuple[float, float, float]  # unit normal, pointing into the particles' side
    conducting: bool = False  # image-charge attraction of charged spheres


@dataclass(frozen=True)
class Insertion:
    particle_type: str
    region: dict
    rate: float  # particles/s
    count: int
    velocity: tuple[float, float, float]  # m/s
    start: float  # s
    shortfall: str = "make_up"  # INSERTION_SHORTFALL_RULES


@dataclass(frozen=True)
class ExplicitParticles:
    particle_type: str
    positions: tuple  # ((x, y, z), ...) m
    velocities: tuple  # m/s
    angular_velocities: tuple  # rad/s
    diameters: tuple  # m, one per position


@dataclass(frozen=True)
class CaseSpec:
    """A whole scene, validated. Built only by :func:`parse_case` / :func:`load_case`."""

    name: str
    source: str  # the file it was read from (for messages)
    simulation: dict
    output: dict
    contact: dict
    materials: tuple[Material, ...]
    interactions: tuple[Interaction, ...]
    particle_types: tuple[ParticleType, ...]
    plane_walls: tuple[PlaneWall, ...]
    mesh_walls: tuple  # tdem.case.wall_mesh.WallMesh, welded and checked
    insertions: tuple[Insertion, ...]
    particles: tuple[ExplicitParticles, ...]
    resolved: dict = field(repr=False)  # the case as a TOML-ready dict, defaults filled

    def material(self, name: str) -> Material:
        return next(material for material in self.materials if material.name == name)

    def interaction(self, material_a: str, material_b: str) -> Interaction:
        wanted = {material_a, material_b}
        return next(item for item in self.interactions if set(item.materials) == wanted)

    @property
    def periodic_axes(self) -> tuple[int, ...]:
        """The axes (0, 1, 2 for x, y, z) along which the domain is periodic."""
        return tuple("xyz".index(axis) for axis in self.simulation["periodic"])

    @property
    def n_explicit_particles(self) -> int:
        return sum(len(block.positions) for block in self.particles)
