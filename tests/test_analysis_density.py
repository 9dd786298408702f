"""Exact sphere cuts and the global packing density of lattices in boxes and cylinders."""
import numpy as np
import pytest

from lattices import fcc, simple_cubic
from tdem.analysis.density import packing_density, vertical_profiles
from tdem.analysis.intersections import (disc_rectangle_area, spherical_cap_volume, sphere_box_volume,
                                         sphere_cylinder_volume, surface_fraction_in_box,
                                         surface_fraction_in_cylinder)
from tdem.analysis.regions import BoxRegion, CylinderRegion, bed_surface_height
from tdem.io.packing import Packing
from tolerances import ROUND_OFF

R = 0.01  # m
BIG = 1.0
BALL_M3 = 4 / 3 * np.pi * R**3
# the fine grid's count of a disc's area (2001² cells over the square): 1.7e-3 measured at worst
GRID_AREA_ERROR = 5e-3
# the 12-node integral of a sphere's surface cut at an edge or a corner, beside Monte Carlo's 4σ
# (σ ≈ 1.1e-3 for 200 000 points; the largest difference measured is 1.7e-3 of the surface)
QUADRATURE_ERROR = 1e-3
# a 0.1 R lattice in a 2.5 R cylinder: the cut spheres of the ragged rim, 5.8e-4 measured
RAGGED_RIM_ERROR = 3e-3


@pytest.mark.parametrize("depth", [0.0, 0.3 * R, 0.5 * R, R, 1.7 * R, 2 * R])
def test_sphere_cut_by_one_face_is_a_spherical_cap(depth):
    """A box face at height h above the sphere's bottom leaves a cap of height h inside."""
    centre = np.array([[0.0, 0.0, 0.0]])
    inside = sphere_box_volume(centre, [R], (-BIG, -BIG, -R), (BIG, BIG, -R + depth))
    assert inside[0] == pytest.approx(spherical_cap_volume(R, depth), rel=ROUND_OFF, abs=ROUND_OFF * BALL_M3)


@pytest.mark.parametrize("fraction, lo", [(1 / 2, (0, -BIG, -BIG)), (1 / 4, (0, 0, -BIG)), (1 / 8, (0, 0, 0))])
def test_sphere_centred_on_a_face_edge_or_corner(fraction, lo):
    inside = sphere_box_volume([[0.0, 0.0, 0.0]], [R], lo, (BIG, BIG, BIG))
    assert inside[0] == pytest.approx(fraction * 4 / 3 * np.pi * R**3, rel=ROUND_OFF, abs=0)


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
        assert disc_rectangle_area(0.8, 0.0, 0.0, *rect) == pytest.approx(grid, rel=GRID_AREA_ERROR, abs=0)


@pytest.mark.parametrize("a_over_r", [0.2, 0.6, 0.99])
def test_sphere_in_a_coaxial_cylinder(a_over_r):
    """Sphere ∩ coaxial infinite cylinder of radius a: (4π/3)(R³ − (R² − a²)^(3/2))."""
    a = a_over_r * R
    exact = 4 * np.pi / 3 * (R**3 - (R**2 - a**2) ** 1.5)
    inside = sphere_cylinder_volume([[0.0, 0.0, 0.0]], [R], (0.0, 0.0), a, -BIG, BIG)
    assert inside[0] == pytest.approx(exact, rel=ROUND_OFF, abs=0)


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
    assert surface_fraction_in_box(c, [R], (0.4 * R, -BIG, -BIG), (BIG, BIG, BIG))[0] == pytest.approx(0.3, rel=ROUND_OFF, abs=0)
    assert surface_fraction_in_box(c, [R], (0, 0, 0), (BIG, BIG, BIG))[0] == pytest.approx(1 / 8, rel=ROUND_OFF, abs=0)
    a = 0.6 * R
    assert surface_fraction_in_cylinder(c, [R], (0, 0), a, -BIG, BIG)[0] == pytest.approx(1 - np.sqrt(R**2 - a**2) / R, rel=ROUND_OFF, abs=0)


def sphere_surface_points(n, seed):
    """n points uniform on the unit sphere (normalised Gaussian vectors)."""
    u = np.random.default_rng(seed).normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def test_surface_fractions_near_faces_edges_and_corners_match_monte_carlo():
    """Centres drawn near the faces, edges and corners of a thin box (some spheres cut only
    faces, exact caps; some reach an edge or a corner, integrated): against points on the sphere."""
    lo, hi = np.zeros(3), np.array([3.0 * R, 2.5 * R, 1.5 * R])
    rng = np.random.default_rng(11)
    centres = rng.uniform(lo, hi, size=(40, 3))
    u = sphere_surface_points(200_000, seed=12)
    got = surface_fraction_in_box(centres, np.full(40, R), lo, hi, nodes=12)
    for centre, fraction in zip(centres, got):
        hit = np.all((centre + R * u >= lo) & (centre + R * u <= hi), axis=1).mean()
        sigma = np.sqrt(hit * (1 - hit) / len(u))
        assert fraction == pytest.approx(hit, abs=4 * sigma + QUADRATURE_ERROR)
    # a cylinder: centres near the wall, the floor and the top
    axis, rc, z0, z1 = (0.0, 0.0), 2.0 * R, 0.0, 1.5 * R
    radial = rng.uniform(0, rc, 20)
    angle = rng.uniform(0, 2 * np.pi, 20)
    centres = np.column_stack([radial * np.cos(angle), radial * np.sin(angle), rng.uniform(z0, z1, 20)])
    got = surface_fraction_in_cylinder(centres, np.full(20, 0.5 * R), axis, rc, z0, z1, nodes=12)
    for centre, fraction in zip(centres, got):
        p = centre + 0.5 * R * u
        hit = ((np.hypot(p[:, 0], p[:, 1]) <= rc) & (p[:, 2] >= z0) & (p[:, 2] <= z1)).mean()
        assert fraction == pytest.approx(hit, abs=4 * np.sqrt(hit * (1 - hit) / len(u)) + QUADRATURE_ERROR)


