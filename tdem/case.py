"""Case files: TOML → one validated, frozen :class:`CaseSpec` (SI units throughout).

Every refusal is a :class:`CaseError` naming the file, the key and the reason, raised before any
Taichi field is allocated. The schema is declared once, per table, as :class:`Key` entries; the
same declaration fills defaults, checks types and ranges, and writes the resolved case back out
(``case.toml`` of a run folder has every default filled in).
"""
from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import numpy as np
import tomli_w

from .contact import registry

__all__ = ["CaseError", "CaseSpec", "load_case", "parse_case", "resolved_toml"]


class CaseError(ValueError):
    """An invalid case: ``str(error)`` is ``"<file>: <key>: <reason>"``."""

    def __init__(self, file: str, key: str, reason: str):
        self.file, self.key, self.reason = file, key, reason
        super().__init__(f"{file}: {key}: {reason}")


# --------------------------------------------------------------------------------------------
# Schema: one Key per allowed entry of a table
# --------------------------------------------------------------------------------------------
_REQUIRED = object()


@dataclass(frozen=True)
class Key:
    """One entry of a table: its type, default (``_REQUIRED`` if it must be given) and check.

    ``kind`` is one of ``float``, ``int``, ``bool``, ``str``, ``vec3``, ``vec3_list``,
    ``str_pair``, ``table`` or a tuple of allowed strings; ``check`` returns an error reason or
    ``None``.
    """

    kind: Any
    default: Any = _REQUIRED
    check: Callable[[Any], str | None] | None = None
    also_str: tuple[str, ...] = ()  # string values accepted beside a number, e.g. "auto"


def _positive(value):
    return None if value > 0 else f"must be > 0, got {value!r}"


def _non_negative(value):
    return None if value >= 0 else f"must be >= 0, got {value!r}"


def _in_interval(low, high, low_open, high_open):
    def check(value):
        above = value > low if low_open else value >= low
        below = value < high if high_open else value <= high
        if above and below:
            return None
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        return f"must be in {left}{low}, {high}{right}, got {value!r}"
    return check


def _nonzero_vector(value):
    return None if any(component != 0.0 for component in value) else "must not be the zero vector"


STANDARD_GRAVITY = 9.81  # m/s²: the default [simulation].gravity, downward along z

