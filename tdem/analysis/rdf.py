"""Radial distribution function g(r) per type and per type pair (thesis eq. 19):

    g(r) = V/N · dN(r) / (4π r² dr),

averaged over reference particles; dN(r) counts neighbour centres in the shell [r, r + dr).
For a pair "A-B" the references are A-particles and the neighbours B-particles, V/N = V/N_B.

A finite container leaves part of the shells of references near its walls empty, so the plain
formula falls below 1 as r grows. ``edge_correction``:
- ``"shell"`` (default): each reference's shell volume is multiplied by the fraction of that shell
  inside the region (exact slice geometry, :mod:`.intersections`), so
  g(r) = Σ_i dN_i / (ρ_B Σ_i f_i(r) V_shell(r)) — the Ripley/Kerr isotropic estimator.
- ``"guard"``: only references farther than r_max from every face of the region (f_i = 1).
- ``"none"``: the thesis formula as printed, every reference, no correction.
Only centres inside the region count, as references and as neighbours.

In a periodic domain, along each periodic axis the region covers whole (the default control
region does), distances are those of the nearest images and the region has no faces there: a
shell leaving through one face re-enters through the other, so it needs no correction along that
axis (with all three axes periodic none at all: the normalisation is the whole box's volume).
There the range is at most half the shortest such period, beyond which the nearest image no
longer holds every neighbour within r. Along a periodic axis the region does not cover, it is a
bounded region like any other.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from tdem.analysis.regions import Region, period_spanned_axes, without_faces_along
from tdem.case.periodic import tree_frame
from tdem.io.packing import Packing, PeriodicBox

THESIS_BIN_WIDTH_DIAMETERS = 0.02  # thesis 3.2.1: "Δr was set to 0.02" (of a diameter)
RDF_RANGE_DIAMETERS = 5.0
EDGE_CORRECTIONS = ("shell", "guard", "none")
# Where rdf_peaks looks, in diameters: the contact peak between these, and the two parts of the
# split second peak of a dense monosized packing ("the second peak splits into two peaks which
# develop at √3 d and 2 d", the thesis on the RDF) in windows that meet at 1.88 d, between the two.
CONTACT_PEAK_WINDOW_DIAMETERS = (0.5, 1.5)
SQRT3_PEAK_WINDOW_DIAMETERS = (1.55, 1.88)
TWO_D_PEAK_WINDOW_DIAMETERS = (1.88, 2.2)
_COARSE_RADII = 64  # shell fractions are smooth in r: evaluate on this many radii and interpolate
_CHUNK = 4096  # references per call of the shell-fraction geometry (bounds its temporary arrays)


def _summed_shell_fraction(region: Region, refs: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Σ_i f_i(r) over references for each r in ``radii``: f_i = fraction of the sphere of radius r
    around reference i inside the region."""
    depth = region.distance_to_boundary(refs)
    total = np.zeros(len(radii))
    for k, r in enumerate(radii):
        cut = refs[depth < r]
        total[k] = len(refs) - len(cut)
        for start in range(0, len(cut), _CHUNK):
            centres = cut[start:start + _CHUNK]
            total[k] += region.surface_fraction_inside(centres, np.full(len(centres), r)).sum()
    return total


