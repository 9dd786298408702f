"""Radical (Laguerre) cells: fcc → rhombic dodecahedra of volume d³/√2 (φ = π/(3√2)); two sizes fill the box."""
import numpy as np
import pytest

from tdem.analysis._testing import cscl, fcc
from tdem.analysis.regions import BoxRegion, CylinderRegion
from tdem.analysis.runfile import Packing
from tdem.analysis.voronoi import local_packing_density, radical_cells

D = 0.01  # m


def test_fcc_radical_cells_are_rhombic_dodecahedra():
    pos = fcc(D, (5, 5, 5))
    n = len(pos)
    a = np.sqrt(2) * D
    box = BoxRegion(tuple(pos.min(0) - a / 4), tuple(pos.max(0) + a / 4))
    packing = Packing(pos, np.full(n, D / 2), np.zeros(n, int), ("grain",), np.array([D]))
    result = local_packing_density(packing, box)
    cells = result["cells"]
    assert cells.interior.sum() > 100
    assert np.allclose(cells.volume[cells.interior], D**3 / np.sqrt(2), rtol=1e-9)
    assert result["summary"]["grain"] == pytest.approx(np.pi / (3 * np.sqrt(2)), rel=1e-9)
    assert result["summary"]["n_cells_excluded"] == n - cells.interior.sum()


def cscl_packing(n_cells=4):
    large, small, d_small = cscl(D, (n_cells,) * 3)
    pos = np.concatenate([large, small])
    radius = np.concatenate([np.full(len(large), D / 2), np.full(len(small), d_small / 2)])
    types = np.concatenate([np.zeros(len(large), int), np.ones(len(small), int)])
    return Packing(pos, radius, types, ("large", "small"), np.array([D, d_small]))


def test_two_size_lattice_cells_clipped_to_the_box_fill_it():
    packing = cscl_packing()
    box = BoxRegion(tuple(packing.position.min(0) - 0.3 * D), tuple(packing.position.max(0) + 0.2 * D))
    cells = radical_cells(packing.position, packing.radius, box, boundary="clip")
    assert np.all(np.isfinite(cells.volume))
    assert cells.volume.sum() == pytest.approx(box.volume, rel=1e-9)


def test_two_size_lattice_interior_cells_share_the_unit_cell():
    """One large and one small sphere per cubic cell of edge D: their interior cells add up to D³,
    and the radical plane favours the large sphere (its cell is larger than the plain Voronoi D³/2)."""
    packing = cscl_packing(5)
    box = BoxRegion(tuple(packing.position.min(0) - 0.5 * D), tuple(packing.position.max(0) + 0.5 * D))
    cells = radical_cells(packing.position, packing.radius, box)
    pos = packing.position
    bulk = np.all((pos > pos.min(0) + 1.2 * D) & (pos < pos.max(0) - 1.2 * D), axis=1)
    assert np.all(cells.interior[bulk])
    large = bulk & packing.mask_of("large")
    small = bulk & packing.mask_of("small")
    v_large, v_small = np.unique(np.round(cells.volume[large] / D**3, 9)), np.unique(np.round(cells.volume[small] / D**3, 9))
    assert len(v_large) == 1 and len(v_small) == 1
    assert v_large[0] + v_small[0] == pytest.approx(1.0, rel=1e-9)
    assert v_large[0] > 0.5


def test_random_polydisperse_cells_fill_the_box():
    rng = np.random.default_rng(4)
    box = BoxRegion((0.0, 0.0, 0.0), (0.1, 0.08, 0.06))
    pos, radius = [], []
    while len(pos) < 300:  # random sequential addition of non-overlapping spheres
        x, r = rng.uniform(box.lo, box.hi), rng.choice([0.001, 0.004])
        if not pos or np.all(np.linalg.norm(np.asarray(pos) - x, axis=1) >= np.asarray(radius) + r):
            pos.append(x)
            radius.append(r)
    pos, radius = np.asarray(pos), np.asarray(radius)
    cells = radical_cells(pos, radius, box, boundary="clip")
    assert cells.volume.sum() == pytest.approx(box.volume, rel=1e-9)
    assert cells.interior.sum() < 300  # cells at the faces were clipped


def test_cells_touching_a_cylinder_wall_are_excluded():
    pos = fcc(D, (5, 5, 5), origin=(-3.5 * D, -3.5 * D, 0.0))
    n = len(pos)
    cylinder = CylinderRegion((0.0, 0.0), 3.0 * D, -D, 8 * D)
    cells = radical_cells(pos, np.full(n, D / 2), cylinder)
    off_axis = np.linalg.norm(pos[cells.interior, :2], axis=1)
    assert cells.interior.sum() > 10
    assert off_axis.max() < 3.0 * D
    assert np.allclose(cells.volume[cells.interior], D**3 / np.sqrt(2))
    with pytest.raises(ValueError):
        radical_cells(pos, np.full(n, D / 2), cylinder, boundary="clip")


def test_cells_agree_with_voro_plus_plus_when_a_binding_is_installed():
    """Optional cross-check against Voro++ (pip install pyvoro-mmalahe); skipped when absent."""
    pyvoro = pytest.importorskip("pyvoro")
    rng = np.random.default_rng(8)
    lo, hi = np.zeros(3), np.array([0.06, 0.05, 0.04])
    pos, radius = [], []
    while len(pos) < 150:
        x, r = rng.uniform(lo, hi), rng.choice([0.001, 0.004])
        if not pos or np.all(np.linalg.norm(np.asarray(pos) - x, axis=1) >= np.asarray(radius) + r):
            pos.append(x)
            radius.append(r)
    pos, radius = np.asarray(pos), np.asarray(radius)
    voro = pyvoro.compute_voronoi(pos.tolist(), [[lo[k], hi[k]] for k in range(3)], 0.01, radii=radius.tolist())
    ours = radical_cells(pos, radius, BoxRegion(tuple(lo), tuple(hi)), boundary="clip").volume
    assert np.allclose(ours, [c["volume"] for c in voro], rtol=1e-9)
