"""The analysis in a periodic domain and by size class (issue 42, part 3).

Periodic: an fcc lattice filling a fully periodic box exactly touches 12 neighbours everywhere, has
φ = π/√18 and equal radical cells (a³/4), while the same lattice taken as bounded loses contacts
and cells at its faces; its RDF's first shell holds 12 neighbours; an ideal gas in a box periodic
along x and y has g ≈ 1 within its statistical error. Sizes: a CsCl lattice drawn as one type of
two discrete diameters has the per-class (partial) CN of the structure; per-class CN of a random
mixture agree with brute force; sieve curves of discrete and continuous laws against closed forms
and against samples drawn by tdem.case.sizes; analyze_run writes the keys, the report's sections
and plots/size_distribution.png, and a fixed-size, bounded run none of them.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from lattices import cscl, fcc, write_run
from tdem.analysis import analyze_run, compute_analysis
from tdem.analysis.contacts import contact_pairs, contact_pairs_brute_force, contacts_per_particle
from tdem.analysis.density import packing_density
from tdem.analysis.rdf import radial_distribution, type_rdfs
from tdem.analysis.regions import BoxRegion
from tdem.analysis.size_classes import class_names, size_classes
from tdem.analysis.size_distribution import asked_curve, max_passing_difference, settled_curve
from tdem.analysis.voronoi import local_packing_density
from tdem.case.sizes import size_distribution
from tdem.io.packing import Packing, PeriodicBox, StoredRun, read_run
from tolerances import ROUND_OFF

D = 0.01  # m
A = math.sqrt(2.0) * D  # fcc cube edge, spheres touching
CELLS = 4
PERIOD = CELLS * A
ORIGIN = np.array([-0.013, 0.002, 0.05])  # the domain's low corner, m (anything but 0)
# the lattice's offset inside the box, in cube edges: spheres cross every face, and the 0.9 one is wrapped
LATTICE_SHIFT = np.array([0.3, 0.6, 0.9])
# exact touching (the contact tests' criterion): a relative widening of the contact distance
TOUCH_TOLERANCE = 1e-9
# relative: the radical cells of the periodic lattice differ by 3.6e-15 of a³/4 (measured) and its
# φ by 6e-16, round-off of Voro++'s vertices and of summing 256 sphere volumes
LATTICE_ROUND_OFF = 3e-14
# the Gauss–Legendre sieve curve of a law against its closed form: 1.3e-15 measured
LAW_QUADRATURE = 1e-14
# Kolmogorov–Smirnov critical value at the 0.1 % level: sup |F_n − F| < 1.95 / √n_eff
KS_CRITICAL = 1.95
# the ideal gases: this many of this many centres, g pooled in this many shells
GAS_SEEDS, GAS_PARTICLES, GAS_SHELLS = 10, 1500, 4
T_CRITICAL = 4.78  # Student's t, 9 degrees of freedom, two-sided 0.1 %


def periodic_fcc(axes=(0, 1, 2)):
    """The fcc lattice filling the box ORIGIN + [0, PERIOD]³ (4 × 4 × 4 cubes of 4 spheres, the
    wrapped positions as run.h5 stores them), periodic along ``axes`` (none: bounded)."""
    box = PeriodicBox(ORIGIN, ORIGIN + PERIOD, tuple(axes))
    position = fcc(D, (CELLS,) * 3, origin=ORIGIN + LATTICE_SHIFT * A)
    position = ORIGIN + np.mod(position - ORIGIN, PERIOD)
    n = len(position)
    return Packing(position, np.full(n, D / 2), np.zeros(n, int), ("grain",), np.array([D]),
                   box if axes else None)


def whole_box() -> BoxRegion:
    return BoxRegion(tuple(ORIGIN), tuple(ORIGIN + PERIOD))


def test_fcc_filling_a_periodic_box_touches_twelve_neighbours_everywhere():
    packing = periodic_fcc()
    pairs = contact_pairs(packing.position, packing.radius, TOUCH_TOLERANCE, packing.periodic)
    z = contacts_per_particle(packing.n, pairs)
    assert packing.n == 4 * CELLS**3 and np.all(z == 12)
    brute = contact_pairs_brute_force(packing.position, packing.radius, TOUCH_TOLERANCE, packing.periodic)
    assert {tuple(p) for p in pairs} == {tuple(p) for p in brute}
    # control: the same lattice taken as bounded loses the contacts across the faces, and only there
    bounded = periodic_fcc(axes=())
    z_bounded = contacts_per_particle(bounded.n, contact_pairs(bounded.position, bounded.radius, TOUCH_TOLERANCE))
    assert z_bounded.mean() < 12
    depth = np.minimum(bounded.position - ORIGIN, ORIGIN + PERIOD - bounded.position).min(axis=1)
    assert np.all(z_bounded[depth >= D] == 12) and np.all(z_bounded[z_bounded < 12] >= 0)
    assert np.all(depth[z_bounded < 12] < D)


def test_partly_periodic_fcc_touches_twelve_away_from_its_bounded_faces():
    packing = periodic_fcc(axes=(0, 1))
    z = contacts_per_particle(packing.n, contact_pairs(packing.position, packing.radius, TOUCH_TOLERANCE,
                                                       packing.periodic))
    depth_z = np.minimum(packing.position[:, 2] - ORIGIN[2], ORIGIN[2] + PERIOD - packing.position[:, 2])
    assert np.all(z[depth_z >= D] == 12) and np.any(z[depth_z < D] < 12)


def test_fcc_filling_a_periodic_box_has_the_fcc_packing_density():
    packing = periodic_fcc()
    fcc_phi = math.pi / math.sqrt(18.0)
    assert packing_density(packing, whole_box()) == pytest.approx(fcc_phi, rel=LATTICE_ROUND_OFF, abs=0)
    # a region of half the period along x from the periodic face: whole cubes, so φ is the lattice's,
    # counting the parts of the spheres beyond x = x_max that reach across the face into it
    half = BoxRegion(tuple(ORIGIN), tuple(ORIGIN + PERIOD * np.array([0.5, 1.0, 1.0])))
    assert packing_density(packing, half) == pytest.approx(fcc_phi, rel=LATTICE_ROUND_OFF, abs=0)
    # control: bounded, the parts across the faces are lost
    bounded = periodic_fcc(axes=())
    assert packing_density(bounded, whole_box()) < fcc_phi * (1 - 0.01)
    assert packing_density(bounded, half) < fcc_phi * (1 - 0.01)


@pytest.mark.parametrize("boundary", ["exclude", "clip"])
def test_radical_cells_of_a_periodic_fcc_are_all_equal(boundary):
    packing = periodic_fcc()
    result = local_packing_density(packing, whole_box(), boundary)
    cells = result["cells"]
    assert result["summary"]["n_cells_used"] == packing.n and np.all(cells.interior)
    assert np.allclose(cells.volume, A**3 / 4, rtol=LATTICE_ROUND_OFF, atol=0)
    assert result["summary"]["all"] == pytest.approx(math.pi / math.sqrt(18.0), rel=LATTICE_ROUND_OFF, abs=0)
    # control: bounded, the cells at the faces reach the container and are left out (or clipped smaller)
    bounded = local_packing_density(periodic_fcc(axes=()), whole_box(), boundary)
    assert bounded["summary"]["n_cells_used"] < packing.n if boundary == "exclude" else \
        bounded["cells"].volume.min() < A**3 / 4 * (1 - 0.01)


def test_partly_periodic_radical_cells_fill_the_box_and_equal_the_lattice_inside():
    packing = periodic_fcc(axes=(0, 1))
    result = local_packing_density(packing, whole_box(), "clip")
    cells = result["cells"]
    assert cells.volume.sum() == pytest.approx(PERIOD**3, rel=LATTICE_ROUND_OFF, abs=0)
    depth_z = np.minimum(packing.position[:, 2] - ORIGIN[2], ORIGIN[2] + PERIOD - packing.position[:, 2])
    inner = depth_z > A
    assert inner.sum() > packing.n / 3
    assert np.allclose(cells.volume[inner], A**3 / 4, rtol=LATTICE_ROUND_OFF, atol=0)


def test_periodic_fcc_rdf_holds_twelve_neighbours_in_its_first_shell():
    packing = periodic_fcc()
    rdf = type_rdfs(packing, whole_box())["grain"]
    r, g, width = np.asarray(rdf["r_m"]), np.asarray(rdf["g"]), rdf["bin_width_m"]
    assert r.max() <= PERIOD / 2  # the range stops at half the period, where the nearest image ends
    assert rdf["n_references"] == packing.n
    edges = width * np.arange(len(r) + 1)
    shell = 4.0 / 3.0 * np.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
    neighbours = g * (packing.n - 1) / PERIOD**3 * shell  # mean neighbours per sphere in each bin
    first = (r > 0.5 * D) & (r < 1.2 * D)
    assert neighbours[first].sum() == pytest.approx(12.0, rel=ROUND_OFF, abs=0)
    assert neighbours[r < 1.2 * D].sum() == pytest.approx(12.0, rel=ROUND_OFF, abs=0)
    # the next shell, at √2 d, holds 6 (bounded, the references at the faces would see fewer)
    second = (r > 1.2 * D) & (r < 1.5 * D)
    assert neighbours[second].sum() == pytest.approx(6.0, rel=ROUND_OFF, abs=0)


@pytest.mark.parametrize("axes", [(0, 1, 2), (0, 1)])
def test_ideal_gas_in_a_periodic_box_has_g_one(axes):
    """Uniform random centres, periodic along ``axes``: with z periodic too the plain formula is
    already 1 (nothing to correct: the shell correction changes nothing), with z bounded the
    plain g of a shell of radius r is the fraction of it inside the slab, 1 − r/(2H) on average
    over the height (x and y wrapped, they cut nothing), and the corrected g is 1. Each is checked
    in pooled shells against its closed form over GAS_SEEDS gases, within the t bound of their
    spread (which is small enough to tell a wrap missed along x or y)."""
    lo, hi = np.zeros(3), np.array([0.06, 0.08, 0.05])
    height = hi[2] - lo[2]
    box, region = PeriodicBox(lo, hi, axes), BoxRegion(tuple(lo), tuple(hi))
    d = 0.004
    plain_rows, corrected_rows = [], []
    for seed in range(GAS_SEEDS):
        position = np.random.default_rng(seed).uniform(lo, hi, (GAS_PARTICLES, 3))
        plain, corrected = (radial_distribution(position, position, region, 0.02 * d, 10 * d, correction,
                                                same_set=True, periodic=box) for correction in ("none", "shell"))
        r = np.asarray(plain["r_m"])
        assert r.max() <= 0.5 * hi[0]  # the range stops at half the shortest period
        g_plain, g_corrected = np.asarray(plain["g"]), np.asarray(corrected["g"])
        if 2 in axes:
            assert np.array_equal(g_plain, g_corrected)
        # expected counts per bin ∝ shell volume × the fraction of the shell kept
        kept = np.ones_like(r) if 2 in axes else 1.0 - r / (2.0 * height)
        weight = r**2 * kept
        parts = np.array_split(np.nonzero(r > d)[0], GAS_SHELLS)
        plain_rows.append([(g_plain[k] * r[k] ** 2).sum() / weight[k].sum() for k in parts])
        corrected_rows.append([(g_corrected[k] * weight[k]).sum() / weight[k].sum() for k in parts])
    for rows in (np.array(plain_rows), np.array(corrected_rows)):
        spread = rows.std(axis=0, ddof=1) / math.sqrt(GAS_SEEDS)
        assert np.all(np.abs(rows.mean(axis=0) - 1.0) < T_CRITICAL * spread)
        assert np.all(spread < 0.01)


DISCRETE_CSCL = {"distribution": "discrete", "diameters": [D, (math.sqrt(3.0) - 1.0) * D],
                 "fractions": [0.4, 0.6]}


def cscl_run(by: str) -> StoredRun:
    """A CsCl lattice (large spheres touching along the cube edges, small ones in the centres
    touching the 8 corners) filling a fully periodic box, drawn as one type whose sizes are the
    two diameters, asked 0.4 large and 0.6 small ``by`` number or mass."""
    large, small, d_small = cscl(D, (CELLS,) * 3, origin=ORIGIN + 0.25 * D)
    position = np.concatenate([large, small])
    radius = np.r_[np.full(len(large), D / 2), np.full(len(small), d_small / 2)]
    box = PeriodicBox(ORIGIN, ORIGIN + CELLS * D, (0, 1, 2))
    packing = Packing(position, radius, np.zeros(len(radius), int), ("grain",), np.array([D]), box)
    sizes = {"grain": size_distribution("test", "diameter", {**DISCRETE_CSCL, "by": by})}
    return StoredRun(Path("."), "cscl", {}, packing, type_sizes=sizes)


@pytest.mark.parametrize("by", ["number", "mass"])
def test_size_classes_of_a_periodic_cscl_have_its_partial_coordination(by):
    run = cscl_run(by)
    analysis = compute_analysis(run, TOUCH_TOLERANCE, voronoi=False)
    classes = analysis["size_classes"]
    d_small = (math.sqrt(3.0) - 1.0) * D
    small, large = class_names(np.array([d_small, D]), np.array([d_small, D]))
    assert (small, large) == ("d 7.32 mm", "d 10.00 mm")
    assert classes["method"] == "discrete"
    assert [c["name"] for c in classes["classes"]] == [small, large]
    assert [c["count"] for c in classes["classes"]] == [CELLS**3, CELLS**3]
    cn = classes["coordination"]
    partial = [cn[f"{a}-{b}"] for a, b in ((large, large), (large, small), (small, large), (small, small))]
    assert partial == [6, 8, 8, 0]
    assert (cn[large], cn[small], cn["all"]) == (14, 8, 11)
    # the sieve curve: mass shares at d_small of what settled (equal numbers) and of what was asked
    curve = analysis["size_distribution"]["grain"]
    settled_share = d_small**3 / (d_small**3 + D**3)
    asked_share = 0.6 * d_small**3 / (0.6 * d_small**3 + 0.4 * D**3) if by == "number" else 0.6
    assert curve["diameter_m"] == pytest.approx([d_small, D], rel=ROUND_OFF, abs=0)
    assert curve["passing_by_mass"]["settled"] == pytest.approx([settled_share, 1.0], rel=ROUND_OFF, abs=0)
    assert curve["passing_by_mass"]["asked"] == pytest.approx([asked_share, 1.0], rel=ROUND_OFF, abs=0)
    assert curve["max_passing_difference"] == pytest.approx(abs(asked_share - settled_share), abs=ROUND_OFF)
    assert curve["d50_m"]["settled"] == D
    assert curve["d50_m"]["asked"] == (D if asked_share < 0.5 else d_small)
    assert curve["d10_m"] == {"settled": d_small, "asked": d_small}


def random_spheres(n, lo, hi, diameters, seed, periodic):
    """Random sequential addition of non-overlapping spheres (minimum image along ``periodic``'s
    axes) of the given diameters (m), the largest first (while the holes are large), in [lo, hi)."""
    rng = np.random.default_rng(seed)
    diameters = np.sort(diameters)[::-1]
    position, radius = np.zeros((0, 3)), np.zeros(0)
    while len(radius) < n:
        x, r = rng.uniform(lo, hi), diameters[len(radius)] / 2
        gap = np.linalg.norm(periodic.minimum_image(position - x), axis=1)
        if np.all(gap >= radius + r):
            position, radius = np.vstack([position, x]), np.r_[radius, r]
    return position, radius


def brute_force_class_cn(position, radius, class_id, n_classes, tolerance, periodic):
    """Mean number of B-class neighbours of an A-class sphere, from every pair's distance."""
    gap = np.linalg.norm(periodic.minimum_image(position[:, None] - position[None, :]), axis=-1)
    touching = (gap <= (radius[:, None] + radius[None, :]) * (1 + tolerance)) & ~np.eye(len(radius), dtype=bool)
    return np.array([[touching[class_id == a][:, class_id == b].sum(axis=1).mean() for b in range(n_classes)]
                     for a in range(n_classes)])


