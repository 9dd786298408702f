"""Refusals that look across a case's tables: contact-slot parameters a case would ignore, the
memory its particles need, explicit particles inside the domain and not overlapping too deep."""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from tdem.case.periodic import PeriodicBox, periodic_images
from tdem.case.schema import CaseError
from tdem.case.wall_mesh import mesh_contacts
from tdem.contact import registry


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


def explicit_particles(blocks, block_diameters):
    """(positions (N, 3) m, radii (N,) m, label of particle k) of ``[[particles]]`` blocks
    ((where, entry) pairs) and their diameters (m, a list per block)."""

    radii = 0.5 * np.concatenate([np.zeros(0)] + [np.asarray(d, dtype=float) for d in block_diameters])
    blocks = [(where, entry) for where, entry in blocks if len(entry["positions"])]
    if not blocks:
        return np.zeros((0, 3)), np.zeros(0), lambda index: ""
    positions = np.concatenate([np.asarray(entry["positions"], dtype=float).reshape(-1, 3) for _, entry in blocks])
    block_start = np.cumsum([0] + [len(entry["positions"]) for _, entry in blocks])

    def label(index):
        block = int(np.searchsorted(block_start, index, side="right")) - 1
        return f"{blocks[block][0]}.positions[{index - block_start[block]}]"

    return positions, radii, label


def initial_overlaps(positions, radii, plane_walls, mesh_walls, periodic=None) -> InitialOverlaps:
    """Every overlap of the spheres (``positions`` m, ``radii`` m) with each other and with the
    walls (:class:`PlaneWall`, :class:`tdem.case.wall_mesh.WallMesh`); ``periodic``: (domain_min,
    domain_max, periodic axes) of a case with periodic sides, whose pairs touch by the minimum
    image."""

    depth, first, second, smaller = [], [], [], []
    if len(positions) > 1:
        a, b, separation = _pairs_by_image(positions, 2.0 * radii.max(), periodic)
        pair_depth = radii[a] + radii[b] - np.linalg.norm(separation, axis=1)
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


def _check_explicit_particles(file, blocks, block_diameters, simulation, plane_walls=(), mesh_walls=()):
    """Explicit particles must lie inside the domain, and overlap each other and the walls by at
    most ``[simulation].max_initial_overlap_ratio`` of the smaller diameter."""

    positions, radii, label = explicit_particles(blocks, block_diameters)
    if not len(positions):
        return
    low, high = np.asarray(simulation["domain_min"]), np.asarray(simulation["domain_max"])
    outside = np.nonzero(np.any((positions < low) | (positions > high), axis=1))[0]
    if outside.size:
        index = outside[0]
        raise CaseError(file, label(index),
                        f"particle at {positions[index].tolist()} lies outside the domain "
                        f"([simulation].domain_min {low.tolist()} to domain_max {high.tolist()})")
    periodic = (simulation["domain_min"], simulation["domain_max"],
                ["xyz".index(axis) for axis in simulation["periodic"]])
    overlaps = initial_overlaps(positions, radii, plane_walls, mesh_walls, periodic)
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


def _pairs_by_image(positions, reach: float, periodic):
    """The candidate pairs of :func:`_pairs_within` (i < j) and their separations (m), by the
    minimum image where ``periodic`` = (domain_min, domain_max, axes) is given: the images of
    the centres within ``reach`` (m) of a periodic face join the search."""
    if not periodic or not periodic[2]:
        a, b = _pairs_within(positions, reach)
        return a, b, positions[a] - positions[b]
    box = PeriodicBox(np.asarray(periodic[0], float), np.asarray(periodic[1], float), tuple(periodic[2]))
    points, _, owners = periodic_images(positions, np.full(len(positions), reach), box)
    a, b = _pairs_within(points, reach)
    a, b = owners[a], owners[b]
    pairs = np.unique(np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)[a != b], axis=0).reshape(-1, 2)
    a, b = pairs[:, 0], pairs[:, 1]
    return a, b, box.minimum_image(positions[a] - positions[b])


def _pairs_within(positions, reach: float):
    """Every pair (i < j, sorted by i then j) of ``positions`` (N, 3; m) closer than ``reach`` (m)
    is among the returned index arrays (a few more may be): particles binned into cells of edge
    ``reach``, each cell's pairs with itself and its 26 neighbours. NumPy only (SciPy's import
    alone takes longer than this for 10⁵ particles)."""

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


def _check_periodic_sides(file, simulation, walls, plane_walls, mesh_walls, largest_diameter: float):
    """Along a periodic axis the domain has no faces: gravity must have no component along it, a
    plane wall must be parallel to it (a floor normal to z in an x–y periodic box), and a mesh
    must stay a largest diameter off the periodic faces (its contacts are not imaged across
    them). ``walls``: the (where, entry) pairs of [[wall]]."""
    axes = [("xyz".index(axis), axis) for axis in simulation["periodic"]]
    if not axes:
        return
    for axis, name in axes:
        if simulation["gravity"][axis] != 0.0:
            raise CaseError(file, "[simulation].gravity",
                            f"has a {name} component ({simulation['gravity'][axis]:g} m/s²) along the periodic "
                            f"{name}: a sphere would fall through the period for ever; make {name} not periodic "
                            f"or give gravity no {name} component")
    where_of = {entry["name"]: where for where, entry in walls}
    for plane in plane_walls:
        for axis, name in axes:
            if plane.normal[axis] != 0.0:
                raise CaseError(file, f"{where_of[plane.name]}.plane.normal",
                                f"has an {name} component ({plane.normal[axis]:g}), so the plane crosses the periodic "
                                f"faces along {name} ([simulation].periodic): a plane wall of a periodic box must be "
                                "normal to an axis that is not periodic")
    low, high = np.asarray(simulation["domain_min"]), np.asarray(simulation["domain_max"])
    for mesh in mesh_walls:
        wall_name = mesh.name.split(".")[0]
        for axis, name in axes:
            nearest = min(mesh.vertices[:, axis].min() - low[axis], high[axis] - mesh.vertices[:, axis].max())
            if nearest < largest_diameter:
                raise CaseError(file, where_of.get(wall_name, f"[[wall]] {mesh.name!r}"),
                                f"mesh {mesh.name!r} comes within {nearest:.6g} m of a periodic face along {name} "
                                f"(less than the largest diameter, {largest_diameter:g} m): a mesh may not cross or "
                                "touch the periodic sides of [simulation].periodic")