SIMULATION_KEYS = {
    "name": Key("str", None),
    "duration": Key("float", _REQUIRED, _positive),
    "time_step": Key("float", "auto", _positive, also_str=("auto",)),
    "rayleigh_fraction": Key("float", 0.2, _in_interval(0.0, 1.0, True, False)),
    # explicit particles may overlap each other or a wall by up to this fraction of the smaller
    # diameter (a bed settled elsewhere: E = 60 GPa leaves ~0.04 %); deeper overlaps are refused
    "max_initial_overlap_ratio": Key("float", 0.01, _in_interval(0.0, 0.25, True, True)),
    # an explicit time_step beyond one Rayleigh time is refused unless this says it is meant
    "accept_time_step_beyond_rayleigh_time": Key("bool", False),
    "stiffness_scale": Key("float", 1.0, _positive),
    "gravity": Key("vec3", [0.0, 0.0, -STANDARD_GRAVITY]),
    "seed": Key("int", 1, _non_negative),  # numpy.random.default_rng takes no negative seed
    "domain_min": Key("vec3"),
    "domain_max": Key("vec3"),
    "stop_when_settled": Key("bool", False),
    "neighbor_skin": Key("float", "auto", _positive, also_str=("auto",)),
    "max_impact_speed": Key("float", "auto", _positive, also_str=("auto",)),
    # a contact overlap beyond this fraction of the particle's diameter stops the run as unstable
    "max_overlap_ratio": Key("float", 0.25, _positive),
    # a speed beyond this multiple of the fastest the scene allows (model.fastest_possible_speed)
    # stops the run as unstable: energy is being created
    "max_speed_ratio": Key("float", 3.0, _in_interval(1.0, math.inf, False, True)),
    # particles that leave the domain or lie behind a plane wall: "report" them, or stop with "error"
    "leaks": Key(("report", "error"), "report"),
}
OUTPUT_KEYS = {
    "snapshot_interval": Key("float", 0.0, _non_negative),
    "frame_interval": Key("float", 0.0, _non_negative),
    "log_interval": Key("float", "auto", _positive, also_str=("auto",)),
}
CONTACT_KEYS = {
    # the normal slot: Hertz (with Mindlin's tangential spring) or the linear spring-dashpot
    **{registry.CASE_KEY[slot]: Key(registry.case_values(slot), registry.case_values(slot)[0])
       for slot in registry.SLOTS},
    # m/s: the impact speed that sets Hooke's spring (its overlap matches Hertz's there); auto =
    # the scene's largest expected impact speed (simulation.max_impact_speed)
    "characteristic_velocity": Key("float", "auto", _positive, also_str=("auto",)),
    # m: the gap beyond which the cohesive force is cut off (it joins the neighbour cut-off);
    # auto = where it falls below COHESION_CUTOFF_FRACTION of its contact value (capillary: the
    # rupture distance)
    "cohesion_range": Key("float", "auto", _positive, also_str=("auto",)),
    "limit_force": Key("bool", False),
    "tangential_damping": Key("bool", True),
    "history_rotation": Key(("rescale", "project"), "rescale"),
}
MATERIAL_KEYS = {
    "name": Key("str"),
    "youngs_modulus": Key("float", _REQUIRED, _positive),
    "poisson_ratio": Key("float", _REQUIRED, _in_interval(0.0, 0.5, False, True)),
    "density": Key("float", _REQUIRED, _positive),
}
INTERACTION_KEYS = {
    "materials": Key("str_pair"),
    "restitution": Key("float", _REQUIRED, _in_interval(0.0, 1.0, True, False)),
    "friction": Key("float", _REQUIRED, _non_negative),
    "rolling_friction": Key("float", 0.0, _non_negative),  # μ_r, 1 ([contact].rolling)
    "rolling_viscous_damping": Key("float", 0.0, _non_negative),  # η_r, 1 (rolling = "epsd")
    "hamaker_constant": Key("float", 0.0, _non_negative),  # A, J (cohesion = "van_der_waals")
    # h_0, m: the gap at which the van der Waals force stops growing (contact)
    "minimum_separation": Key("float", 4e-10, _positive),
    "surface_tension": Key("float", 0.0, _non_negative),  # γ, N/m (cohesion = "capillary")
    "contact_angle": Key("float", 0.0, _in_interval(0.0, 90.0, False, True)),  # θ, degrees
    "liquid_bridge_volume": Key("float", 0.0, _non_negative),  # V, m³ per bridge
}
PARTICLE_TYPE_KEYS = {
    "name": Key("str"),
    "diameter": Key("float", _REQUIRED, _positive),
    "material": Key("str"),
    "charge": Key("float", 0.0),  # C per particle (cohesion = "electrostatic": Coulomb's law)
}
WALL_KEYS = {
    "name": Key("str"),
    "material": Key("str"),
    "plane": Key("table", None),
    "mesh": Key("str", None),  # STL/OBJ/PLY path, relative to the case file
    "builder": Key("str", None),  # a geometry builder of tdem.geometry (e.g. "model_F")
    "builder_params": Key("table", None),
    "scale": Key("float", 1.0, _positive),  # mesh and builder walls: scale, rotate, translate
    "rotate": Key("vec3", [0.0, 0.0, 0.0]),  # degrees about x, then y, then z
    "translate": Key("vec3", [0.0, 0.0, 0.0]),  # m
    "weld_tolerance": Key("float", 1e-9, _positive),  # m: geometry.mesh_checks.WELD_TOLERANCE_M (a test keeps them one)
    # degrees: LIGGGHTS' fix mesh/surface curvature, written into exported decks (tdem's own
    # contact rule needs no tolerance: see tdem.mesh)
    "curvature": Key("float", 5.0, _in_interval(0.0, 90.0, False, True)),
    # a conducting wall attracts a charged sphere by its image charge, Q² / (16 π ε₀ D²)
    # (cohesion = "electrostatic")
    "conducting": Key("bool", False),
}
PLANE_KEYS = {"point": Key("vec3"), "normal": Key("vec3", _REQUIRED, _nonzero_vector)}
# What a stream does with a particle that finds no room in its crowded region
# (tdem.insertion): "make_up" places it as soon as there is room, so the stream keeps its rate
# as far as the region allows; "skip" leaves it out and goes on at the stated rate until `count`
# are in, so the stream lasts longer (LIGGGHTS' fix insert: each event's particles that fail
# are not inserted later).
INSERTION_SHORTFALL_RULES = ("make_up", "skip")
INSERTION_KEYS = {
    "particle_type": Key("str"),
    "region": Key("table"),
    "rate": Key("float", _REQUIRED, _positive),
    "count": Key("int", _REQUIRED, _positive),
    "velocity": Key("vec3", [0.0, 0.0, 0.0]),
    "start": Key("float", 0.0, _non_negative),
    "shortfall": Key(INSERTION_SHORTFALL_RULES, "make_up"),
}
BOX_REGION_KEYS = {"box_min": Key("vec3"), "box_max": Key("vec3")}
CYLINDER_REGION_KEYS = {"axis_point": Key("vec3"), "radius": Key("float", _REQUIRED, _positive),
                        "height": Key("float", _REQUIRED, _positive)}
