"""Coordination numbers on lattices with known answers, against an O(N²) reference."""
import numpy as np
import pytest

from lattices import box_mesh, cscl, fcc, simple_cubic
from lattices import rock_salt_bed
from tdem.analysis.contacts import (contact_pairs, contact_pairs_brute_force, contacts_per_particle,
                                    coordination_numbers, wall_contacts)
from tdem.io.packing import StoredMesh, Packing, StoredPlane
from tolerances import ROUND_OFF, COORDINATE_ROUND_OFF_M

D = 0.01  # m


def one_type(position, diameter=D):
    n = len(position)
    return Packing(position, np.full(n, diameter / 2), np.zeros(n, int), ("grain",), np.array([diameter]))


def interior(position, margin):
    lo, hi = position.min(axis=0), position.max(axis=0)
    return np.all((position > lo + margin) & (position < hi - margin), axis=1)


def test_fcc_interior_particles_touch_twelve_neighbours():
    pos = fcc(D, (4, 4, 4))
    packing = one_type(pos)
    z = contacts_per_particle(packing.n, contact_pairs(pos, packing.radius))
    inner = interior(pos, 1.01 * D)
    assert inner.sum() > 20
    assert np.all(z[inner] == 12)
    assert z.mean() < 12  # particles on the lattice surface have fewer


def test_simple_cubic_interior_particles_touch_six_neighbours():
    pos = simple_cubic(D, (5, 5, 5))
    packing = one_type(pos)
    pairs = contact_pairs(pos, packing.radius)
    cn = coordination_numbers(packing, pairs, reference=interior(pos, 0.5 * D))
    assert cn["all"] == 6.0 and cn["grain-grain"] == 6.0


def test_cscl_partial_coordination_numbers():
    """CsCl: large on a simple cubic lattice (touching along the edges), small at the cube centres
    touching the 8 large corners; small spheres do not touch each other."""
    large, small, d_small = cscl(D, (5, 5, 5))
    pos = np.concatenate([large, small])
    radius = np.concatenate([np.full(len(large), D / 2), np.full(len(small), d_small / 2)])
    types = np.concatenate([np.zeros(len(large), int), np.ones(len(small), int)])
    packing = Packing(pos, radius, types, ("large", "small"), np.array([D, d_small]))
    pairs = contact_pairs(pos, radius)
    cn = coordination_numbers(packing, pairs, reference=interior(pos, 0.75 * D))
    assert cn["large-large"] == 6.0
    assert cn["large-small"] == 8.0
    assert cn["small-large"] == 8.0
    assert cn["small-small"] == 0.0
    assert cn["large"] == cn["large-large"] + cn["large-small"]
    # over the whole lattice every A–B contact is seen from both ends: N_A CN(A-B) = N_B CN(B-A)
    whole = coordination_numbers(packing, pairs)
    assert len(large) * whole["large-small"] == pytest.approx(len(small) * whole["small-large"], rel=ROUND_OFF, abs=0)


def test_rock_salt_partial_coordination_numbers():
    """Large on fcc (touching 12 large), small of diameter (√2 − 1) D in the octahedral holes,
    touching their 6 large neighbours; the benchmark's bed without its random displacements."""
    pos, radius, types, (d_large, d_small) = rock_salt_bed(1200, large_diameter_m=0.03, jitter_diameters=0.0)
    packing = Packing(pos, radius, types, ("large", "small"), np.array([d_large, d_small]))
    pairs = contact_pairs(pos, radius)
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    inner = np.all((pos > lo + 0.75 * d_large) & (pos < hi - 0.75 * d_large), axis=1)
    assert (inner & (types == 0)).sum() > 10 and (inner & (types == 1)).sum() > 10
    cn = coordination_numbers(packing, pairs, reference=inner)
    assert (cn["large-large"], cn["large-small"], cn["small-large"], cn["small-small"]) == (12.0, 6.0, 6.0, 0.0)
    whole = coordination_numbers(packing, pairs)
    assert (types == 0).sum() * whole["large-small"] == pytest.approx((types == 1).sum() * whole["small-large"], rel=ROUND_OFF, abs=0)
    assert np.array_equal(np.sort(pairs, axis=0), np.sort(contact_pairs_brute_force(pos, radius), axis=0))


def test_contact_tolerance_admits_near_contacts():
    """Spheres 0.5 % apart touch only with Zhang's 1.01 d contact distance."""
    pos = simple_cubic(1.005 * D, (4, 4, 4))
    packing = one_type(pos)
    assert len(contact_pairs(pos, packing.radius, tolerance=0.0)) == 0
    z = contacts_per_particle(packing.n, contact_pairs(pos, packing.radius, tolerance=0.01))
    assert np.all(z[interior(pos, 0.6 * D)] == 6)


def test_kd_tree_contacts_equal_brute_force_on_a_polydisperse_packing():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 0.1, (600, 3))
    radius = rng.choice([0.0025, 0.01], 600)
    for tol in (0.0, 0.01):
        fast = {tuple(p) for p in contact_pairs(pos, radius, tol)}
        slow = {tuple(p) for p in contact_pairs_brute_force(pos, radius, tol)}
        assert fast == slow and len(fast) > 100


def test_wall_contacts_are_counted_apart_from_the_coordination_number():
    """A simple cubic layer resting on the floor of an open box: corner particles touch the floor
    and two side walls; the plane floor counts the bottom layer."""
    n = 4
    pos = simple_cubic(D, (n, n, 2), origin=(D / 2, D / 2, D / 2))
    packing = one_type(pos)
    v, f = box_mesh((0, 0, 0), (n * D, n * D, 0.1))
    walls = wall_contacts(pos, packing.radius, mesh_walls=[StoredMesh("box", v, f)])
    bottom = pos[:, 2] < D
    on_side = (np.isclose(pos[:, 0], D / 2, rtol=0, atol=COORDINATE_ROUND_OFF_M) | np.isclose(pos[:, 0], (n - 0.5) * D, rtol=0, atol=COORDINATE_ROUND_OFF_M)).astype(int) + \
              (np.isclose(pos[:, 1], D / 2, rtol=0, atol=COORDINATE_ROUND_OFF_M) | np.isclose(pos[:, 1], (n - 0.5) * D, rtol=0, atol=COORDINATE_ROUND_OFF_M)).astype(int)
    assert np.array_equal(walls.per_particle, bottom.astype(int) + on_side)
    floor = wall_contacts(pos, packing.radius, plane_walls=[StoredPlane("floor", np.zeros(3), np.array([0, 0, 1.0]))])
    assert floor.per_wall["floor"] == n * n
    pairs = contact_pairs(pos, packing.radius)
    without = coordination_numbers(packing, pairs, walls.per_particle)
    with_walls = coordination_numbers(packing, pairs, walls.per_particle, include_walls=True)
    assert with_walls["all"] - without["all"] == pytest.approx(walls.per_particle.mean(), rel=ROUND_OFF, abs=0)
