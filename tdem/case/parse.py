"""A raw case (a dict, as TOML parses it) → one validated :class:`~tdem.case.spec.CaseSpec`:
the quick preset and the overrides applied, then one function per table, each refusing what it
cannot take with a :class:`~tdem.case.schema.CaseError` before anything runs."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from tdem.case.checks import (_check_contact_slots, _check_explicit_particles, _check_particle_memory,
                              _check_periodic_sides)
from tdem.case.overrides import _apply_override, _deep_copy
from tdem.case.schema import (BOX_REGION_KEYS, CONTACT_KEYS, CYLINDER_REGION_KEYS, INSERTION_KEYS, INTERACTION_KEYS,
                              MATERIAL_KEYS, OUTPUT_KEYS, PARTICLE_TYPE_KEYS, PARTICLES_KEYS, PLANE_KEYS,
                              SIMULATION_KEYS, TOP_LEVEL_ARRAYS, TOP_LEVEL_TABLES, WALL_KEYS, CaseError, Key, _array,
                              _in_interval, _table, _unique_names)
from tdem.case.sizes import size_distribution
from tdem.case.spec import CaseSpec, ExplicitParticles, Insertion, Interaction, Material, ParticleType, PlaneWall
from tdem.case.wall_mesh import MeshError, read_mesh_file, transformed, wall_mesh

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
    raw = _prepared(file, raw, overrides, quick)
    simulation, output, contact = _top_level_tables(file, raw)
    materials = _array(file, raw, "material", MATERIAL_KEYS)
    if not materials:
        raise CaseError(file, "[[material]]", "at least one material is required")
    material_names = _unique_names(file, materials, "material")
    types = _array(file, raw, "particle_type", PARTICLE_TYPE_KEYS)
    if not types:
        raise CaseError(file, "[[particle_type]]", "at least one particle type is required")
    type_names = _unique_names(file, types, "particle type")
    sizes = {}
    for where, entry in types:
        _known(file, where, "material", entry["material"], material_names, "[[material]]")
        sizes[entry["name"]] = size_distribution(file, f"{where}.diameter", entry["diameter"])
        entry["diameter"] = sizes[entry["name"]].as_case_value()
    walls, plane_walls, mesh_walls = _walls(file, raw, material_names)
    _check_periodic_sides(file, simulation, walls, plane_walls, mesh_walls,
                          max(distribution.largest for distribution in sizes.values()))
    interactions = _interactions(file, raw, material_names, types, walls)
    insertions = _array(file, raw, "insertion", INSERTION_KEYS)
    for where, entry in insertions:
        _known(file, where, "particle_type", entry["particle_type"], type_names, "[[particle_type]]")
        entry["region"] = _region(file, f"{where}.region", entry["region"], simulation)
    particle_blocks, block_diameters = _particle_blocks(file, raw, sizes)

    _check_contact_slots(file, contact, interactions, types, walls)
    _check_explicit_particles(file, particle_blocks, block_diameters, simulation, plane_walls, mesh_walls)
    _check_particle_memory(file, insertions, sum(len(entry["positions"]) for _, entry in particle_blocks))

    simulation["name"] = simulation["name"] or Path(source).stem
    tables = {"material": materials, "interaction": interactions, "particle_type": types, "wall": walls,
              "insertion": insertions, "particles": particle_blocks}
    resolved = {"simulation": simulation, "output": output, "contact": contact,
                **{name: [entry for _, entry in entries] for name, entries in tables.items()}}
    return CaseSpec(
        name=simulation["name"],
        source=source,
        simulation=simulation,
        output=output,
        contact=contact,
        materials=tuple(Material(**entry) for _, entry in materials),
        interactions=tuple(Interaction(**{**e, "materials": tuple(e["materials"])}) for _, e in interactions),
        particle_types=tuple(ParticleType(entry["name"], sizes[entry["name"]], entry["material"], entry["charge"])
                             for _, entry in types),
        plane_walls=tuple(plane_walls),
        mesh_walls=tuple(mesh_walls),
        insertions=tuple(Insertion(e["particle_type"], e["region"], e["rate"], e["count"],
                                   tuple(e["velocity"]), e["start"], e["shortfall"])
                         for _, e in insertions),
        particles=tuple(ExplicitParticles(e["particle_type"], tuple(map(tuple, e["positions"])),
                                          tuple(map(tuple, e["velocities"])),
                                          tuple(map(tuple, e["angular_velocities"])), tuple(diameters))
                        for (_, e), diameters in zip(particle_blocks, block_diameters)),
        resolved=resolved,
    )


def _prepared(file: str, raw: dict, overrides: dict[str, Any] | None, quick: bool) -> dict:
    """A copy of ``raw`` with its quick variant taken out (and applied with ``quick``), the
    overrides applied, and only known tables."""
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
    return raw


def _top_level_tables(file: str, raw: dict) -> tuple[dict, dict, dict]:
    """[simulation] (its domain not empty), [output] and [contact]."""
    simulation = _table(file, "[simulation]", raw["simulation"], SIMULATION_KEYS)
    output = _table(file, "[output]", raw.get("output", {}), OUTPUT_KEYS)
    contact = _table(file, "[contact]", raw.get("contact", {}), CONTACT_KEYS)
    for axis in range(3):
        if simulation["domain_max"][axis] <= simulation["domain_min"][axis]:
            raise CaseError(file, "[simulation].domain_max",
                            f"must exceed domain_min on every axis (axis {'xyz'[axis]}: "
                            f"{simulation['domain_max'][axis]} <= {simulation['domain_min'][axis]})")
    return simulation, output, contact


def _known(file: str, where: str, key: str, name: str, names, what: str) -> None:
    """Refuse a reference ``where.key = name`` to a ``what`` that is not among ``names``."""
    if name not in names:
        defined = ", ".join(repr(known_name) for known_name in sorted(names))  # repr: one line
        raise CaseError(file, f"{where}.{key}", f"no {what} named {name!r} (defined: {defined})")


def _walls(file: str, raw: dict, material_names) -> tuple[list, list[PlaneWall], list]:
    """The [[wall]] entries (each exactly one of plane, mesh or builder, the keys of the others
    dropped from the resolved case), their plane walls and their wall meshes."""
    walls = _array(file, raw, "wall", WALL_KEYS)
    _unique_names(file, walls, "wall")
    plane_walls, mesh_walls = [], []
    for where, entry in walls:
        _known(file, where, "material", entry["material"], material_names, "[[material]]")
        given = [kind for kind in ("plane", "mesh", "builder") if entry[kind] is not None]
        if len(given) != 1:
            raise CaseError(file, where, "give exactly one of plane, mesh or builder, "
                            f"got {', '.join(given) if given else 'none'}")
        if given[0] == "plane":
            plane_walls.append(_plane_wall(file, where, entry))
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
    return walls, plane_walls, mesh_walls


def _plane_wall(file: str, where: str, entry: dict) -> PlaneWall:
    """A plane wall, its normal made unit (scaled first: no underflow or overflow)."""
    plane = _table(file, f"{where}.plane", entry["plane"], PLANE_KEYS)
    largest = max(abs(component) for component in plane["normal"])
    scaled = [component / largest for component in plane["normal"]]
    length = math.sqrt(sum(component * component for component in scaled))
    normal = tuple(component / length for component in scaled)
    entry["plane"] = plane
    return PlaneWall(entry["name"], entry["material"], tuple(plane["point"]), normal, entry["conducting"])


def _interactions(file: str, raw: dict, material_names, types: list, walls: list) -> list:
    """The [[interaction]] entries: each pair of materials once, and one for every pair of
    particle materials and every particle-wall pair."""
    interactions = _array(file, raw, "interaction", INTERACTION_KEYS)
    seen_pairs = {}
    for where, entry in interactions:
        for name in entry["materials"]:
            _known(file, where, "materials", name, material_names, "[[material]]")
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
    return interactions


def _particle_blocks(file: str, raw: dict, sizes: dict) -> tuple[list, list]:
    """The [[particles]] blocks, their velocities and angular velocities zero where not given,
    and each block's diameters, m (``sizes``: type name → SizeDistribution)."""
    particle_blocks = _array(file, raw, "particles", PARTICLES_KEYS)
    block_diameters = []
    for where, entry in particle_blocks:
        _known(file, where, "particle_type", entry["particle_type"], sizes, "[[particle_type]]")
        count = len(entry["positions"])
        block_diameters.append(_explicit_diameters(file, where, entry, sizes[entry["particle_type"]], count))
        for key in ("velocities", "angular_velocities"):
            if entry[key] is None:
                entry[key] = [[0.0, 0.0, 0.0] for _ in range(count)]
            elif len(entry[key]) != count:
                raise CaseError(file, f"{where}.{key}",
                                f"has {len(entry[key])} vectors but positions has {count}")
    return particle_blocks, block_diameters