PARTICLES_KEYS = {
    "particle_type": Key("str"),
    "positions": Key("vec3_list"),
    "velocities": Key("vec3_list", None),
    "angular_velocities": Key("vec3_list", None),
}
TOP_LEVEL_TABLES = {"simulation": SIMULATION_KEYS, "output": OUTPUT_KEYS, "contact": CONTACT_KEYS}
TOP_LEVEL_ARRAYS = {
    "material": MATERIAL_KEYS,
    "interaction": INTERACTION_KEYS,
    "particle_type": PARTICLE_TYPE_KEYS,
    "wall": WALL_KEYS,
    "insertion": INSERTION_KEYS,
    "particles": PARTICLES_KEYS,
}


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _coerce(file: str, key: str, spec: Key, value: Any) -> Any:
    """Check ``value`` against ``spec`` and return it in canonical Python form."""
    kind = spec.kind

    def fail(reason):
        raise CaseError(file, key, reason)

    if isinstance(value, str) and value in spec.also_str:
        return value
    if isinstance(kind, tuple):
        if not isinstance(value, str) or value not in kind:
            fail(f"must be one of {', '.join(repr(k) for k in kind)}, got {value!r}")
        return value
    if kind == "float":
        if not _is_number(value):
            extra = f" or {' or '.join(repr(s) for s in spec.also_str)}" if spec.also_str else ""
            fail(f"must be a number{extra}, got {type(value).__name__} {value!r}")
        value = float(value)
        if not math.isfinite(value):
            fail(f"must be finite, got {value!r}")
    elif kind == "int":
        if not isinstance(value, int) or isinstance(value, bool):
            fail(f"must be an integer, got {type(value).__name__} {value!r}")
    elif kind == "bool":
        if not isinstance(value, bool):
            fail(f"must be true or false, got {type(value).__name__} {value!r}")
    elif kind == "str":
        if not isinstance(value, str) or not value:
            fail(f"must be a non-empty string, got {type(value).__name__} {value!r}")
    elif kind == "vec3":
        value = _vector(file, key, value)
    elif kind == "vec3_list":
        if not isinstance(value, list) or not value:
            fail("must be a non-empty list of [x, y, z] vectors")
        value = [_vector(file, f"{key}[{index}]", item) for index, item in enumerate(value)]
    elif kind == "str_pair":
        if (not isinstance(value, list) or len(value) != 2
                or not all(isinstance(item, str) and item for item in value)):
            fail(f"must be a list of two material names, got {value!r}")
        value = list(value)
    elif kind == "table":
        if not isinstance(value, dict):
            fail(f"must be a table {{...}}, got {type(value).__name__} {value!r}")
        return value
    if spec.check is not None:
        reason = spec.check(value)
        if reason:
            fail(reason)
    return value


def _vector(file, key, value):
    if (not isinstance(value, list) or len(value) != 3
            or not all(_is_number(component) for component in value)):
        raise CaseError(file, key, f"must be a vector of three numbers [x, y, z], got {value!r}")
    vector = [float(component) for component in value]
    if not all(math.isfinite(component) for component in vector):
        raise CaseError(file, key, f"must be finite, got {value!r}")
    return vector


def _table(file: str, where: str, raw: Any, schema: dict[str, Key]) -> dict[str, Any]:
    """Validate one table: unknown keys, missing keys, types, ranges; fill defaults."""
    if not isinstance(raw, dict):
        raise CaseError(file, where, f"must be a table, got {type(raw).__name__}")
    for key in raw:
        if key not in schema:
            known = ", ".join(schema)
            raise CaseError(file, f"{where}.{key}", f"unknown key (allowed: {known})")
    resolved = {}
    for key, spec in schema.items():
        if key in raw:
            resolved[key] = _coerce(file, f"{where}.{key}", spec, raw[key])
        elif spec.default is _REQUIRED:
            raise CaseError(file, f"{where}.{key}", "missing required key")
        else:
            resolved[key] = spec.default
    return resolved


# --------------------------------------------------------------------------------------------
# The validated case
# --------------------------------------------------------------------------------------------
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
    diameter: float  # m
    material: str
    charge: float = 0.0  # C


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
    mesh_walls: tuple  # tdem.mesh.WallMesh, welded and checked
    insertions: tuple[Insertion, ...]
    particles: tuple[ExplicitParticles, ...]
    resolved: dict = field(repr=False)  # the case as a TOML-ready dict, defaults filled

    def material(self, name: str) -> Material:
        return next(material for material in self.materials if material.name == name)

    def interaction(self, material_a: str, material_b: str) -> Interaction:
        wanted = {material_a, material_b}
        return next(item for item in self.interactions if set(item.materials) == wanted)

    @property
    def n_explicit_particles(self) -> int:
        return sum(len(block.positions) for block in self.particles)


def _array(file, raw, name, schema):
    entries = raw.get(name, [])
    if not isinstance(entries, list):
        raise CaseError(file, f"[[{name}]]", f"must be an array of tables ([[{name}]] ...)")
    resolved = []
    for index, entry in enumerate(entries):
        label = entry.get("name") if isinstance(entry, dict) else None
        where = f"[[{name}]] #{index + 1}" + (f" ({label!r})" if isinstance(label, str) else "")
        resolved.append((where, _table(file, where, entry, schema)))
    return resolved


def _unique_names(file, entries, what):
    seen = set()
    for where, entry in entries:
        if entry["name"] in seen:
            raise CaseError(file, f"{where}.name", f"duplicate {what} name {entry['name']!r}")
        seen.add(entry["name"])
    return seen


# The quick preset (``--quick``): a small version of the scene, for a first look, tests and quick
# studies. A case file says what its quick variant is in a ``[quick]`` table: the fraction of every
# insertion stream's count (at the same rates, so the pour is as much shorter) and ``set``, dotted
# keys and values applied like ``--set`` (a thesis scene shrinks its container with it, so that
# its bed is still several layers deep: docs/guide/thesis-scenes.md). A case without a
# ``[quick]`` table gets a tenth of each stream and nothing else.
QUICK_KEYS = {
    "particle_fraction": Key("float", 0.1, _in_interval(0.0, 1.0, True, False)),
    "set": Key("table", {}),  # dotted key -> value, as --set
}
QUICK_NAME_SUFFIX = "_quick"


