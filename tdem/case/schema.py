"""The case schema: one :class:`Key` per allowed entry of each table (its kind, default and
check), declared once; the same declaration fills defaults, checks types and ranges, and writes
the resolved case back out. :class:`CaseError` is every refusal: the file, the key, the reason."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from tdem.contact import registry


class CaseError(ValueError):
    """An invalid case: ``str(error)`` is ``"<file>: <key>: <reason>"``."""

    def __init__(self, file: str, key: str, reason: str):
        self.file, self.key, self.reason = file, key, reason
        super().__init__(f"{file}: {key}: {reason}")


# Schema: one Key per allowed entry of a table
_REQUIRED = object()


@dataclass(frozen=True)
class Key:
    """One entry of a table: its type, default (``_REQUIRED`` if it must be given) and check.

    ``kind`` is one of ``float``, ``int``, ``bool``, ``str``, ``vec3``, ``vec3_list``,
    ``float_list``, ``size`` (a number or a size distribution's table), ``str_pair``, ``table``
    or a tuple of allowed strings; ``check`` returns an error reason or ``None``.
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
    # axes along which the domain repeats (its extent there is the period): any of "x", "y", "z"
    "periodic": Key("axes", []),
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
    # m: a number, or a size distribution's table (tdem.case.sizes), drawn with simulation.seed
    "diameter": Key("size", _REQUIRED, _positive),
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
    # contact rule needs no tolerance: see tdem.case.wall_mesh)
    "curvature": Key("float", 5.0, _in_interval(0.0, 90.0, False, True)),
    # a conducting wall attracts a charged sphere by its image charge, Q² / (16 π ε₀ D²)
    # (cohesion = "electrostatic")
    "conducting": Key("bool", False),
}


PLANE_KEYS = {"point": Key("vec3"), "normal": Key("vec3", _REQUIRED, _nonzero_vector)}

# What a stream does with a particle that finds no room in its crowded region
# (tdem.scene.insertion): "make_up" places it as soon as there is room, so the stream keeps its rate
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
    # m, one per position: required where the type has a size distribution (a bed's own sizes)
    "diameters": Key("float_list", None),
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
    elif kind == "axes":
        if (not isinstance(value, list) or not all(item in ("x", "y", "z") for item in value)
                or len(set(value)) != len(value)):
            fail(f'must be a list of distinct axes among "x", "y", "z", got {value!r}')
        value = sorted(value)
    elif kind == "float_list":
        if (not isinstance(value, list) or not value
                or not all(_is_number(item) and math.isfinite(item) for item in value)):
            fail(f"must be a non-empty list of finite numbers, got {value!r}")
        value = [float(item) for item in value]
    elif kind == "size":  # a number (m), or a size distribution's table (tdem.case.sizes)
        if isinstance(value, dict):
            return value
        if not _is_number(value) or not math.isfinite(value):
            fail(f"must be a number (m) or a size distribution {{ distribution = ..., ... }}, got {value!r}")
        value = float(value)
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