def radial_distribution(ref_positions: np.ndarray, nbr_positions: np.ndarray, region: Region,
                        bin_width_m: float, r_max_m: float, edge_correction: str = "shell",
                        same_set: bool = False, periodic: PeriodicBox | None = None) -> dict:
    """g(r) of neighbours around references, both given as centres (m) and filtered to the region;
    ``periodic``: the domain's periodic sides (the region open along those it covers whole, the
    range cut to half the shortest of their periods).

    Returns {"r_m": bin centres, "g": values, "n_references": ..., "edge_correction": ...}.
    """
    if edge_correction not in EDGE_CORRECTIONS:
        raise ValueError(f"edge_correction must be one of {EDGE_CORRECTIONS}, got {edge_correction!r}")
    refs = ref_positions[region.contains(ref_positions)]
    nbrs = nbr_positions[region.contains(nbr_positions)]
    open_axes = period_spanned_axes(region, periodic)
    if open_axes:
        r_max_m = min(r_max_m, 0.5 * float(min(periodic.period[axis] for axis in open_axes)))
    boundary = without_faces_along(region, open_axes, r_max_m)  # its faces: the ones a shell can meet
    if edge_correction == "guard":
        refs = refs[boundary.distance_to_boundary(refs) >= r_max_m]
    n_bins = int(round(r_max_m / bin_width_m))
    edges = bin_width_m * np.arange(n_bins + 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    result = {"r_m": centres.tolist(), "g": [float("nan")] * n_bins, "n_references": int(len(refs)),
              "n_neighbours": int(len(nbrs)), "bin_width_m": float(bin_width_m),
              "edge_correction": edge_correction}
    if len(refs) == 0 or len(nbrs) == 0:
        return result
    # pairs per bin (edges[k-1], edges[k]]; entry 0 (distance 0: a particle with itself) is dropped
    frame = tree_frame(np.concatenate([refs, nbrs]), periodic, r_max_m, open_axes)
    dn = (cKDTree(frame.coordinates(refs), boxsize=frame.boxsize)
          .count_neighbors(cKDTree(frame.coordinates(nbrs), boxsize=frame.boxsize), edges, cumulative=False)[1:]
          .astype(float))
    shell_volume = 4.0 / 3.0 * np.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
    n_nbr = len(nbrs) - (1 if same_set else 0)  # a reference is not its own neighbour
    density = n_nbr / region.volume
    if edge_correction == "shell":
        coarse = np.linspace(0.0, r_max_m, _COARSE_RADII + 1)[1:]
        summed = _summed_shell_fraction(boundary, refs, coarse)
        reference_weight = np.interp(centres, np.concatenate([[0.0], coarse]),
                                     np.concatenate([[len(refs)], summed]))
    else:
        reference_weight = np.full(n_bins, float(len(refs)))
    with np.errstate(invalid="ignore", divide="ignore"):
        g = dn / (density * shell_volume * reference_weight)
    result["g"] = g.tolist()
    return result


def rdf_peaks(r_m, g, diameter_m: float) -> dict:
    """Positions (m) of the first peak (the first local maximum with g > 1 in
    CONTACT_PEAK_WINDOW_DIAMETERS: the contact peak) and of the two parts of a split second peak:
    local maxima near √3 d (SQRT3_PEAK_WINDOW_DIAMETERS) and near 2 d (TWO_D_PEAK_WINDOW_DIAMETERS),
    present only when each is a maximum inside its window, at least one bin lies between them and
    the minimum there is below both."""
    r, g = np.asarray(r_m, float), np.nan_to_num(np.asarray(g, float))
    x = r / diameter_m

    def window_max(lo, hi):
        idx = np.nonzero((x >= lo) & (x <= hi))[0]
        if len(idx) < 3:
            return None
        k = idx[np.argmax(g[idx])]
        interior = idx[0] < k < idx[-1] and g[k] > 0
        return int(k) if interior else None

    first = None
    contact_lo, contact_hi = CONTACT_PEAK_WINDOW_DIAMETERS
    for k in np.nonzero((x >= contact_lo) & (x <= contact_hi))[0]:
        if g[k] > 1 and g[k] >= g[k - 1] and (k + 1 == len(g) or g[k] > g[k + 1]):
            first = int(k)
            break
    near_sqrt3, near_2 = window_max(*SQRT3_PEAK_WINDOW_DIAMETERS), window_max(*TWO_D_PEAK_WINDOW_DIAMETERS)
    split = near_sqrt3 is not None and near_2 is not None and near_2 > near_sqrt3 + 1
    if split:
        dip = g[near_sqrt3 + 1:near_2].min()
        split = dip < g[near_sqrt3] and dip < g[near_2]
    return {"first_peak_m": float(r[first]) if first is not None else None,
            "first_peak_g": float(g[first]) if first is not None else None,
            "split_second_peak": bool(split),
            "sqrt3_peak_m": float(r[near_sqrt3]) if split else None,
            "two_d_peak_m": float(r[near_2]) if split else None}


def type_rdfs(packing: Packing, region: Region, bin_width_diameters: float = THESIS_BIN_WIDTH_DIAMETERS,
              range_diameters: float = RDF_RANGE_DIAMETERS, edge_correction: str = "shell",
              pairs: bool = True) -> dict:
    """g(r) for each type ("large") and each ordered type pair ("large-small"), with peaks; in the
    packing's periodic domain, if it has one.

    Lengths scale with d: the type's mean diameter, or the contact distance r_A + r_B for a pair.
    """
    names = packing.present_types()
    mean_radius = {n: float(packing.radius[packing.mask_of(n)].mean()) for n in names}
    jobs = [(n, n) for n in names] + ([(a, b) for a in names for b in names if a != b] if pairs else [])
    out = {}
    for a, b in jobs:
        d = mean_radius[a] + mean_radius[b]
        res = radial_distribution(packing.position[packing.mask_of(a)], packing.position[packing.mask_of(b)],
                                  region, bin_width_diameters * d, range_diameters * d, edge_correction,
                                  same_set=(a == b), periodic=packing.periodic)
        res["diameter_m"] = d
        res["peaks"] = rdf_peaks(res["r_m"], res["g"], d)
        out[a if a == b else f"{a}-{b}"] = res
    return out
