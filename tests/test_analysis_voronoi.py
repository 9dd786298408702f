"""Radical (Laguerre) cells through Voro++ (pyvoro2): fcc → rhombic dodecahedra of volume d³/√2
(φ = π/(3√2)); cells of lattices and random packings fill the container; two sizes agree with an
independent construction (the lower convex hull of the lifted points, Aurenhammer 1987)."""
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from lattices import cscl, fcc
from tdem.analysis.regions import BoxRegion, CylinderRegion
from tdem.io.packing import Packing
from tdem.analysis.voronoi import cell_volume_histogram, local_packing_density, radical_cells
from tolerances import ROUND_OFF

D = 0.01  # m
# relative: Voro++'s radical cells, their sums over a container and the lifted-hull oracle
# agree to 2e-16 – 1.2e-14 (measured): round-off of the cells' vertices
CELL_ROUND_OFF = 1e-13


def lifted_hull_cell_volumes(position, radius, lo, hi):
    """Independent oracle: the regular triangulation is the lower convex hull of (x, |x|² − r²) in
    4-D; each lower facet's hyperplane w = n·(x, w) + c gives the power vertex −n_xyz / (2 n_w).
    26 far zero-radius ghosts close every cell. Volume (m³) of each cell whose vertices all lie in
    [lo, hi] (NaN for the others, which reach the container)."""
    centre, size = 0.5 * (lo + hi), float(np.max(hi - lo))
    offsets = np.stack(np.meshgrid(*[[-1.0, 0.0, 1.0]] * 3, indexing="ij"), -1).reshape(-1, 3)
    ghosts = centre + 4.0 * size * offsets[np.any(offsets != 0, axis=1)]
    sites = np.concatenate([position, ghosts]) - centre
    weights = np.concatenate([radius, np.zeros(len(ghosts))])
    hull = ConvexHull(np.column_stack([sites, (sites**2).sum(axis=1) - weights**2]))
    lower = hull.equations[:, 3] < 0
    simplices, eq = hull.simplices[lower], hull.equations[lower]
    vertex = -eq[:, :3] / (2.0 * eq[:, 3:4]) + centre
    volume = np.full(len(radius), np.nan)
    for i in range(len(radius)):
        own = vertex[np.any(simplices == i, axis=1)]
        if len(own) and np.all((own >= lo - 1e-12) & (own <= hi + 1e-12)):
            volume[i] = ConvexHull(own).volume
    return volume


def random_packing(n, lo, hi, radii, seed):
    """Random sequential addition of non-overlapping spheres (centres and radii in m) in [lo, hi)."""
    rng = np.random.default_rng(seed)
    pos, radius = [], []
    while len(pos) < n:
        x, r = rng.uniform(lo, hi), rng.choice(radii)
        if not pos or np.all(np.linalg.norm(np.asarray(pos) - x, axis=1) >= np.asarray(radius) + r):
            pos.append(x)
            radius.append(r)
    return np.asarray(pos), np.asarray(radius)


def test_fcc_radical_cells_are_rhombic_dodecahedra():
    pos = fcc(D, (5, 5, 5))
    n = len(pos)
    a = np.sqrt(2) * D
    box = BoxRegion(tuple(pos.min(0) - a / 4), tuple(pos.max(0) + a / 4))
    packing = Packing(pos, np.full(n, D / 2), np.zeros(n, int), ("grain",), np.array([D]))
    result = local_packing_density(packing, box)
    cells = result["cells"]
    inner = np.all((pos > pos.min(0) + 0.6 * a) & (pos < pos.max(0) - 0.6 * a), axis=1)
    assert inner.sum() > 100 and np.all(cells.interior[inner])
    assert np.allclose(cells.volume[cells.interior], D**3 / np.sqrt(2), rtol=CELL_ROUND_OFF, atol=0)
    assert result["summary"]["grain"] == pytest.approx(np.pi / (3 * np.sqrt(2)), rel=CELL_ROUND_OFF, abs=0)
    assert result["summary"]["n_cells_excluded"] == n - cells.interior.sum()
    histogram = result["summary"]["cell_volume_histogram"]["grain"]
    assert sum(histogram["count"]) == cells.interior.sum()
    assert histogram["mean_m3"] == pytest.approx(D**3 / np.sqrt(2), rel=CELL_ROUND_OFF, abs=0)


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
    assert np.all(cells.volume > 0) and cells.included.all()
    assert cells.volume.sum() == pytest.approx(box.volume, rel=ROUND_OFF, abs=0)


def test_two_size_lattice_interior_cells_share_the_unit_cell():
    """One large and one small sphere per cubic cell of edge D: their interior cells add up to D³,
    and the radical plane favours the large sphere (its cell is larger than the plain Voronoi D³/2)."""
    packing = cscl_packing(5)
    lo, hi = packing.position.min(0) - 0.5 * D, packing.position.max(0) + 0.5 * D
    cells = radical_cells(packing.position, packing.radius, BoxRegion(tuple(lo), tuple(hi)))
    pos = packing.position
    bulk = np.all((pos > pos.min(0) + 1.2 * D) & (pos < pos.max(0) - 1.2 * D), axis=1)
    assert np.all(cells.interior[bulk])
    large = bulk & packing.mask_of("large")
    small = bulk & packing.mask_of("small")
    v_large, v_small = np.unique(np.round(cells.volume[large] / D**3, 9)), np.unique(np.round(cells.volume[small] / D**3, 9))
    assert len(v_large) == 1 and len(v_small) == 1
    assert v_large[0] + v_small[0] == pytest.approx(1.0, rel=ROUND_OFF, abs=0)
    assert v_large[0] > 0.5
    oracle = lifted_hull_cell_volumes(pos, packing.radius, lo, hi)
    assert np.allclose(cells.volume[bulk], oracle[bulk], rtol=CELL_ROUND_OFF, atol=0)


