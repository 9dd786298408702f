"""Exact sphere cuts and the global packing density of lattices in boxes and cylinders."""
import numpy as np
import pytest

from tdem.analysis._testing import fcc, simple_cubic
from tdem.analysis.density import packing_density, vertical_profiles
from tdem.analysis.intersections import (disc_rectangle_area, spherical_cap_volume, sphere_box_volume,
                                         sphere_cylinder_volume, surface_fraction_in_box,
                                         surface_fraction_in_cylinder)
from tdem.analysis.regions import BoxRegion, CylinderRegion, bed_surface_height
from tdem.analysis.runfile import Packing

R = 0.01  # m
BIG = 1.0


@pytest.mark.parametrize("depth", [0.0, 0.3 * R, 0.5 * R, R, 1.7 * R, 2 * R])
def test_sphere_cut_by_one_face_is_a_spherical_cap(depth):
    """A box face at height h above the sphere's bottom leaves a cap of height h inside."""
    centre = np.array([[0.0, 0.0, 0.0]])
    inside = sphere_box_volume(centre, [R], (-BIG, -BIG, -R), (BIG, BIG, -R + depth))
    assert inside[0] == pytest.approx(spherical_cap_volume(R, depth), rel=1e-10, abs=1e-20)


@pytest.mark.parametrize("fraction, lo", [(1 / 2, (0, -BIG, -BIG)), (1 / 4, (0, 0, -BIG)), (1 / 8, (0, 0, 0))])
def test_sphere_centred_on_a_face_edge_or_corner(fraction, lo):
    inside = sphere_box_volume([[0.0, 0.0, 0.0]], [R], lo, (BIG, BIG, BIG))
    assert inside[0] == pytest.approx(fraction * 4 / 3 * np.pi * R**3, rel=1e-10)


def test_sphere_inside_a_thin_slab_through_a_corner_matches_monte_carlo():
    rng = np.random.default_rng(0)
    centre = np.array([0.3, 0.2, 0.1]) * R
    lo, hi = np.array([0.0, -2, -0.2]) * R, np.array([0.5, 0.9, 2]) * R
    u = rng.uniform(-R, R, (400_000, 3))
    u = u[(u**2).sum(1) <= R**2] + centre
    hit = np.all((u >= lo) & (u <= hi), axis=1)
    p = hit.mean()
    mc = p * 4 / 3 * np.pi * R**3
    sigma = np.sqrt(p * (1 - p) / len(u)) * 4 / 3 * np.pi * R**3
    assert sphere_box_volume([centre], [R], lo, hi)[0] == pytest.approx(mc, abs=4 * sigma)


def test_disc_rectangle_area_against_a_fine_grid():
    xs = np.linspace(-1, 1, 2001)
    gx, gy = np.meshgrid(xs, xs)
    in_disc = gx**2 + gy**2 <= 0.8**2
    for rect in [(-0.3, 0.5, -1, 0.2), (0.1, 0.9, 0.2, 0.7), (-1, 1, -1, 1), (0.5, 0.6, -0.1, 0.1)]:
        x0, x1, y0, y1 = rect
        grid = (in_disc & (gx >= x0) & (gx <= x1) & (gy >= y0) & (gy <= y1)).sum() * (xs[1] - xs[0]) ** 2
        assert disc_rectangle_area(0.8, 0.0, 0.0, *rect) == pytest.approx(grid, rel=5e-3)


@pytest.mark.parametrize("a_over_r", [0.2, 0.6, 0.99])
def test_sphere_in_a_coaxial_cylinder(a_over_r):
    """Sphere ∩ coaxial infinite cylinder of radius a: (4π/3)(R³ − (R² − a²)^(3/2))."""
    a = a_over_r * R
    exact = 4 * np.pi / 3 * (R**3 - (R**2 - a**2) ** 1.5)
    inside = sphere_cylinder_volume([[0.0, 0.0, 0.0]], [R], (0.0, 0.0), a, -BIG, BIG)
    assert inside[0] == pytest.approx(exact, rel=1e-8)