def _explicit_diameters(file, where, entry, distribution, count):
    """The block's diameters (m): the type's one diameter, or (a size distribution) the block's
    own ``diameters``, each within the distribution's bounds."""
    given = entry["diameters"]
    if given is None:
        if not distribution.is_fixed:
            raise CaseError(file, f"{where}.diameters", f"particle type {entry['particle_type']!r} has a size "
                            "distribution: give each particle's diameter (m), one per position")
        entry.pop("diameters")  # the resolved case, as before sizes could vary
        return [distribution.smallest] * count
    if len(given) != count:
        raise CaseError(file, f"{where}.diameters", f"has {len(given)} values but positions has {count}")
    for index, diameter in enumerate(given):
        # a relative rounding of the bounds is the same diameter (a bed written in decimal)
        slack = 1e-12 * distribution.largest
        if not distribution.smallest - slack <= diameter <= distribution.largest + slack:
            raise CaseError(file, f"{where}.diameters[{index}]",
                            f"{diameter!r} m lies outside particle type {entry['particle_type']!r}'s sizes "
                            f"([{distribution.smallest:g}, {distribution.largest:g}] m)")
    return given


def _region(file, where, raw, simulation):
    """An insertion region: an axis-aligned box {box_min, box_max} or a vertical cylinder
    (disc-shaped slab) {axis_point (centre of its bottom), radius, height}; inside the domain
    (along a periodic axis: at most a period long, wrapped into it)."""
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
        if "xyz"[axis] in simulation["periodic"]:  # the region wraps round the period
            period = simulation["domain_max"][axis] - simulation["domain_min"][axis]
            if high[axis] - low[axis] > period:
                raise CaseError(file, where, f"is longer along periodic {'xyz'[axis]} ({high[axis] - low[axis]:g} m) "
                                f"than the period ({period:g} m)")
            continue
        if low[axis] < simulation["domain_min"][axis] or high[axis] > simulation["domain_max"][axis]:
            raise CaseError(file, where, f"reaches outside the domain along {'xyz'[axis]} ({low[axis]:g} to "
                            f"{high[axis]:g} m; [simulation].domain_min to domain_max: "
                            f"{simulation['domain_min'][axis]:g} to {simulation['domain_max'][axis]:g} m)")
    return region


def _mesh_walls(file, where, entry, kind):
    """The WallMesh(es) of a ``mesh`` or ``builder`` wall; a builder's meshes are named
    ``<wall name>.<mesh name>`` (e.g. ``thesis.container``)."""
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
        from tdem.geometry.registry import build_scene_meshes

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