def _take_quick_variant(file: str, raw: dict) -> dict[str, Any]:
    """The case's ``[quick]`` table, validated and removed from ``raw`` (it describes a variant of
    the case, not the case)."""
    return _table(file, "[quick]", raw.pop("quick", {}), QUICK_KEYS)


def _apply_quick_preset(file: str, raw: dict, variant: dict[str, Any]) -> None:
    simulation = raw.get("simulation")
    if isinstance(simulation, dict) and isinstance(simulation.get("name"), str):
        simulation["name"] += QUICK_NAME_SUFFIX
    for entry in raw.get("insertion", []):
        count = entry.get("count") if isinstance(entry, dict) else None
        if isinstance(count, int) and not isinstance(count, bool) and count > 0:
            entry["count"] = max(1, round(count * variant["particle_fraction"]))
    for dotted, value in variant["set"].items():
        _apply_override(file, raw, dotted, value, where=f"[quick].set.{dotted}")


def parse_case(raw: dict, source: str = "<case>", overrides: dict[str, Any] | None = None,
               quick: bool = False) -> CaseSpec:
    """Validate a case given as a dict (as TOML parses it). ``overrides`` maps dotted keys
    (``simulation.duration``, ``material.grain.youngs_modulus`` or ``material[0].density``)
    to values, applied before validation and after the quick preset (``quick=True``: the case's
    ``[quick]`` variant, see :data:`QUICK_KEYS`)."""
    file = source
    raw = _deep_copy(raw)
    quick_variant = _take_quick_variant(file, raw)
    if quick:
        _apply_quick_preset(file, raw, quick_variant)
    for dotted, value in (overrides or {}).items():
        _apply_override(file, raw, dotted, value)
    for key in raw:
        if key not in TOP_LEVEL_TABLES and key not in TOP_LEVEL_ARRAYS:
            allowed = ", ".join([f"[{k}]" for k in TOP_LEVEL_TABLES] + [f"[[{k}]]" for k in TOP_LEVEL_ARRAYS])
            raise CaseError(file, key, f"unknown table (allowed: {allowed})")
    if "simulation" not in raw:
        raise CaseError(file, "[simulation]", "missing required table")
    simulation = _table(file, "[simulation]", raw["simulation"], SIMULATION_KEYS)
    output = _table(file, "[output]", raw.get("output", {}), OUTPUT_KEYS)
    contact = _table(file, "[contact]", raw.get("contact", {}), CONTACT_KEYS)
    for axis in range(3):
        if simulation["domain_max"][axis] <= simulation["domain_min"][axis]:
            raise CaseError(file, "[simulation].domain_max",
                            f"must exceed domain_min on every axis (axis {'xyz'[axis]}: "
                            f"{simulation['domain_max'][axis]} <= {simulation['domain_min'][axis]})")

    materials = _array(file, raw, "material", MATERIAL_KEYS)
    if not materials:
        raise CaseError(file, "[[material]]", "at least one material is required")
    material_names = _unique_names(file, materials, "material")

    types = _array(file, raw, "particle_type", PARTICLE_TYPE_KEYS)
    if not types:
        raise CaseError(file, "[[particle_type]]", "at least one particle type is required")
    type_names = _unique_names(file, types, "particle type")

    def known(where, key, name, names, what):
        if name not in names:
            defined = ", ".join(repr(known_name) for known_name in sorted(names))  # repr: one line
            raise CaseError(file, f"{where}.{key}", f"no {what} named {name!r} (defined: {defined})")

    for where, entry in types:
        known(where, "material", entry["material"], material_names, "[[material]]")

    walls = _array(file, raw, "wall", WALL_KEYS)
    _unique_names(file, walls, "wall")
    plane_walls, mesh_walls = [], []
    for where, entry in walls:
        known(where, "material", entry["material"], material_names, "[[material]]")
        given = [kind for kind in ("plane", "mesh", "builder") if entry[kind] is not None]
        if len(given) != 1:
            raise CaseError(file, where, "give exactly one of plane, mesh or builder, "
                            f"got {', '.join(given) if given else 'none'}")
        if given[0] == "plane":
            plane = _table(file, f"{where}.plane", entry["plane"], PLANE_KEYS)
            largest = max(abs(component) for component in plane["normal"])  # no under/overflow
            scaled = [component / largest for component in plane["normal"]]
            length = math.sqrt(sum(component * component for component in scaled))
            normal = tuple(component / length for component in scaled)
            plane_walls.append(PlaneWall(entry["name"], entry["material"], tuple(plane["point"]), normal,
                                         entry["conducting"]))
            entry["plane"] = plane
            for key in ("mesh", "builder", "builder_params", "scale", "rotate", "translate",
                        "weld_tolerance", "curvature"):
                entry.pop(key)
        else:
            mesh_walls.extend(_mesh_walls(file, where, entry, given[0]))
            entry.pop("plane")
            if given[0] == "mesh":
                entry.pop("builder")
                entry.pop("builder_params")
            else:
                entry.pop("mesh")
                entry["builder_params"] = entry["builder_params"] or {}

    interactions = _array(file, raw, "interaction", INTERACTION_KEYS)
    seen_pairs = {}
    for where, entry in interactions:
        for name in entry["materials"]:
            known(where, "materials", name, material_names, "[[material]]")
        pair = frozenset(entry["materials"])
        if pair in seen_pairs:
            raise CaseError(file, f"{where}.materials",
                            f"pair {entry['materials']} is already given in {seen_pairs[pair]}")
        seen_pairs[pair] = where
    needed_pairs = set()
    type_materials = sorted({entry["material"] for _, entry in types})
    for index, material_a in enumerate(type_materials):
        for material_b in type_materials[index:]:
            needed_pairs.add(frozenset((material_a, material_b)))
    for _, wall in walls:
        for material in type_materials:
            needed_pairs.add(frozenset((material, wall["material"])))
    for pair in sorted(needed_pairs, key=sorted):
        if pair not in seen_pairs:
            names = sorted(pair) * (2 if len(pair) == 1 else 1)
            raise CaseError(file, "[[interaction]]",
                            f"missing interaction for materials [{names[0]!r}, {names[1]!r}] "
                            "(every pair of particle materials, and particle-wall pairs, needs "
                            "restitution and friction)")

    insertions = _array(file, raw, "insertion", INSERTION_KEYS)
    for where, entry in insertions:
        known(where, "particle_type", entry["particle_type"], type_names, "[[particle_type]]")
        entry["region"] = _region(file, f"{where}.region", entry["region"], simulation)

    particle_blocks = _array(file, raw, "particles", PARTICLES_KEYS)
    for where, entry in particle_blocks:
        known(where, "particle_type", entry["particle_type"], type_names, "[[particle_type]]")
        count = len(entry["positions"])
        for key in ("velocities", "angular_velocities"):
            if entry[key] is None:
                entry[key] = [[0.0, 0.0, 0.0] for _ in range(count)]
            elif len(entry[key]) != count:
                raise CaseError(file, f"{where}.{key}",
                                f"has {len(entry[key])} vectors but positions has {count}")

    _check_contact_slots(file, contact, interactions, types, walls)
    diameters = {entry["name"]: entry["diameter"] for _, entry in types}
    _check_explicit_particles(file, particle_blocks, diameters, simulation, plane_walls, mesh_walls)
    _check_particle_memory(file, insertions, sum(len(entry["positions"]) for _, entry in particle_blocks))

    name = simulation["name"] or Path(source).stem
    simulation["name"] = name
    resolved = {
        "simulation": simulation,
        "output": output,
        "contact": contact,
        "material": [entry for _, entry in materials],
        "interaction": [entry for _, entry in interactions],
        "particle_type": [entry for _, entry in types],
        "wall": [entry for _, entry in walls],
        "insertion": [entry for _, entry in insertions],
        "particles": [entry for _, entry in particle_blocks],
    }
    return CaseSpec(
        name=name,
        source=source,
        simulation=simulation,
        output=output,
        contact=contact,
        materials=tuple(Material(**entry) for _, entry in materials),
        interactions=tuple(Interaction(**{**e, "materials": tuple(e["materials"])}) for _, e in interactions),
        particle_types=tuple(ParticleType(**entry) for _, entry in types),
        plane_walls=tuple(plane_walls),
        mesh_walls=tuple(mesh_walls),
        insertions=tuple(Insertion(e["particle_type"], e["region"], e["rate"], e["count"],
                                   tuple(e["velocity"]), e["start"], e["shortfall"])
                           for _, e in insertions),
        particles=tuple(ExplicitParticles(e["particle_type"], tuple(map(tuple, e["positions"])),
                                          tuple(map(tuple, e["velocities"])),
                                          tuple(map(tuple, e["angular_velocities"])))
                        for _, e in particle_blocks),
        resolved=resolved,
    )


