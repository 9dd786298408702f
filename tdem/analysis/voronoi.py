"""Radical (Laguerre, power) tessellation and the local packing density (thesis 3.1.2, eq. 18).

The radical cell of sphere i is the set of points q whose power |q − x_i|² − r_i² is smallest for i;
neighbouring cells meet on the radical plane of the two spheres (Gellatly & Finney 1982).
It is computed with SciPy's Qhull as the lower convex hull of the lifted points
(x_i, |x_i|² − r_i²) in 4-D: each lower facet is a tetrahedron of the regular triangulation and its
hyperplane w = 2 p·x + c gives the cell vertex p = −n_xyz / (2 n_w) (Aurenhammer 1987).
26 far-away zero-radius "ghost" sites close every cell. A cell all of whose vertices lie inside the
container is *interior*; the others touch the container boundary, or the open top of the bed.

boundary = "exclude" (default) leaves those boundary cells out of every mean, which removes both the
wall cells and the cells of the bed's top surface that the thesis had to remove by a volume cut
(4.4.2). boundary = "clip" (box containers only) clips them to the box with a half-space
intersection of their radical planes and the box faces, so the cells fill the box exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection

from .regions import BoxRegion, Region
from .runfile import Packing

BOUNDARY_MODES = ("exclude", "clip")
GHOST_DISTANCE_FACTOR = 4.0  # ghosts at ± this many domain sizes from the domain centre


@dataclass(frozen=True)
class RadicalCells:
    """Cell volume (m³) of each sphere; ``included`` marks the cells used in means."""

    volume: np.ndarray
    interior: np.ndarray
    included: np.ndarray
    boundary: str


def _domain_bounds(domain: Region) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(domain, BoxRegion):
        return np.asarray(domain.lo, float), np.asarray(domain.hi, float)
    ax, ay = domain.axis_xy
    return (np.array([ax - domain.radius, ay - domain.radius, domain.z0]),
            np.array([ax + domain.radius, ay + domain.radius, domain.z1]))


def _ghost_sites(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    centre, size = 0.5 * (lo + hi), float(np.max(hi - lo))
    offsets = np.stack(np.meshgrid(*[[-1.0, 0.0, 1.0]] * 3, indexing="ij"), -1).reshape(-1, 3)
    offsets = offsets[np.any(offsets != 0, axis=1)]
    return centre + GHOST_DISTANCE_FACTOR * size * offsets


def radical_cells(position: np.ndarray, radius: np.ndarray, domain: Region,
                  boundary: str = "exclude") -> RadicalCells:
    """Radical cell volumes of spheres (centres (N,3), radii (N,), m) inside ``domain``."""
    if boundary not in BOUNDARY_MODES:
        raise ValueError(f"boundary must be one of {BOUNDARY_MODES}, got {boundary!r}")
    if boundary == "clip" and not isinstance(domain, BoxRegion):
        raise ValueError("boundary='clip' needs a box domain; use 'exclude' for a cylinder")
    n = len(radius)
    lo, hi = _domain_bounds(domain)
    shift = 0.5 * (lo + hi)
    sites = np.concatenate([position, _ghost_sites(lo, hi)]) - shift
    weights = np.concatenate([radius, np.zeros(26)])
    lifted_w = (sites**2).sum(axis=1) - weights**2
    hull = ConvexHull(np.column_stack([sites, lifted_w]))
    eq = hull.equations
    lower = eq[:, 3] < -1e-12 * np.abs(eq[:, :3]).max()
    simplices, eq = hull.simplices[lower], eq[lower]
    vertex = -eq[:, :3] / (2.0 * eq[:, 3:4]) + shift  # power vertex of each regular tetrahedron
    owner = simplices.ravel()
    tet = np.repeat(np.arange(len(simplices)), 4)
    order = np.argsort(owner, kind="stable")
    owner, tet = owner[order], tet[order]
    starts = np.searchsorted(owner, np.arange(n + 1))
    tol = 1e-9 * float(np.max(hi - lo))
    vertex_inside = domain.contains(vertex) if tol == 0 else _contains_with_tolerance(domain, vertex, tol)
    volume = np.full(n, np.nan)
    interior = np.zeros(n, dtype=bool)
    for i in range(n):
        tets = tet[starts[i]:starts[i + 1]]
        if len(tets) == 0:
            continue  # hidden site (a sphere swallowed by its neighbours' powers): no cell
        if vertex_inside[tets].all():
            interior[i] = True
            volume[i] = ConvexHull(vertex[tets]).volume
        elif boundary == "clip":
            neighbours = np.unique(simplices[tets])
            volume[i] = _clipped_cell_volume(i, neighbours[neighbours != i], sites + shift, lifted_w, shift, domain)
    included = interior if boundary == "exclude" else np.isfinite(volume)
    return RadicalCells(volume=volume, interior=interior, included=included, boundary=boundary)


def _contains_with_tolerance(domain: Region, points: np.ndarray, tol: float) -> np.ndarray:
    return domain.distance_to_boundary(points) >= -tol


def _clipped_cell_volume(i, neighbours, sites, lifted_w, shift, box: BoxRegion) -> float:
    """Volume of cell i ∩ box: the half-spaces 2 q·(x_j − x_i) ≤ w_j − w_i and the box faces."""
    x = sites - shift  # lifted weights were computed in shifted coordinates
    a = 2.0 * (x[neighbours] - x[i])
    b = -(lifted_w[neighbours] - lifted_w[i])
    lo, hi = np.asarray(box.lo) - shift, np.asarray(box.hi) - shift
    eye = np.eye(3)
    halfspaces = np.vstack([np.column_stack([a, b]), np.column_stack([eye, -hi]), np.column_stack([-eye, lo])])
    inner = _interior_point(halfspaces)
    if inner is None:
        return 0.0
    cell = HalfspaceIntersection(halfspaces, inner)
    return float(ConvexHull(cell.intersections).volume)


def _interior_point(halfspaces: np.ndarray):
    """Chebyshev centre of {A q + b ≤ 0} (a point deepest inside), or None if the set is empty."""
    from scipy.optimize import linprog
    a, b = halfspaces[:, :3], halfspaces[:, 3]
    norm = np.linalg.norm(a, axis=1)
    res = linprog(c=[0, 0, 0, -1], A_ub=np.column_stack([a, norm]), b_ub=-b,
                  bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    if not res.success or res.x[3] <= 0:
        return None
    return res.x[:3]


def local_packing_density(packing: Packing, domain: Region, boundary: str = "exclude") -> dict:
    """Per particle φ_i = V_sphere,i / V_cell,i; means over included cells, per type and for all.

    Also the aggregate Σ V_sphere / Σ V_cell per type and the mean cell volume (m³).
    """
    cells = radical_cells(packing.position, packing.radius, domain, boundary)
    sphere_volume = 4.0 / 3.0 * np.pi * packing.radius**3
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = sphere_volume / cells.volume
    use = cells.included & np.isfinite(phi)
    out: dict = {"all": float(phi[use].mean()) if use.any() else None}
    aggregate = {}
    for name in packing.present_types():
        sel = use & packing.mask_of(name)
        out[name] = float(phi[sel].mean()) if sel.any() else None
        aggregate[name] = float(sphere_volume[sel].sum() / cells.volume[sel].sum()) if sel.any() else None
    out["mean_cell_volume_m3"] = float(cells.volume[use].mean()) if use.any() else None
    out["n_cells_used"] = int(use.sum())
    out["n_cells_excluded"] = int(packing.n - use.sum())
    out["boundary"] = boundary
    out["domain"] = domain.describe()
    out["aggregate_by_type"] = aggregate
    out["method"] = "radical (Laguerre) tessellation, lifted convex hull (SciPy Qhull)"
    return {"summary": out, "cells": cells, "phi": phi}