@pytest.mark.parametrize("sizes, kind", [
    ({"distribution": "discrete", "diameters": [0.002, 0.003, 0.005], "fractions": [0.2, 0.3, 0.5], "by": "mass"},
     "discrete"),
    ({"distribution": "uniform", "min": 0.002, "max": 0.004}, "quantiles")])
def test_size_class_coordination_of_a_random_mixture_matches_brute_force(sizes, kind):
    lo, hi = np.zeros(3), np.array([0.03, 0.03, 0.03])
    box = PeriodicBox(lo, hi, (0, 2))
    distribution = size_distribution("test", "diameter", sizes)
    diameters = distribution.draw(np.random.default_rng(4), 500)
    position, radius = random_spheres(500, lo, hi, diameters, 5, box)
    packing = Packing(position, radius, np.zeros(500, int), ("grain",), np.array([distribution.largest]), box)
    tolerance = 0.3  # wide enough that random spheres have neighbours of every class
    run = StoredRun(Path("."), "mixture", {}, packing, type_sizes={"grain": distribution})
    analysis = compute_analysis(run, tolerance, voronoi=False)
    classes = analysis["size_classes"]
    assert classes["method"] == kind
    names = [c["name"] for c in classes["classes"]]
    grouped = size_classes(2 * radius, {"grain": distribution})
    assert np.all(grouped.class_id >= 0)
    for k, c in enumerate(classes["classes"]):
        inside = 2 * radius[grouped.class_id == k]
        assert c["count"] == len(inside) and np.all((inside >= c["d_min_m"]) & (inside <= c["d_max_m"]))
    if kind == "quantiles":  # four classes of equal numbers
        assert len(names) == 4 and {c["count"] for c in classes["classes"]} <= {124, 125, 126}
    expected = brute_force_class_cn(position, radius, grouped.class_id, len(names), tolerance, box)
    assert expected.min() > 0
    for a, name_a in enumerate(names):
        for b, name_b in enumerate(names):
            assert classes["coordination"][f"{name_a}-{name_b}"] == pytest.approx(expected[a, b], rel=ROUND_OFF, abs=0)
    # every class's Lacey index and its own RDF are there
    assert set(classes["lacey"]) == set(names) == set(classes["rdf"])