def _check_contact_slots(file, contact, interactions, types, walls):
    """A parameter of a slot the case leaves out would be ignored: refuse it, naming the
    [contact] key that turns the slot on; a capillary pair needs both a liquid and a volume;
    Coulomb's force has no range of its own, so electrostatics needs an explicit cutoff."""
    tables = {registry.INTERACTION: interactions, registry.PARTICLE_TYPE: types, registry.WALL: walls}
    for slot, turned_on_by, table, key in registry.ignored_keys():
        case_key = registry.CASE_KEY[slot]
        if contact[case_key] in turned_on_by:
            continue
        for where, entry in tables[table]:
            if entry.get(key, 0.0) != 0.0:
                choices = " or ".join(f'"{value}"' for value in turned_on_by)
                raise CaseError(file, f"{where}.{key}",
                                f"is {entry[key]!r}, but [contact].{case_key} = \"{contact[case_key]}\" would ignore "
                                f"it: set [contact].{case_key} = {choices}, or remove the key")
    if contact["cohesion"] == "electrostatic" and contact["cohesion_range"] == "auto":
        raise CaseError(file, "[contact].cohesion_range",
                        "Coulomb's force between charges falls off as 1/r² and has no range of its own: give "
                        "the gap beyond contact (m, surface to surface) at which it is cut off, e.g. a few diameters "
                        "(a truncated long-range force is an approximation; tdem check reports it)")
    if contact["cohesion"] == "capillary":
        for where, entry in interactions:
            if (entry["surface_tension"] > 0.0) != (entry["liquid_bridge_volume"] > 0.0):
                missing = "liquid_bridge_volume" if entry["surface_tension"] > 0.0 else "surface_tension"
                raise CaseError(file, f"{where}.{missing}",
                                "a capillary bridge needs both surface_tension > 0 and liquid_bridge_volume > 0")