def test_sphere_volumes_near_faces_edges_and_corners_match_monte_carlo():
    """Centres inside and outside a thin box, near its faces, edges and corners (spheres cut by
    faces only take the closed-form caps, the others the slice integral): against points in the ball."""
    lo, hi = np.zeros(3), np.array([3.0 * R, 2.5 * R, 1.5 * R])
    rng = np.random.default_rng(21)
    centres = rng.uniform(lo - 0.8 * R, hi + 0.8 * R, size=(40, 3))
    u = rng.uniform(-1.0, 1.0, size=(400_000, 3))
    u = u[np.linalg.norm(u, axis=1) <= 1.0]
    ball = 4 / 3 * np.pi * R**3
    got = sphere_box_volume(centres, np.full(40, R), lo, hi)
    for centre, volume in zip(centres, got):
        hit = np.all((centre + R * u >= lo) & (centre + R * u <= hi), axis=1).mean()
        assert volume / ball == pytest.approx(hit, abs=4 * np.sqrt(hit * (1 - hit) / len(u)) + ROUND_OFF)
    axis, rc, z0, z1 = (0.0, 0.0), 2.0 * R, 0.0, 1.5 * R
    radial, angle = rng.uniform(0, rc + 0.5 * R, 20), rng.uniform(0, 2 * np.pi, 20)
    centres = np.column_stack([radial * np.cos(angle), radial * np.sin(angle), rng.uniform(-0.5 * R, 2 * R, 20)])
    got = sphere_cylinder_volume(centres, np.full(20, 0.5 * R), axis, rc, z0, z1)
    for centre, volume in zip(centres, got):
        p = centre + 0.5 * R * u
        hit = ((np.hypot(p[:, 0], p[:, 1]) <= rc) & (p[:, 2] >= z0) & (p[:, 2] <= z1)).mean()
        assert volume / (ball / 8) == pytest.approx(hit, abs=4 * np.sqrt(hit * (1 - hit) / len(u)) + ROUND_OFF)


def test_sphere_in_a_thin_slab_loses_two_caps():
    """A sphere crossing both faces of a slab, far from any edge: V − π c²(3R − c)/3 per cap of
    height c = R − h, with the heights in any order of the faces."""
    h_below, h_above = 0.3 * R, -0.2 * R  # the centre lies 0.2 R above the slab
    box = (-BIG, -BIG, -h_below), (BIG, BIG, h_above)
    caps = sum(np.pi * (R - h) ** 2 * (3 * R - (R - h)) / 3 for h in (h_below, h_above))
    expected = 4 / 3 * np.pi * R**3 - caps
    assert sphere_box_volume(np.zeros((1, 3)), [R], *box)[0] == pytest.approx(expected, rel=ROUND_OFF, abs=0)


def test_surface_fraction_between_two_opposite_faces_loses_two_caps():
    """A sphere in a slab thinner than its diameter, far from any edge: 1 − Σ (1 − h/r)/2."""
    h_below, h_above = 0.3 * R, 0.55 * R
    box = (-BIG, -BIG, -h_below), (BIG, BIG, h_above)
    expected = 1 - 0.5 * (1 - h_below / R) - 0.5 * (1 - h_above / R)
    assert surface_fraction_in_box(np.zeros((1, 3)), [R], *box)[0] == pytest.approx(expected, rel=ROUND_OFF, abs=0)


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
    assert packing_density(packing, box) == pytest.approx(np.pi / 6, rel=ROUND_OFF, abs=0)


def test_fcc_density_is_pi_over_3_root_2_in_a_box_of_whole_cells():
    d = 2 * R
    a = np.sqrt(2) * d
    packing = one_type(fcc(d, (6, 6, 6)), d)
    lo = a * np.array([1.21, 1.07, 1.5])
    box = BoxRegion(tuple(lo), tuple(lo + 3 * a))
    assert packing_density(packing, box) == pytest.approx(np.pi / (3 * np.sqrt(2)), rel=ROUND_OFF, abs=0)


def test_cylinder_density_of_a_fine_lattice_tends_to_pi_over_6():
    """Spheres much smaller than the cylinder: only the ragged rim differs from π/6."""
    d = 0.1 * R
    packing = one_type(simple_cubic(d, (60, 60, 12), origin=(-3 * R, -3 * R, 0.0)), d)
    cylinder = CylinderRegion((0.0, 0.0), 2.5 * R, 2 * d, 10 * d)
    assert packing_density(packing, cylinder) == pytest.approx(np.pi / 6, rel=RAGGED_RIM_ERROR, abs=0)


def test_vertical_profile_and_bed_surface_of_a_lattice_block():
    d = 2 * R
    packing = one_type(simple_cubic(d, (6, 6, 5), origin=(R, R, R)), d)
    assert bed_surface_height(packing) == pytest.approx(5 * d, rel=ROUND_OFF, abs=0)
    prof = vertical_profiles(packing, BoxRegion((0, 0, 0), (6 * d, 6 * d, 5 * d)), slab_m=d)
    assert np.allclose(prof["packing_density"], np.pi / 6, rtol=ROUND_OFF, atol=0)
    assert np.allclose(prof["number_fraction"]["grain"], 1.0, rtol=ROUND_OFF, atol=0)