def test_size_classes_by_given_bins_leave_out_what_lies_outside():
    diameters = np.array([0.0011, 0.0015, 0.0021, 0.0029, 0.0030, 0.0041])
    sizes = {"grain": size_distribution("test", "diameter", {"distribution": "uniform", "min": 0.001, "max": 0.005})}
    grouped = size_classes(diameters, sizes, bins_m=[0.0012, 0.002, 0.003])
    assert grouped.names == ("d 1.20–2.00 mm", "d 2.00–3.00 mm")
    assert grouped.class_id.tolist() == [-1, 0, 1, 1, 1, -1]


def truncated_normal_cdf(x, centre, sd, low, high):
    def phi(v):
        return 0.5 * math.erfc(-(v - centre) / (sd * math.sqrt(2.0)))
    return (phi(x) - phi(low)) / (phi(high) - phi(low))


@pytest.mark.parametrize("table, closed_form", [
    # by number: mass density ∝ d³ on [a, b]
    ({"distribution": "uniform", "min": 0.002, "max": 0.006},
     lambda d: (d**4 - 0.002**4) / (0.006**4 - 0.002**4)),
    # by number: d³ × lognormal(ln m, σ) ∝ lognormal(ln m + 3σ², σ)
    ({"distribution": "lognormal", "median": 0.003, "sigma": 0.3, "min": 0.0015, "max": 0.006},
     lambda d: truncated_normal_cdf(math.log(d), math.log(0.003) + 3 * 0.3**2, 0.3, math.log(0.0015), math.log(0.006))),
    # by mass: the law itself is the mass distribution
    ({"distribution": "normal", "mean": 0.004, "sd": 0.001, "min": 0.002, "max": 0.007, "by": "mass"},
     lambda d: truncated_normal_cdf(d, 0.004, 0.001, 0.002, 0.007)),
])
def test_asked_sieve_curve_of_a_continuous_law_is_its_mass_distribution(table, closed_form):
    curve = asked_curve(size_distribution("test", "diameter", table))
    at = np.linspace(table["min"], table["max"], 37)
    assert curve.passing(at) == pytest.approx([closed_form(d) for d in at], rel=LAW_QUADRATURE, abs=LAW_QUADRATURE)
    d50 = curve.diameter_at(0.5)
    assert closed_form(d50) == pytest.approx(0.5, abs=LAW_QUADRATURE)