def _region(file, where, raw, simulation):
    """An insertion region: an axis-aligned box {box_min, box_max} or a vertical cylinder
    (disc-shaped slab) {axis_point (centre of its bottom), radius, height}; inside the domain."""
    if "box_min" in raw or "box_max" in raw:
        region = _table(file, where, raw, BOX_REGION_KEYS)
        low, high = region["box_min"], region["box_max"]
    elif "axis_point" in raw or "radius" in raw:
        region = _table(file, where, raw, CYLINDER_REGION_KEYS)
        centre, radius = region["axis_point"], region["radius"]
        low = [centre[0] - radius, centre[1] - radius, centre[2]]
        high = [centre[0] + radius, centre[1] + radius, centre[2] + region["height"]]
    else:
        raise CaseError(file, where, "give a box {box_min, box_max} or a cylinder "
                        "{axis_point, radius, height}")
    for axis in range(3):
        if high[axis] <= low[axis]:
            raise CaseError(file, where, f"is empty along {'xyz'[axis]} ({low[axis]} to {high[axis]})")
        if low[axis] < simulation["domain_min"][axis] or high[axis] > simulation["domain_max"][axis]:
            raise CaseError(file, where, f"reaches outside the domain along {'xyz'[axis]} ({low[axis]:g} to "
                            f"{high[axis]:g} m; [simulation].domain_min to domain_max: "
                            f"{simulation['domain_min'][axis]:g} to {simulation['domain_max'][axis]:g} m)")
    return region


def _mesh_walls(file, where, entry, kind):
    """The WallMesh(es) of a ``mesh`` or ``builder`` wall; a builder's meshes are named
    ``<wall name>.<mesh name>`` (e.g. ``thesis.container``)."""
    from .mesh import MeshError, read_mesh_file, transformed, wall_mesh

    if kind == "mesh":
        path = (Path(file).parent / entry["mesh"]) if file and not file.startswith("<") else Path(entry["mesh"])
        if not path.is_file():
            raise CaseError(file, f"{where}.mesh", f"mesh file {str(path)!r} does not exist")
        entry["mesh"] = str(path.resolve())  # the resolved case.toml of a run folder finds it
        try:
            sources = {entry["name"]: read_mesh_file(path)}
        except MeshError as error:
            raise CaseError(file, f"{where}.mesh", str(error)) from None
    else:
        from .geometry.registry import build_scene_meshes

        params = entry["builder_params"] or {}
        try:
            built = build_scene_meshes(entry["builder"], **params)
        except ValueError as error:
            raise CaseError(file, f"{where}.builder", str(error)) from None
        sources = {f"{entry['name']}.{name}": (np.asarray(mesh.vertices), np.asarray(mesh.faces))
                   for name, mesh in built.items()}
    meshes = []
    for name, (vertices, faces) in sources.items():
        vertices = transformed(vertices, entry["scale"], entry["rotate"], entry["translate"])
        try:
            mesh = wall_mesh(name, entry["material"], vertices, faces, entry["weld_tolerance"],
                             entry["curvature"], entry["conducting"])
        except MeshError as error:
            raise CaseError(file, f"{where}.{kind}", str(error)) from None
        meshes.append(mesh)
    return meshes


# Memory a particle takes in tdem's fields (B): its state and the permutation's scratch copy of
# it (~0.6 kB) and the initial room of its neighbour-list row (16 slots, 8 pairs of history,
# mirror and result, and the previous list's copy: ~1 kB), rounded up.
MEMORY_PER_PARTICLE_BYTES = 2048
# Taichi indexes fields with 32-bit integers; a pair list of 16 slots per particle must fit.
MAX_PARTICLES_BY_INDEX = (2**31 - 1) // 16


