"""Global packing density (thesis eq. 17) in a control region, counting the exact part of each sphere
the region cuts (along a periodic side of the domain, the parts reaching across a periodic face
too), and vertical profiles of packing density and number fraction.
"""
from __future__ import annotations

import numpy as np

from tdem.analysis.regions import Region, period_spanned_axes, without_faces_along
from tdem.case.periodic import periodic_images
from tdem.io.packing import Packing


def _sphere_volume_inside(position: np.ndarray, radius: np.ndarray, region: Region) -> np.ndarray:
    """Volume (m³) of each sphere inside the region; spheres far from the boundary count whole."""
    whole = 4.0 / 3.0 * np.pi * radius**3
    depth = region.distance_to_boundary(position)
    inside = depth >= radius
    outside = depth <= -radius  # conservative: the centre is ≥ r outside every face
    volume = np.where(inside, whole, 0.0)
    cut = ~inside & ~outside
    if cut.any():
        volume[cut] = region.sphere_volume_inside(position[cut], radius[cut])
    return volume


def solid_volume_inside(packing: Packing, region: Region) -> np.ndarray:
    """Volume (m³) of each sphere inside the region; spheres far from the boundary count whole.

    In a periodic domain a sphere's part reaching across a periodic face counts where it lies, at
    the far side of the period. Along a periodic axis the region covers whole it has no faces,
    and every sphere is whole along it; along one it covers in part, a sphere's image's part
    inside the region is added to its own."""
    if packing.periodic is None:
        return _sphere_volume_inside(packing.position, packing.radius, region)
    spanned = period_spanned_axes(region, packing.periodic)
    faced = without_faces_along(region, spanned, 2.0 * float(packing.radius.max(initial=0.0)))
    cut_axes = tuple(axis for axis in packing.periodic.axes if axis not in spanned)
    position, radius, original = periodic_images(packing.position, packing.radius, packing.periodic, cut_axes)
    return np.bincount(original, weights=_sphere_volume_inside(position, radius, faced), minlength=packing.n)


def packing_density(packing: Packing, region: Region) -> float:
    """φ = (solid volume inside the region) / (region volume), dimensionless."""
    if region.volume <= 0:
        return float("nan")
    return float(solid_volume_inside(packing, region).sum() / region.volume)


def vertical_profiles(packing: Packing, region: Region, slab_m: float) -> dict:
    """Slabs of thickness ``slab_m`` (m) across the region's height: packing density per slab (exact
    sphere cuts), number fraction of each type (by centres in the slab) and solid fraction per type."""
    z0, z1 = region.z_range
    n_slabs = max(1, int(np.floor((z1 - z0) / slab_m)))
    edges = z0 + slab_m * np.arange(n_slabs + 1)
    names = packing.present_types()
    phi, counts = [], {name: [] for name in names}
    phi_type = {name: [] for name in names}
    for lo, hi in zip(edges[:-1], edges[1:]):
        slab = region.with_z(lo, hi)
        vol = solid_volume_inside(packing, slab)
        phi.append(float(vol.sum() / slab.volume))
        in_slab = slab.contains(packing.position)
        for name in names:
            mask = packing.mask_of(name)
            counts[name].append(int((in_slab & mask).sum()))
            phi_type[name].append(float(vol[mask].sum() / slab.volume))
    total = np.sum([counts[n] for n in names], axis=0) if names else np.zeros(n_slabs)
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = {n: np.where(total > 0, np.asarray(counts[n]) / total, np.nan).tolist() for n in names}
    return {"z_m": (0.5 * (edges[:-1] + edges[1:])).tolist(), "slab_m": float(slab_m),
            "packing_density": phi, "packing_density_by_type": phi_type,
            "number_fraction": fraction, "count": counts}