@pytest.mark.parametrize("by", ["number", "mass"])
def test_drawn_sizes_settle_on_the_asked_sieve_curve_and_not_on_the_other_weighting(by):
    """Diameters drawn by tdem.case.sizes lie on the asked curve within the Kolmogorov–Smirnov
    bound (n_eff = (Σw)²/Σw² for mass weights w ∝ d³); the curve asked with the other weighting is
    far outside it."""
    table = {"distribution": "lognormal", "median": 0.003, "sigma": 0.35, "min": 0.0015, "max": 0.008}
    sizes = size_distribution("test", "diameter", {**table, "by": by})
    other = size_distribution("test", "diameter", {**table, "by": "mass" if by == "number" else "number"})
    drawn = sizes.draw(np.random.default_rng(8), 20000)
    weight = drawn**3
    bound = KS_CRITICAL / math.sqrt(weight.sum() ** 2 / (weight**2).sum())
    settled = settled_curve(drawn)
    assert max_passing_difference(settled, asked_curve(sizes)) < bound
    assert max_passing_difference(settled, asked_curve(other)) > 3 * bound


CASE_TOML = """
name = "periodic_mixture"
[simulation]
domain_min = [{lo[0]}, {lo[1]}, {lo[2]}]
domain_max = [{hi[0]}, {hi[1]}, {hi[2]}]
periodic = ["x", "y"]
[[particle_type]]
name = "grain"
diameter = {{ distribution = "uniform", min = 0.002, max = 0.004 }}
"""