def _physical_memory_bytes() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _check_particle_memory(file, insertions, n_explicit: int):
    """Refuse, before anything runs, a case whose particles cannot fit: more than 32-bit
    indices reach, or than this machine's memory holds; names the largest insertion count."""
    total = n_explicit + sum(entry["count"] for _, entry in insertions)
    memory = _physical_memory_bytes()
    limit = MAX_PARTICLES_BY_INDEX if memory is None else min(MAX_PARTICLES_BY_INDEX,
                                                              memory // MEMORY_PER_PARTICLE_BYTES)
    if total <= limit:
        return
    where = (max(insertions, key=lambda item: item[1]["count"])[0] + ".count") if insertions else "[[particles]]"
    need = total * MEMORY_PER_PARTICLE_BYTES / 1e9
    have = f"this machine has {memory / 1e9:.3g} GB" if memory else "the limit of 32-bit indices"
    raise CaseError(file, where, f"{total} particles in all need about {need:.3g} GB of memory; {have} "
                    f"(at most {limit} particles): lower the counts")


@dataclass(frozen=True)
class InitialOverlaps:
    """The overlaps among explicit particles and between them and the walls, deepest first:
    ``depth`` (m), ``ratio`` (depth / the smaller diameter), ``first`` (particle index),
    ``second`` (particle index, or −1 − wall index: walls are numbered planes first, then
    meshes)."""

    depth: Any
    ratio: Any
    first: Any
    second: Any

    def __len__(self):
        return len(self.depth)


def explicit_particles(blocks, diameters):
    """(positions (N, 3) m, radii (N,) m, label of particle k) of ``[[particles]]`` blocks
    ((where, entry) pairs)."""
    import numpy as np

    blocks = [(where, entry) for where, entry in blocks if len(entry["positions"])]
    if not blocks:
        return np.zeros((0, 3)), np.zeros(0), lambda index: ""
    positions = np.concatenate([np.asarray(entry["positions"], dtype=float).reshape(-1, 3) for _, entry in blocks])
    radii = np.concatenate([np.full(len(entry["positions"]), 0.5 * diameters[entry["particle_type"]])
                            for _, entry in blocks])
    block_start = np.cumsum([0] + [len(entry["positions"]) for _, entry in blocks])

    def label(index):
        block = int(np.searchsorted(block_start, index, side="right")) - 1
        return f"{blocks[block][0]}.positions[{index - block_start[block]}]"

    return positions, radii, label


def initial_overlaps(positions, radii, plane_walls, mesh_walls) -> InitialOverlaps:
    """Every overlap of the spheres (``positions`` m, ``radii`` m) with each other and with the
    walls (:class:`PlaneWall`, :class:`tdem.mesh.WallMesh`)."""
    import numpy as np

    depth, first, second, smaller = [], [], [], []
    if len(positions) > 1:
        a, b = _pairs_within(positions, 2.0 * radii.max())
        pair_depth = radii[a] + radii[b] - np.linalg.norm(positions[a] - positions[b], axis=1)
        touching = pair_depth > 0.0
        depth.append(pair_depth[touching])
        first.append(a[touching])
        second.append(b[touching])
        smaller.append(2.0 * np.minimum(radii[a], radii[b])[touching])
    for wall, plane in enumerate(plane_walls):
        wall_depth = radii - (positions - np.asarray(plane.point)) @ np.asarray(plane.normal)
        touching = np.nonzero(wall_depth > 0.0)[0]
        depth.append(wall_depth[touching])
        first.append(touching)
        second.append(np.full(len(touching), -1 - wall))
        smaller.append(2.0 * radii[touching])
    if mesh_walls and len(positions):
        from .mesh import mesh_contacts

        for index, mesh in enumerate(mesh_walls):
            contacts = mesh_contacts(positions, radii, mesh.vertices, mesh.faces)
            depth.append(radii[contacts.particle] - contacts.distance)
            first.append(contacts.particle)
            second.append(np.full(len(contacts.particle), -1 - len(plane_walls) - index))
            smaller.append(2.0 * radii[contacts.particle])
    if not depth:
        empty = np.zeros(0)
        return InitialOverlaps(empty, empty, empty.astype(int), empty.astype(int))
    depth, first, second, smaller = (np.concatenate(values) for values in (depth, first, second, smaller))
    order = np.argsort(-depth, kind="stable")
    return InitialOverlaps(depth[order], depth[order] / smaller[order], first[order].astype(int),
                           second[order].astype(int))


def _check_explicit_particles(file, blocks, diameters, simulation, plane_walls=(), mesh_walls=()):
    """Explicit particles must lie inside the domain, and overlap each other and the walls by at
    most ``[simulation].max_initial_overlap_ratio`` of the smaller diameter."""
    import numpy as np

    positions, radii, label = explicit_particles(blocks, diameters)
    if not len(positions):
        return
    low, high = np.asarray(simulation["domain_min"]), np.asarray(simulation["domain_max"])
    outside = np.nonzero(np.any((positions < low) | (positions > high), axis=1))[0]
    if outside.size:
        index = outside[0]
        raise CaseError(file, label(index),
                        f"particle at {positions[index].tolist()} lies outside the domain "
                        f"([simulation].domain_min {low.tolist()} to domain_max {high.tolist()})")
    overlaps = initial_overlaps(positions, radii, plane_walls, mesh_walls)
    limit = simulation["max_initial_overlap_ratio"]
    # the round-off of positions written in decimal is no overlap
    too_deep = np.nonzero((overlaps.ratio > limit) & (overlaps.depth > 1e-12 * radii.max()))[0]
    if too_deep.size:
        k = too_deep[0]
        i, other = int(overlaps.first[k]), int(overlaps.second[k])
        walls = [wall.name for wall in plane_walls] + [mesh.name for mesh in mesh_walls]
        what = label(other) if other >= 0 else f"[[wall]] {walls[-1 - other]!r}"
        key = label(max(i, other)) if other >= 0 else label(i)
        partner = label(min(i, other)) if other >= 0 else what
        raise CaseError(file, key, f"overlaps {partner} by {overlaps.depth[k]:.6g} m, {100 * overlaps.ratio[k]:.3g} % "
                        f"of the smaller diameter: more than [simulation].max_initial_overlap_ratio = {limit:g} "
                        "allows (a settled bed's overlaps are taken up to it); explicit particles must not "
                        "overlap more")


def _pairs_within(positions, reach: float):
    """Every pair (i < j, sorted by i then j) of ``positions`` (N, 3; m) closer than ``reach`` (m)
    is among the returned index arrays (a few more may be): particles binned into cells of edge
    ``reach``, each cell's pairs with itself and its 26 neighbours. NumPy only (SciPy's import
    alone takes longer than this for 10⁵ particles)."""
    import numpy as np

    cells = np.floor((positions - positions.min(axis=0)) / reach).astype(np.int64) + 1
    size = cells.max(axis=0) + 2
    key = (cells[:, 2] * size[1] + cells[:, 1]) * size[0] + cells[:, 0]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    firsts, seconds = [], []
    for dz in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                wanted = key + (dz * size[1] + dy) * size[0] + dx
                left = np.searchsorted(sorted_key, wanted, side="left")
                count = np.searchsorted(sorted_key, wanted, side="right") - left
                owner = np.repeat(np.arange(len(key)), count)
                within = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
                other = order[np.repeat(left, count) + within]
                keep = owner < other
                firsts.append(owner[keep])
                seconds.append(other[keep])
    first, second = np.concatenate(firsts), np.concatenate(seconds)
    sorted_pairs = np.lexsort((second, first))
    return first[sorted_pairs], second[sorted_pairs]


def _deep_copy(value):
    if isinstance(value, dict):
        return {key: _deep_copy(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_deep_copy(item) for item in value]
    return value


def parse_override(text: str) -> tuple[str, Any]:
    """``"simulation.duration=0.5"`` → ``("simulation.duration", 0.5)``; the value is read as a
    TOML value (numbers, booleans, arrays, quoted strings), else taken as a bare string."""
    if "=" not in text:
        raise ValueError(f"--set expects key=value, got {text!r}")
    key, value_text = (part.strip() for part in text.split("=", 1))
    try:
        value = tomllib.loads(f"value = {value_text}")["value"]
    except tomllib.TOMLDecodeError:
        value = value_text
    return key, value


def _apply_override(file, raw, dotted, value, where=None):
    parts = dotted.split(".")
    head, rest = parts[0], parts[1:]
    index = None
    where = where or f"--set {dotted}"
    if "[" in head and head.endswith("]"):
        head, index_text = head[:-1].split("[", 1)
        if not index_text.isdigit():
            raise CaseError(file, where, f"expected {head}[<index>] with a whole number")
        index = int(index_text)
    if head in TOP_LEVEL_TABLES:
        if len(rest) != 1:
            raise CaseError(file, where, f"expected {head}.<key>")
        raw.setdefault(head, {})[rest[0]] = value
        return
    if head in TOP_LEVEL_ARRAYS:
        entries = raw.get(head, [])
        if index is None:
            if len(rest) != 2:
                raise CaseError(file, where, f"expected {head}.<name>.<key> or {head}[<index>].<key>")
            matches = [entry for entry in entries if entry.get("name") == rest[0]]
            if not matches:
                raise CaseError(file, where, f"no [[{head}]] named {rest[0]!r}")
            matches[0][rest[1]] = value
            return
        if len(rest) != 1 or not 0 <= index < len(entries):
            raise CaseError(file, where, f"expected {head}[<index>].<key> with 0 <= index < {len(entries)}")
        entries[index][rest[0]] = value
        return
    raise CaseError(file, where, f"unknown table {head!r}")


def load_case(path: str | Path, overrides: dict[str, Any] | None = None, quick: bool = False) -> CaseSpec:
    """Read and validate a case file (TOML); ``quick`` applies the quick preset (see
    :func:`parse_case`). Raises :class:`CaseError` on any invalid input."""
    path = Path(path)
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise CaseError(file, "(file)", f"cannot read the case file: {error.strerror}") from None
    except UnicodeDecodeError as error:
        raise CaseError(file, "(file)", f"not a text file: byte 0x{error.object[error.start]:02x} at offset "
                        f"{error.start} is not UTF-8 (a case file is TOML text; is this the right file?)") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise CaseError(file, "(syntax)", f"not valid TOML: {error}") from None
    return parse_case(raw, source=file, overrides=overrides, quick=quick)


def resolved_toml(case: CaseSpec) -> str:
    """The resolved case (every default filled in, overrides applied) as TOML text."""
    def without_none(value):
        if isinstance(value, dict):
            return {key: without_none(item) for key, item in value.items() if item is not None}
        if isinstance(value, list):
            return [without_none(item) for item in value]
        return value
    tables = {key: value for key, value in without_none(case.resolved).items() if value != []}
    return tomli_w.dumps(tables)


# ---------------------------------------------------------------- the thesis scenes by name
def package_cases_folder() -> Path:
    """The case files shipped as ``tdem.cases`` (the checkout's cases/ in a source or editable
    install, the installed copy otherwise)."""
    import importlib

    return Path(next(iter(importlib.import_module("tdem.cases").__path__)))


def case_path_for_model(model: str) -> Path:
    """Where `--model NAME` finds cases/model_NAME.toml: the working directory's cases/ first,
    then the copy shipped with the package."""
    stem = model if model.startswith(("model_", "zhang")) else f"model_{model}"
    package_cases = package_cases_folder()
    candidates = [Path.cwd() / "cases" / f"{stem}.toml", package_cases / f"{stem}.toml"]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    available = sorted({path.stem for folder in (Path.cwd() / "cases", package_cases)
                        if folder.is_dir() for path in folder.glob("*.toml")})
    raise CaseError(stem + ".toml", "--model",
                    f"no case file for model {model!r} (looked in {', '.join(map(str, candidates))}); "
                    f"available: {', '.join(available) or 'none'}; or give --case PATH")