def test_random_two_size_cells_fill_the_container():
    lo, hi = np.zeros(3), np.array([0.1, 0.08, 0.06])
    pos, radius = random_packing(400, lo, hi, [0.001, 0.004], seed=4)
    box = BoxRegion(tuple(lo), tuple(hi))
    cells = radical_cells(pos, radius, box, boundary="clip")
    assert cells.volume.sum() == pytest.approx(box.volume, rel=ROUND_OFF, abs=0)
    assert 0 < cells.interior.sum() < len(pos)  # cells at the faces were clipped, the others not


def test_random_two_size_interior_cells_agree_with_the_lifted_hull():
    """Power cells (not plain Voronoi: the radii move the planes) of a random binary packing."""
    lo, hi = np.zeros(3), np.array([0.06, 0.05, 0.04])
    pos, radius = random_packing(200, lo, hi, [0.001, 0.004], seed=8)
    cells = radical_cells(pos, radius, BoxRegion(tuple(lo), tuple(hi)))
    oracle = lifted_hull_cell_volumes(pos, radius, lo, hi)
    assert cells.interior.sum() > 20
    assert np.array_equal(cells.interior, np.isfinite(oracle))
    assert np.allclose(cells.volume[cells.interior], oracle[cells.interior], rtol=CELL_ROUND_OFF, atol=0)
    plain_voronoi = radical_cells(pos, np.full(len(pos), 0.002), BoxRegion(tuple(lo), tuple(hi)))
    both = cells.interior & plain_voronoi.interior
    assert not np.allclose(cells.volume[both], plain_voronoi.volume[both], rtol=1e-3, atol=0)


def test_cells_above_the_lid_and_outside_the_walls_are_excluded():
    """A block whose top layers stand above the domain's lid and one sphere outside its walls: the
    tessellation still holds every centre inside the walls, excludes cells reaching above the lid,
    gives the outside sphere no cell; "clip" refuses a domain that does not hold every centre."""
    pos = fcc(D, (4, 4, 4))
    a = np.sqrt(2) * D
    lo, hi = pos.min(0) - a / 4, pos.max(0) + a / 4
    lid = lo[2] + 0.6 * (hi[2] - lo[2])
    stray = np.array([[hi[0] + 2 * D, lo[1], lo[2]]])
    position = np.concatenate([pos, stray])
    radius = np.full(len(position), D / 2)
    domain = BoxRegion(tuple(lo), (hi[0], hi[1], lid))
    cells = radical_cells(position, radius, domain)
    assert np.isnan(cells.volume[-1]) and not cells.included[-1]
    assert np.all(np.isfinite(cells.volume[:-1]))
    interior = cells.interior[:-1]
    assert interior.sum() > 5
    assert np.allclose(cells.volume[:-1][interior], D**3 / np.sqrt(2), rtol=CELL_ROUND_OFF, atol=0)
    assert pos[interior, 2].max() + a / 2 <= lid + 1e-12  # no used cell reaches above the lid
    with pytest.raises(ValueError, match="outside"):
        radical_cells(position, radius, domain, boundary="clip")


def test_a_sphere_hidden_by_its_neighbours_power_has_an_empty_cell():
    """A tiny sphere inside a large one: its power is nowhere the smallest, so its cell is empty."""
    position = np.array([[0.02, 0.02, 0.02], [0.021, 0.02, 0.02], [0.05, 0.02, 0.02]])
    radius = np.array([0.01, 0.001, 0.01])
    box = BoxRegion((0.0, 0.0, 0.0), (0.07, 0.04, 0.04))
    cells = radical_cells(position, radius, box, boundary="clip")
    assert cells.volume[1] == 0.0 and not cells.included[1]
    assert cells.volume.sum() == pytest.approx(box.volume, rel=ROUND_OFF, abs=0)


def test_cells_touching_a_cylinder_wall_are_excluded():
    pos = fcc(D, (5, 5, 5), origin=(-3.5 * D, -3.5 * D, 0.0))
    n = len(pos)
    cylinder = CylinderRegion((0.0, 0.0), 3.0 * D, -D, 8 * D)
    cells = radical_cells(pos, np.full(n, D / 2), cylinder)
    off_axis = np.linalg.norm(pos[cells.interior, :2], axis=1)
    assert cells.interior.sum() > 10
    assert off_axis.max() < 3.0 * D
    assert np.allclose(cells.volume[cells.interior], D**3 / np.sqrt(2), rtol=CELL_ROUND_OFF, atol=0)
    with pytest.raises(ValueError):
        radical_cells(pos, np.full(n, D / 2), cylinder, boundary="clip")


def test_cell_volume_histogram_counts_every_cell():
    volume = np.random.default_rng(3).uniform(1e-7, 5e-7, 500)
    histogram = cell_volume_histogram(volume, bins=10)
    assert sum(histogram["count"]) == 500 and len(histogram["edges_m3"]) == 11
    assert histogram["edges_m3"][0] == volume.min() and histogram["edges_m3"][-1] == volume.max()
    assert histogram["count"] == np.histogram(volume, bins=10)[0].tolist()