def test_analyze_run_writes_the_periodic_and_size_class_results(tmp_path):
    lo, hi = np.zeros(3), np.array([0.03, 0.03, 0.03])
    box = PeriodicBox(lo, hi, (0, 1))
    distribution = size_distribution("test", "diameter", {"distribution": "uniform", "min": 0.002, "max": 0.004})
    diameters = distribution.draw(np.random.default_rng(6), 300)
    position, radius = random_spheres(300, lo, hi, diameters, 7, box)
    run_dir = tmp_path / "run"
    write_run(run_dir, position, radius, 0, ["grain"], [distribution.largest], case_name="periodic_mixture",
              case_toml=CASE_TOML.format(lo=lo.tolist(), hi=hi.tolist()))
    run = read_run(run_dir)
    assert run.packing.periodic.axes == (0, 1) and run.packing.periodic.period.tolist() == hi.tolist()
    assert run.type_sizes["grain"] == distribution
    analysis = analyze_run(run_dir, contact_tolerance=0.3)
    stored = json.loads((run_dir / "analysis.json").read_text())
    assert stored["periodic"]["axes"] == ["x", "y"] and stored["periodic"]["period_m"] == [0.03, 0.03]
    assert set(stored["size_classes"]) >= {"classes", "coordination", "lacey", "rdf", "vertical_profile",
                                           "mean_vertical_position_m"}
    assert stored["size_distribution"]["grain"]["n_particles"] == 300
    # the control region spans the period along x and y (the particle extent would reach beyond it)
    assert stored["packing_density"]["control_region"].startswith("box x∈[0, 0.03] m, y∈[0, 0.03] m")
    # periodic contacts: the analysis counts those across the x and y faces
    bounded = contact_pairs(position, radius, 0.3)
    assert analysis["coordination"]["n_contacts"] == len(contact_pairs_brute_force(position, radius, 0.3, box))
    assert analysis["coordination"]["n_contacts"] > len(bounded)
    assert (run_dir / "plots" / "size_distribution.png").is_file()
    report = (run_dir / "report.md").read_text()
    assert "## Size classes" in report and "## Size distribution" in report and "Periodic along x, y" in report


def test_a_bounded_fixed_size_run_gets_none_of_the_new_keys(tmp_path):
    position = fcc(D, (3, 3, 3))
    write_run(tmp_path / "run", position, D / 2, 0, ["grain"], [D],
              case_toml='[[particle_type]]\nname = "grain"\ndiameter = 0.01\n')
    run = read_run(tmp_path / "run")
    assert run.packing.periodic is None and run.type_sizes["grain"].is_fixed
    analysis = analyze_run(tmp_path / "run", write=False)
    assert not {"periodic", "size_classes", "size_distribution"} & set(analysis)
