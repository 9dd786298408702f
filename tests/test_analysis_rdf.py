"""g(r): lattice peaks at d, √2 d, √3 d, 2 d; an ideal gas has g ≈ 1 once the container edge is corrected."""
import numpy as np
import pytest

from lattices import fcc
from tdem.analysis.rdf import radial_distribution, rdf_peaks, type_rdfs
from tdem.analysis.regions import BoxRegion, CylinderRegion
from tdem.io.packing import Packing
from tolerances import COORDINATE_ROUND_OFF_M, ROUND_OFF

D = 0.01  # m
BIN_M = 0.02 * D
# a peak is placed at its bin's centre, at most half a bin from the shell (measured: 0.5, 0.1 and
# 0.5 bins for the shells at d, √3 d and 2 d)
PEAK_TOLERANCE_M = 0.5 * BIN_M + COORDINATE_ROUND_OFF_M


def test_fcc_rdf_has_peaks_only_at_the_neighbour_shells():
    pos = fcc(D, (6, 6, 6))
    box = BoxRegion(tuple(pos.min(0) - 1e-6), tuple(pos.max(0) + 1e-6))
    res = radial_distribution(pos, pos, box, BIN_M, 2.2 * D, edge_correction="shell", same_set=True)
    r, g = np.asarray(res["r_m"]) / D, np.asarray(res["g"])
    shells = [1.0, np.sqrt(2), np.sqrt(3), 2.0]
    near_shell = np.any(np.abs(r[:, None] - shells) <= 0.02, axis=1)
    assert np.all(g[~near_shell] == 0)
    for s in shells:
        assert g[np.abs(r - s) <= 0.02].max() > 3
    peaks = rdf_peaks(res["r_m"], res["g"], D)
    assert peaks["first_peak_m"] == pytest.approx(D, abs=PEAK_TOLERANCE_M)
    assert peaks["split_second_peak"]
    assert peaks["sqrt3_peak_m"] == pytest.approx(np.sqrt(3) * D, abs=PEAK_TOLERANCE_M)
    assert peaks["two_d_peak_m"] == pytest.approx(2 * D, abs=PEAK_TOLERANCE_M)


def ideal_gas(n, region_lo, region_hi, seed=0):
    return np.random.default_rng(seed).uniform(region_lo, region_hi, (n, 3))


def coarse(g, k=25):
    g = np.asarray(g)
    return g[: len(g) // k * k].reshape(-1, k).mean(axis=1)


def test_ideal_gas_rdf_is_one_with_the_shell_correction_and_falls_without():
    box = BoxRegion((0.0, 0.0, 0.0), (0.1, 0.1, 0.1))
    pos = ideal_gas(2000, box.lo, box.hi)
    d = 0.004  # r_max = 5 d = 0.2 of the box edge
    corrected = radial_distribution(pos, pos, box, 0.02 * d, 5 * d, "shell", same_set=True)
    plain = radial_distribution(pos, pos, box, 0.02 * d, 5 * d, "none", same_set=True)
    g_corr, g_plain = coarse(corrected["g"]), coarse(plain["g"])
    assert np.all(np.abs(g_corr[2:] - 1) < 0.05)
    assert abs(g_corr[4:].mean() - 1) < 0.02
    # uncorrected: shells of references near the walls are cut, g(r_max) ≈ 1 − 3 r / (2 L) ≈ 0.7
    assert g_plain[-1] < 0.8
    assert g_plain[-1] == pytest.approx(1 - 1.5 * 5 * d / 0.1, abs=0.04)


def test_ideal_gas_rdf_is_one_in_a_cylinder_with_the_shell_correction():
    rng = np.random.default_rng(2)
    n = 2500
    rho, phi = 0.05 * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * np.pi, n)
    pos = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(0, 0.08, n)])
    cyl = CylinderRegion((0.0, 0.0), 0.05, 0.0, 0.08)
    res = radial_distribution(pos, pos, cyl, 0.02 * 0.004, 5 * 0.004, "shell", same_set=True)
    assert abs(coarse(res["g"])[4:].mean() - 1) < 0.02


def test_guard_references_keep_g_near_one_for_an_ideal_gas():
    box = BoxRegion((0.0, 0.0, 0.0), (0.1, 0.1, 0.1))
    pos = ideal_gas(2000, box.lo, box.hi, seed=5)
    res = radial_distribution(pos, pos, box, 0.02 * 0.004, 5 * 0.004, "guard", same_set=True)
    assert res["n_references"] < 2000
    assert abs(coarse(res["g"])[4:].mean() - 1) < 0.03


def test_pair_rdf_of_two_independent_gases_is_one_per_type_pair():
    box = BoxRegion((0.0, 0.0, 0.0), (0.1, 0.1, 0.1))
    pos = ideal_gas(2000, box.lo, box.hi, seed=7)
    types = (np.arange(2000) % 2).astype(int)
    packing = Packing(pos, np.where(types == 0, 0.002, 0.001), types, ("large", "small"), np.array([0.004, 0.002]))
    rdfs = type_rdfs(packing, box)
    assert set(rdfs) == {"large", "small", "large-small", "small-large"}
    assert rdfs["large-small"]["diameter_m"] == pytest.approx(0.003, rel=ROUND_OFF, abs=0)
    for key in rdfs:
        assert abs(coarse(rdfs[key]["g"])[4:].mean() - 1) < 0.03
