"""Contacts and coordination numbers (thesis 3.1.4, eq. 20–21; partial CN, 3.1.8).

Two spheres i, j are in contact when their centre distance ≤ (r_i + r_j)(1 + tolerance).
tolerance = 0 is the thesis' (and LIGGGHTS') criterion, eq. 21; Zhang et al. (2001) used a contact
distance of 1.01 d, i.e. tolerance = 0.01. A sphere touches a wall when its centre lies within
r (1 + tolerance) of the wall surface. Wall contacts are counted separately and are *not* part of
the coordination number unless asked for. Along a periodic side of the domain the centre distance is
that of the nearest images (:mod:`.periodic`), as the solver's contacts act.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from tdem.case.periodic import tree_frame
from tdem.case.wall_mesh import mesh_contacts
from tdem.io.packing import Packing, PeriodicBox

THESIS_CONTACT_TOLERANCE = 0.0  # eq. 21: contact at d = r1 + r2 (LIGGGHTS cannot change it)
ZHANG2001_CONTACT_TOLERANCE = 0.01  # Zhang et al. (2001): contact distance 1.01 d
# Spheres that touch exactly (lattices) must not be lost to round-off in |x_i − x_j|: the contact
# distance is widened by this relative amount (1e-11 m on a 10 mm sphere, far below DEM overlaps).
ROUND_OFF_SLACK = 1e-9


def _separation(periodic: PeriodicBox | None, separation: np.ndarray) -> np.ndarray:
    """Centre separations (m), by the minimum image along the periodic axes."""
    return separation if periodic is None else periodic.minimum_image(separation)


def contact_pairs(position: np.ndarray, radius: np.ndarray, tolerance: float = 0.0,
                  periodic: PeriodicBox | None = None) -> np.ndarray:
    """All sphere pairs (i < j) with |x_i − x_j| ≤ (r_i + r_j)(1 + tolerance), as a (P, 2) array;
    along ``periodic``'s axes |x_i − x_j| is the nearest images' distance (a period must exceed
    twice the widest contact distance, as in the solver).

    Uses a k-d tree with the largest possible contact distance, then the exact per-pair criterion.
    """
    n = len(radius)
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    # Per-particle search radius: the widest a contact with i can be, (r_i + r_max)(1 + tol).
    search = 2.0 * float(radius.max()) * (1.0 + tolerance + 2 * ROUND_OFF_SLACK)
    frame = tree_frame(position, periodic, search)
    tree = cKDTree(frame.coordinates(position), boxsize=frame.boxsize)
    pairs = tree.query_pairs(search, output_type="ndarray")
    if pairs.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    gap = np.linalg.norm(_separation(periodic, position[pairs[:, 0]] - position[pairs[:, 1]]), axis=1)
    touching = gap <= (radius[pairs[:, 0]] + radius[pairs[:, 1]]) * (1.0 + tolerance + ROUND_OFF_SLACK)
    return pairs[touching].astype(np.int64)


def contact_pairs_brute_force(position, radius, tolerance: float = 0.0,
                              periodic: PeriodicBox | None = None) -> np.ndarray:
    """O(N²) reference for :func:`contact_pairs` (tests only)."""
    gap = np.linalg.norm(_separation(periodic, position[:, None, :] - position[None, :, :]), axis=-1)
    touching = gap <= (radius[:, None] + radius[None, :]) * (1.0 + tolerance + ROUND_OFF_SLACK)
    i, j = np.nonzero(np.triu(touching, k=1))
    return np.stack([i, j], axis=1)


@dataclass(frozen=True)
class WallContacts:
    """Per-particle number of wall contacts (one per touched plane or distinct touch point)."""

    per_particle: np.ndarray  # (N,) int
    per_wall: dict  # wall name -> number of particle contacts with it


def wall_contacts(position: np.ndarray, radius: np.ndarray, plane_walls=(), mesh_walls=(),
                  tolerance: float = 0.0) -> WallContacts:
    """Sphere–wall contacts: centre within r (1 + tolerance) of a plane or of a mesh triangle.

    Mesh contacts are the local minima of the distance to the surface, the rule the solver
    applies (:func:`tdem.case.wall_mesh.mesh_contacts`): one at a shared edge or vertex, one over a convex
    seam, and one per face in an inner corner (two or three in a box corner).
    """
    n = len(radius)
    per_particle = np.zeros(n, dtype=np.int64)
    per_wall: dict[str, int] = {}
    reach = radius * (1.0 + tolerance + ROUND_OFF_SLACK)
    for wall in plane_walls:
        distance = np.abs((position - wall.point) @ wall.normal)
        touching = distance <= reach
        per_particle += touching
        per_wall[wall.name] = int(touching.sum())
    if n == 0:
        return WallContacts(per_particle, per_wall)
    for wall in mesh_walls:
        touches = mesh_contacts(position, reach, wall.vertices, wall.faces)
        per_particle += np.bincount(touches.particle, minlength=n)
        per_wall[wall.name] = len(touches.particle)
    return WallContacts(per_particle, per_wall)


def contacts_per_particle(n: int, pairs: np.ndarray) -> np.ndarray:
    """Number of sphere contacts of each particle (its coordination number Z_i)."""
    return np.bincount(pairs.reshape(-1), minlength=n) if n else np.zeros(0, dtype=np.int64)


def coordination_numbers(packing: Packing, pairs: np.ndarray, wall_per_particle=None,
                         include_walls: bool = False, tolerance: float = 0.0, reference=None) -> dict:
    """Mean CN of all particles, of each type, and partial CN "<A>-<B>" for every ordered pair.

    ``reference`` (boolean mask, default all): average only over these particles (e.g. those away from
    the walls); their contacts with every particle count.

    Partial CN "A-B" = (number of A–B contacts) / (number of A particles): the mean number of
    B-neighbours of an A-particle. Hence Σ_B CN(A-B) = CN(A), and N_A CN(A-B) = N_B CN(B-A).
    With ``include_walls`` wall contacts are added to each particle's count (not to the partials).
    """
    n = packing.n
    z = contacts_per_particle(n, pairs).astype(float)
    if include_walls and wall_per_particle is not None:
        z = z + wall_per_particle
    names = packing.present_types()
    ref = np.ones(n, dtype=bool) if reference is None else np.asarray(reference, dtype=bool)
    result: dict = {"all": float(z[ref].mean()) if ref.any() else 0.0}
    for name in names:
        sel = ref & packing.mask_of(name)
        result[name] = float(z[sel].mean()) if sel.any() else None
    t = packing.type_id
    for a in names:
        ia = packing.type_names.index(a)
        is_ref_a = ref & (t == ia)
        n_a = int(is_ref_a.sum())
        for b in names:
            ib = packing.type_names.index(b)
            # the A-end of every contact whose other end is a B-particle
            ends_a = np.concatenate([pairs[:, 0][t[pairs[:, 1]] == ib], pairs[:, 1][t[pairs[:, 0]] == ib]])
            result[f"{a}-{b}"] = float(is_ref_a[ends_a].sum() / n_a) if n_a else None
    result["contact_tolerance"] = float(tolerance)
    result["includes_wall_contacts"] = bool(include_walls)
    return result


def coordination_histograms(packing: Packing, pairs: np.ndarray) -> dict:
    """Distribution of Z_i per type and for all: {"all": {"z": [0..max], "count": [...]}, ...}."""
    z = contacts_per_particle(packing.n, pairs)
    out = {}
    for name, mask in [("all", np.ones(packing.n, bool))] + [(t, packing.mask_of(t)) for t in packing.present_types()]:
        counts = np.bincount(z[mask], minlength=1)
        out[name] = {"z": list(range(len(counts))), "count": counts.tolist()}
    return out