def test_sphere_straddling_a_cylinder_wall_matches_monte_carlo():
    rng = np.random.default_rng(1)
    centre = np.array([0.3, 0.2, 0.1]) * R
    axis, rc, z1 = np.array([0.5, 0.0]) * R, 0.8 * R, 0.5 * R
    u = rng.uniform(-R, R, (400_000, 3))
    u = u[(u**2).sum(1) <= R**2] + centre
    hit = (np.linalg.norm(u[:, :2] - axis, axis=1) <= rc) & (u[:, 2] <= z1)
    p = hit.mean()
    sigma = np.sqrt(p * (1 - p) / len(u)) * 4 / 3 * np.pi * R**3
    got = sphere_cylinder_volume([centre], [R], axis, rc, -BIG, z1)[0]
    assert got == pytest.approx(p * 4 / 3 * np.pi * R**3, abs=4 * sigma)


def test_sphere_surface_fractions_follow_archimedes():
    """Surface beyond a plane at distance h from the centre: (1 − h/r)/2; octant: 1/8;
    inside a coaxial cylinder of radius a: 1 − √(r² − a²)/r."""
    c = np.zeros((1, 3))
    assert surface_fraction_in_box(c, [R], (0.4 * R, -BIG, -BIG), (BIG, BIG, BIG))[0] == pytest.approx(0.3, abs=2e-4)
    assert surface_fraction_in_box(c, [R], (0, 0, 0), (BIG, BIG, BIG))[0] == pytest.approx(1 / 8, rel=1e-8)
    a = 0.6 * R
    assert surface_fraction_in_cylinder(c, [R], (0, 0), a, -BIG, BIG)[0] == pytest.approx(1 - np.sqrt(R**2 - a**2) / R, abs=2e-4)


def one_type(position, diameter):
    n = len(position)
    return Packing(position, np.full(n, diameter / 2), np.zeros(n, int), ("grain",), np.array([diameter]))


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.5, 0.5, 0.5), (0.13, 0.71, 0.37)])
def test_simple_cubic_density_is_pi_over_6_in_any_box_of_whole_cells(offset):
    """Any box spanning whole lattice cells, wherever it cuts the spheres, holds π/6 of solid."""
    d = 2 * R
    packing = one_type(simple_cubic(d, (8, 8, 8)), d)
    lo = d * (1.0 + np.asarray(offset))
    box = BoxRegion(tuple(lo), tuple(lo + d * np.array([5, 4, 3])))
    assert packing_density(packing, box) == pytest.approx(np.pi / 6, rel=1e-9)


def test_fcc_density_is_pi_over_3_root_2_in_a_box_of_whole_cells():
    d = 2 * R
    a = np.sqrt(2) * d
    packing = one_type(fcc(d, (6, 6, 6)), d)
    lo = a * np.array([1.21, 1.07, 1.5])
    box = BoxRegion(tuple(lo), tuple(lo + 3 * a))
    assert packing_density(packing, box) == pytest.approx(np.pi / (3 * np.sqrt(2)), rel=1e-9)


def test_cylinder_density_of_a_fine_lattice_tends_to_pi_over_6():
    """Spheres much smaller than the cylinder: only the ragged rim differs from π/6."""
    d = 0.1 * R
    packing = one_type(simple_cubic(d, (60, 60, 12), origin=(-3 * R, -3 * R, 0.0)), d)
    cylinder = CylinderRegion((0.0, 0.0), 2.5 * R, 2 * d, 10 * d)
    assert packing_density(packing, cylinder) == pytest.approx(np.pi / 6, rel=3e-3)


def test_vertical_profile_and_bed_surface_of_a_lattice_block():
    d = 2 * R
    packing = one_type(simple_cubic(d, (6, 6, 5), origin=(R, R, R)), d)
    assert bed_surface_height(packing) == pytest.approx(5 * d)
    prof = vertical_profiles(packing, BoxRegion((0, 0, 0), (6 * d, 6 * d, 5 * d)), slab_m=d)
    assert np.allclose(prof["packing_density"], np.pi / 6)
    assert np.allclose(prof["number_fraction"]["grain"], 1.0)
