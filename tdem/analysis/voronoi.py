"""Radical (Laguerre, power) tessellation and the local packing density (thesis 3.1.2, eq. 18).

The radical cell of sphere i is the set of points q whose power |q − x_i|² − r_i² is smallest for i;
neighbouring cells meet on the radical plane of the two spheres (Gellatly & Finney 1982).
The cells are computed by Voro++ (C. H. Rycroft, Chaos 19 (2009) 041111) through its maintained
Python binding pyvoro2, in power mode with the sphere radii ("voro++ -r"), inside a non-periodic box
container: the tessellation domain's bounding box. Coordinates are handed to Voro++ in units of the
largest diameter, relative to the container's corner, since Voro++ works with fixed absolute
tolerances (cell volumes then add up to the container to ~1e-14 instead of ~1e-11 in metres).

boundary = "exclude" (default): a cell is *interior* when none of its faces lies on the container
and every vertex lies inside the domain. The others — cells at the walls and the floor, and cells
of the bed's top surface that reach above the domain's lid (the thesis removed those with a
0.001 m³ volume cut, 4.4.2) — are left out of every mean. The container is raised above the lid to
hold every centre; centres outside the domain's walls or below its floor (particles left on a
ramp, say) get no cell and count as excluded.
boundary = "clip" (box domains holding every centre): every cell is clipped to the box and used, so
the cells fill the box exactly.

In a periodic domain the container is periodic along the domain's periodic axes (Voro++'s
periodic container, pyvoro2's ``OrthorhombicCell``), one period long there whatever the
tessellation domain's extent: the cells fill the period, a cell reaching across a periodic face
is closed by its neighbours' images, and neither the faces nor the vertices beyond them make a
cell a boundary cell. Along the other axes the container is the domain's, as above.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import chain

import numpy as np
import pyvoro2

from tdem.analysis.regions import BoxRegion, Region, without_faces_along
from tdem.io.packing import Packing, PeriodicBox

BOUNDARY_MODES = ("exclude", "clip")
# "exclude": the container's top is raised to this many largest diameters above the highest centre,
# so that every centre lies inside it (Voro++ takes generators in the half-open box only).
CONTAINER_HEADROOM_DIAMETERS = 1.0
# A vertex counts as inside the domain up to this fraction of the domain's size outside it (round-off).
VERTEX_TOLERANCE_FRACTION = 1e-9
CELL_VOLUME_BINS = 30  # bins of each type's cell-volume histogram
HISTOGRAM_MIN_RELATIVE_SPAN = 1e-3  # narrowest histogram range, relative to the mean cell volume


@dataclass(frozen=True)
class RadicalCells:
    """Cell volume (m³) of each sphere (NaN: no cell, centre outside the container; 0: an empty
    cell, a sphere hidden by its neighbours' powers); ``interior`` marks cells untouched by the
    container and inside the domain, ``included`` the cells used in means."""

    volume: np.ndarray
    interior: np.ndarray
    included: np.ndarray
    boundary: str


def _domain_bounds(domain: Region) -> tuple[np.ndarray, np.ndarray]:
    """The axis-aligned bounding box (m) of a box or vertical-cylinder domain."""
    if isinstance(domain, BoxRegion):
        return np.asarray(domain.lo, float), np.asarray(domain.hi, float)
    ax, ay = domain.axis_xy
    return (np.array([ax - domain.radius, ay - domain.radius, domain.z0]),
            np.array([ax + domain.radius, ay + domain.radius, domain.z1]))


def _container(position: np.ndarray, radius: np.ndarray, domain: Region, boundary: str,
               periodic: PeriodicBox | None = None):
    """Voro++'s box container (lo, hi in m; one period along each periodic axis), the container's
    periodic flags per axis and the mask of centres inside it (the generators; along a periodic
    axis every centre is, Voro++ wrapping it into the period)."""
    lo, hi = _domain_bounds(domain)
    flags = np.zeros(3, dtype=bool)
    if periodic is not None:
        flags[list(periodic.axes)] = True
        lo, hi = np.where(flags, periodic.lo, lo), np.where(flags, periodic.hi, hi)

    def inside_container(lo, hi):
        return np.all(((position >= lo) & (position < hi)) | flags, axis=1)

    if boundary == "clip":
        inside = inside_container(lo, hi)
        if not inside.all():
            raise ValueError(f"boundary='clip': {int((~inside).sum())} sphere centres lie outside the "
                             f"tessellation domain ({domain.describe()}); give a domain holding every "
                             "particle or use boundary='exclude'")
        return lo, hi, flags, inside
    hi = hi.copy()
    if len(position) and not flags[2]:
        headroom = CONTAINER_HEADROOM_DIAMETERS * 2.0 * float(radius.max())
        hi[2] = max(hi[2], float(position[:, 2].max()) + headroom)
    return lo, hi, flags, inside_container(lo, hi)


def radical_cells(position: np.ndarray, radius: np.ndarray, domain: Region,
                  boundary: str = "exclude", periodic: PeriodicBox | None = None) -> RadicalCells:
    """Radical cell volumes (m³) of spheres (centres (N,3), radii (N,), m) in ``domain``, periodic
    along ``periodic``'s axes (a period must exceed the cells' reach, a few diameters)."""
    if boundary not in BOUNDARY_MODES:
        raise ValueError(f"boundary must be one of {BOUNDARY_MODES}, got {boundary!r}")
    if boundary == "clip" and not isinstance(domain, BoxRegion):
        raise ValueError("boundary='clip' needs a box domain; use 'exclude' for a cylinder")
    position = np.asarray(position, float).reshape(-1, 3)
    radius = np.asarray(radius, float).reshape(-1)
    n = len(radius)
    volume = np.full(n, np.nan)
    interior = np.zeros(n, dtype=bool)
    lo, hi, flags, generator = _container(position, radius, domain, boundary, periodic)
    index = np.nonzero(generator)[0]
    if len(index) == 0:
        return RadicalCells(volume, interior, interior.copy(), boundary)
    unit = 2.0 * float(radius.max()) if radius.max() > 0 else float(np.max(hi - lo))
    bounds = tuple(zip(np.zeros(3), (hi - lo) / unit))
    container = (pyvoro2.OrthorhombicCell(bounds, periodic=tuple(map(bool, flags))) if flags.any()
                 else pyvoro2.Box(bounds))
    cells = pyvoro2.compute((position[index] - lo) / unit, domain=container,
                            mode="power", radii=radius[index] / unit, return_vertices=True,
                            return_faces=True, return_adjacency=False, include_empty=True, output="cells")
    local = index[np.array([cell["id"] for cell in cells], dtype=np.int64)]
    volume[local] = np.array([cell["volume"] for cell in cells]) * unit**3
    off_container = np.array([all(face["adjacent_cell"] >= 0 for face in cell["faces"]) for cell in cells])
    n_vertices = np.array([len(cell["vertices"]) for cell in cells])
    flat = list(chain.from_iterable(cell["vertices"] for cell in cells))
    vertices = np.asarray(flat, float).reshape(-1, 3) * unit + lo
    tolerance = VERTEX_TOLERANCE_FRACTION * float(np.max(hi - lo))
    # along a periodic axis a cell reaching past the period is no boundary cell: no face there
    faced = without_faces_along(domain, tuple(np.nonzero(flags)[0]), float(np.max(hi - lo)))
    outside = faced.distance_to_boundary(vertices) < -tolerance
    vertices_inside = np.bincount(np.repeat(np.arange(len(cells)), n_vertices), weights=outside,
                                  minlength=len(cells)) == 0
    interior[local] = off_container & vertices_inside & (n_vertices > 0)
    included = interior if boundary == "exclude" else np.nan_to_num(volume) > 0
    return RadicalCells(volume=volume, interior=interior, included=included, boundary=boundary)


def cell_volume_histogram(volume: np.ndarray, bins: int = CELL_VOLUME_BINS) -> dict:
    """Histogram of cell volumes (m³): ``edges_m3`` (bins + 1, from the smallest to the largest
    cell), ``count`` per bin, ``mean_m3``."""
    if len(volume) == 0:
        return {"edges_m3": [], "count": [], "mean_m3": None}
    mean = float(volume.mean())
    low, high = float(volume.min()), float(volume.max())
    if high - low < HISTOGRAM_MIN_RELATIVE_SPAN * mean:  # equal cells (a lattice): a narrow range around them
        low, high = mean * (1.0 - HISTOGRAM_MIN_RELATIVE_SPAN), mean * (1.0 + HISTOGRAM_MIN_RELATIVE_SPAN)
    count, edges = np.histogram(volume, bins=bins, range=(low, high))
    return {"edges_m3": edges.tolist(), "count": count.tolist(), "mean_m3": mean}


def local_packing_density(packing: Packing, domain: Region, boundary: str = "exclude") -> dict:
    """Per particle φ_i = V_sphere,i / V_cell,i; means over included cells, per type and for all
    (in the packing's periodic domain, if it has one).

    Also the aggregate Σ V_sphere / Σ V_cell per type, the mean cell volume (m³) and each type's
    cell-volume histogram.
    """
    cells = radical_cells(packing.position, packing.radius, domain, boundary, packing.periodic)
    sphere_volume = 4.0 / 3.0 * np.pi * packing.radius**3
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = sphere_volume / cells.volume
    use = cells.included & np.isfinite(phi)
    out: dict = {"all": float(phi[use].mean()) if use.any() else None}
    aggregate, histograms = {}, {}
    for name in packing.present_types():
        sel = use & packing.mask_of(name)
        out[name] = float(phi[sel].mean()) if sel.any() else None
        aggregate[name] = float(sphere_volume[sel].sum() / cells.volume[sel].sum()) if sel.any() else None
        histograms[name] = cell_volume_histogram(cells.volume[sel])
    out["mean_cell_volume_m3"] = float(cells.volume[use].mean()) if use.any() else None
    out["n_cells_used"] = int(use.sum())
    out["n_cells_excluded"] = int(packing.n - use.sum())
    out["boundary"] = boundary
    out["domain"] = domain.describe()
    out["aggregate_by_type"] = aggregate
    out["cell_volume_histogram"] = histograms
    out["method"] = f"radical (Laguerre) tessellation, Voro++ power mode (pyvoro2 {pyvoro2.__version__})"
    return {"summary": out, "cells": cells, "phi": phi}
