"""Size classes of a packing whose types draw their diameters from distributions: the particles
grouped by diameter, each class then a type of its own (:func:`class_packing`), so that every
per-type quantity of the analysis (coordination and partial CN, RDF, mean heights, vertical
profiles, Lacey index) is also had per size class.

The classes, in this order of choice:

- ``bins_m`` given: diameter bins with those edges (m); class k holds e_k ≤ d < e_(k+1), the last
  bin closed; a particle outside every bin is in no class.
- every type's sizes discrete (or fixed): one class per diameter the case lists with a share > 0
  (a particle's diameter matches a listed one to :data:`DIAMETER_MATCH_TOLERANCE`).
- otherwise number quantiles: ``quantile_classes`` classes holding about equal numbers of
  particles, bounded by the quantiles of all the particles' diameters (fewer classes where
  quantiles coincide).

Each class is named by its diameters in mm, ``"d 2.00–3.10 mm"`` (one diameter: ``"d 2.00 mm"``),
with the fewest decimals that tell the classes apart.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tdem.case.sizes import SizeDistribution
from tdem.io.packing import Packing

DEFAULT_QUANTILE_CLASSES = 4
# A particle's diameter (2 r, from run.h5) is a listed diameter when within this relative distance
# of it: the round-off of r = d/2 and of diameters read from a decimal file.
DIAMETER_MATCH_TOLERANCE = 1e-9
NAME_DECIMALS_MM = (2, 3, 4, 5, 6)  # the names' decimals of a mm: the fewest that keep the names apart
MM_PER_M = 1e3
SIZE_CLASS_METHODS = ("bins", "discrete", "quantiles")


@dataclass(frozen=True)
class SizeClasses:
    """Particles grouped by diameter: class k spans diameters ``d_min_m[k]``–``d_max_m[k]`` (m),
    is named ``names[k]``, and ``class_id`` (N,) is each particle's class (−1: in none);
    ``method`` is one of :data:`SIZE_CLASS_METHODS`."""

    names: tuple[str, ...]
    d_min_m: np.ndarray
    d_max_m: np.ndarray
    class_id: np.ndarray
    method: str

    def describe(self) -> list[dict]:
        """Each class's name, diameter range (m) and number of particles, for analysis.json."""
        counts = np.bincount(self.class_id[self.class_id >= 0], minlength=len(self.names))
        return [{"name": name, "d_min_m": float(low), "d_max_m": float(high), "count": int(count)}
                for name, low, high, count in zip(self.names, self.d_min_m, self.d_max_m, counts)]


def has_size_distribution(type_sizes: dict[str, SizeDistribution]) -> bool:
    """Whether any type draws its diameters from a distribution (rather than having one)."""
    return any(not sizes.is_fixed for sizes in type_sizes.values())


def class_names(d_min_m: np.ndarray, d_max_m: np.ndarray) -> tuple[str, ...]:
    """``"d 2.00–3.10 mm"`` for each class (``"d 2.00 mm"`` where the range is one diameter), with
    the fewest decimals of :data:`NAME_DECIMALS_MM` that leave no two names alike."""
    for decimals in NAME_DECIMALS_MM:
        names = []
        for low, high in zip(d_min_m, d_max_m):
            low_mm, high_mm = f"{low * MM_PER_M:.{decimals}f}", f"{high * MM_PER_M:.{decimals}f}"
            names.append(f"d {low_mm} mm" if low_mm == high_mm else f"d {low_mm}–{high_mm} mm")
        if len(set(names)) == len(names):
            break
    return tuple(names)


def _binned(diameter_m: np.ndarray, edges_m: np.ndarray, method: str) -> SizeClasses:
    """Classes e_k ≤ d < e_(k+1) (the last closed) for increasing edges (m)."""
    class_id = np.searchsorted(edges_m, diameter_m, side="right") - 1
    class_id[diameter_m == edges_m[-1]] = len(edges_m) - 2
    class_id[(class_id < 0) | (class_id > len(edges_m) - 2)] = -1
    return SizeClasses(class_names(edges_m[:-1], edges_m[1:]), edges_m[:-1], edges_m[1:],
                       class_id.astype(np.int64), method)


def _listed_diameters(type_sizes: dict[str, SizeDistribution]) -> np.ndarray:
    """Every diameter (m) the discrete and fixed types list with a share > 0, increasing."""
    listed = set()
    for sizes in type_sizes.values():
        if sizes.is_fixed:
            listed.add(sizes["diameter"])
        else:
            listed.update(d for d, share in zip(*sizes.number_fractions()) if share > 0.0)
    return np.array(sorted(listed))


def _discrete(diameter_m: np.ndarray, listed_m: np.ndarray) -> SizeClasses:
    """One class per listed diameter (m); a particle matching none is in no class."""
    nearest = np.abs(diameter_m[:, None] - listed_m[None, :]).argmin(axis=1)
    matches = np.abs(diameter_m - listed_m[nearest]) <= DIAMETER_MATCH_TOLERANCE * listed_m[nearest]
    class_id = np.where(matches, nearest, -1).astype(np.int64)
    return SizeClasses(class_names(listed_m, listed_m), listed_m, listed_m, class_id, "discrete")


def size_classes(diameter_m: np.ndarray, type_sizes: dict[str, SizeDistribution], bins_m=None,
                 quantile_classes: int = DEFAULT_QUANTILE_CLASSES) -> SizeClasses:
    """The size classes of particles of diameters ``diameter_m`` (N,) (m) whose types have the
    sizes ``type_sizes`` (by type name): by the bins ``bins_m`` (edges, m), else the listed
    diameters of discrete sizes, else ``quantile_classes`` number quantiles (module docstring)."""
    diameter_m = np.asarray(diameter_m, float).reshape(-1)
    if bins_m is not None:
        edges = np.asarray(bins_m, float)
        if edges.ndim != 1 or len(edges) < 2 or np.any(np.diff(edges) <= 0):
            raise ValueError(f"size bins must be two or more increasing diameters (m), got {bins_m!r}")
        return _binned(diameter_m, edges, "bins")
    if type_sizes and all(sizes.kind in ("fixed", "discrete") for sizes in type_sizes.values()):
        return _discrete(diameter_m, _listed_diameters(type_sizes))
    if quantile_classes < 1:
        raise ValueError(f"quantile_classes must be ≥ 1, got {quantile_classes!r}")
    edges = np.unique(np.quantile(diameter_m, np.linspace(0.0, 1.0, quantile_classes + 1)))
    if len(edges) < 2:  # every particle of one diameter: one class
        return _discrete(diameter_m, edges)
    return _binned(diameter_m, edges, "quantiles")


def class_packing(packing: Packing, classes: SizeClasses) -> Packing:
    """The packing with its size classes as its types (type id = class id, −1: no type; a class's
    diameter the mean of its particles'), in the same periodic domain."""
    diameter = 2.0 * packing.radius
    mean = np.array([diameter[classes.class_id == k].mean() if np.any(classes.class_id == k) else np.nan
                     for k in range(len(classes.names))])
    return Packing(packing.position, packing.radius, classes.class_id, classes.names, mean, packing.periodic)
