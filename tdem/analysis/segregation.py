"""Vertical segregation: mean height of each type (thesis Table 3) and the Lacey mixing index.

Lacey index (P. M. C. Lacey, "Developments in the theory of particle mixing", J. Appl. Chem. 4
(1954) 257–268), on the number fraction p of one type (by default the smallest) in cubic sample
cells:

    M = (σ0² − σ²) / (σ0² − σR²),  σ0² = p(1 − p) (fully segregated), σR² = p(1 − p)/n (random),

σ² the variance of the cells' number fractions, n the mean number of particles per used cell.
M ≈ 0 for a fully segregated bed, M ≈ 1 for a random mixture.
"""
from __future__ import annotations

import numpy as np

from tdem.analysis.regions import Region
from tdem.io.packing import Packing

LACEY_CELL_DIAMETERS = 2.0  # sample cell edge in largest diameters (our choice, documented)
LACEY_MIN_PARTICLES = 5  # cells with fewer particles are too noisy to sample


def mean_vertical_position(packing: Packing) -> dict:
    """Mean centre height z (m) of all particles and of each type."""
    out = {"all": float(packing.position[:, 2].mean()) if packing.n else None}
    for name in packing.present_types():
        out[name] = float(packing.position[packing.mask_of(name), 2].mean())
    return out


def smallest_type(packing: Packing) -> str:
    names = packing.present_types()
    return min(names, key=lambda n: float(packing.radius[packing.mask_of(n)].mean()))


def lacey_index(packing: Packing, region: Region, type_name: str | None = None,
                cell_m: float | None = None, min_particles: int = LACEY_MIN_PARTICLES) -> dict:
    """Lacey mixing index of ``type_name`` (default the smallest type) over cubic cells of edge
    ``cell_m`` (default 2 largest diameters) tiling the region's bounding box; centres in the region."""
    type_name = type_name or smallest_type(packing)
    cell_m = cell_m or LACEY_CELL_DIAMETERS * 2.0 * float(packing.radius.max())
    inside = region.contains(packing.position)
    pos = packing.position[inside]
    is_type = packing.mask_of(type_name)[inside]
    result = {"type": type_name, "cell_m": float(cell_m), "index": None, "n_cells": 0}
    if len(pos) == 0:
        return result
    keys = np.floor((pos - pos.min(axis=0)) / cell_m).astype(np.int64)
    _, cell = np.unique(keys, axis=0, return_inverse=True)
    cell = cell.reshape(-1)
    total = np.bincount(cell)
    of_type = np.bincount(cell, weights=is_type.astype(float))
    used = total >= min_particles
    if used.sum() < 2:
        return result
    p = is_type.mean()
    fractions = of_type[used] / total[used]
    var_segregated = p * (1 - p)
    var_random = var_segregated / total[used].mean()
    variance = fractions.var()
    index = (var_segregated - variance) / (var_segregated - var_random) if var_segregated > var_random else None
    result.update(index=None if index is None else float(index), n_cells=int(used.sum()),
                  mean_particles_per_cell=float(total[used].mean()), fraction=float(p))
    return result
