"""Spheres of their own sizes and periodic sides, in the engine.

- Sizes drawn per particle compile contacts that take R*, m* and the rolling inertia from the two
  spheres: a bed of two sizes given as one type with a two-diameter distribution follows the
  same bed given as two types of one size each (where R* and m* come from a table per pair of
  types) — for Hertz and for Hooke (whose spring goes as R*^⅖ m*^⅕), with EPSD rolling.
- A periodic side: a pair colliding across it follows the same pair colliding in the middle of the
  box (an oblique collision with friction, so the tangential spring must survive the wrap), a
  periodic gas keeps its momentum, a stream inserted across a periodic face overlaps nothing by
  the minimum image, and what would cross a periodic face is refused.
"""
import math

import numpy as np
import pytest

from tdem.case import CaseError, parse_case
from tdem.run.simulation import Simulation

SMALL, LARGE = 0.004, 0.01  # m
GLASS = {"name": "glass", "youngs_modulus": 5e7, "poisson_ratio": 0.3, "density": 2500.0}


def by_id(sim, name):
    data = sim.particles([name, "particle_id"])
    return data[name][np.argsort(data["particle_id"])]


def _base(domain_max, **simulation):
    return {
        "simulation": {"duration": 1.0, "domain_min": [0.0, 0.0, 0.0], "domain_max": list(domain_max),
                       "rayleigh_fraction": 0.1, **simulation},
        "material": [dict(GLASS)],
        "interaction": [{"materials": ["glass", "glass"], "restitution": 0.5, "friction": 0.4}],
    }


def _two_size_bed(sized: bool, normal: str):
    """24 spheres of two sizes dropped from a loose jittered lattice into a box of plane walls:
    as two fixed types, or (``sized``) as one type drawing from {SMALL, LARGE}."""
    rng = np.random.default_rng(5)
    cells = [(i, j, k) for k in range(3) for j in range(2) for i in range(4)]
    positions = [[0.012 + 0.015 * i, 0.012 + 0.015 * j, 0.008 + 0.013 * k] for i, j, k in cells]
    positions = (np.asarray(positions) + rng.uniform(-1e-3, 1e-3, (len(cells), 3))).tolist()
    diameters = [LARGE if (i + j + k) % 3 == 0 else SMALL for i, j, k in cells]
    raw = _base([0.066, 0.036, 0.08], gravity=[0.0, 0.0, -9.81])
    raw["interaction"][0].update(rolling_friction=0.1, rolling_viscous_damping=0.3)
    raw["material"].append({**GLASS, "name": "wall"})
    raw["interaction"].append({**raw["interaction"][0], "materials": ["glass", "wall"]})
    raw["contact"] = {"model": normal, "rolling": "epsd"}
    raw["wall"] = [{"name": name, "material": "wall", "plane": {"point": point, "normal": normal_vector}}
                   for name, point, normal_vector in (
                       ("floor", [0, 0, 0], [0, 0, 1]), ("x0", [0, 0, 0], [1, 0, 0]),
                       ("x1", [0.066, 0, 0], [-1, 0, 0]), ("y0", [0, 0, 0], [0, 1, 0]),
                       ("y1", [0, 0.036, 0], [0, -1, 0]))]
    if sized:
        raw["particle_type"] = [{"name": "grain", "material": "glass", "diameter": {
            "distribution": "discrete", "diameters": [SMALL, LARGE], "fractions": [0.5, 0.5]}}]
        raw["particles"] = [{"particle_type": "grain", "positions": positions, "diameters": diameters}]
    else:
        raw["particle_type"] = [{"name": "small", "diameter": SMALL, "material": "glass"},
                                {"name": "large", "diameter": LARGE, "material": "glass"}]
        raw["particles"] = [{"particle_type": name, "positions": [p for p, d in zip(positions, diameters) if d == size]}
                            for name, size in (("small", SMALL), ("large", LARGE))]
    return parse_case(raw, source="<two-size bed>")


# The drop's duration: every sphere has reached the floor (a fall of 3 cm takes 0.08 s) and
# its neighbours. The two beds differ by the rounding of m* = 1/(1/m_a + 1/m_b) against
# m_a m_b / (m_a + m_b) (and Hooke's powers), which the bed's collisions amplify about a
# thousandfold each 0.05 s (measured: 6e-17, 1.4e-14, 8e-12 m at 0.05, 0.1, 0.15 s for Hertz;
# 9e-17, 3.2e-14, 7e-11 m for Hooke).
DROP_DURATION = 0.1  # s
SAME_BED_POSITION_TOLERANCE = 3e-13  # m


@pytest.mark.parametrize("normal", ["hertz_mindlin", "hooke"])
def test_a_distribution_of_two_sizes_is_the_bed_of_two_types(normal):
    fixed, sized = Simulation(_two_size_bed(False, normal)), Simulation(_two_size_bed(True, normal))
    assert sized.scene.sized_per_particle and not fixed.scene.sized_per_particle
    assert sized.time_step == fixed.time_step
    # the two-type case lists the small spheres first, the sized one the lattice in order
    diameters = 2.0 * sized.scene.initial_radius
    lattice_place = np.concatenate([np.nonzero(diameters == size)[0] for size in (SMALL, LARGE)])
    steps = int(DROP_DURATION / fixed.time_step)
    fixed.advance(steps)
    sized.advance(steps)
    fixed_positions, sized_positions = np.empty((len(diameters), 3)), by_id(sized, "position")
    fixed_positions[lattice_place] = by_id(fixed, "position")
    assert np.abs(fixed_positions - sized_positions).max() < SAME_BED_POSITION_TOLERANCE
    # the bed did something: the spheres fell and met the floor and each other
    assert fixed.neighbors.rebuilds > 10
    assert fixed_positions[:, 2].mean() < 0.75 * sized.scene.initial_position[:, 2].mean()


def test_a_wrong_size_law_fails_the_two_type_comparison():
    """The control: the sized kernel given the small spheres' table (R* and m* not scaled) is
    another bed."""
    fixed, sized = Simulation(_two_size_bed(False, "hertz_mindlin")), Simulation(_two_size_bed(True, "hertz_mindlin"))
    wrong = sized.forces.type_table.copy()
    wrong[...] = fixed.forces.type_table[0, 0]  # the small-small entry, as if every pair were small
    sized.engine.tables.type.from_numpy(wrong)
    steps = int(DROP_DURATION / fixed.time_step)
    fixed.advance(steps)
    sized.advance(steps)
    assert np.abs(np.sort(by_id(fixed, "position")[:, 2]) - np.sort(by_id(sized, "position")[:, 2])).max() > 1e-6


PERIOD = 0.06  # m, along x
SPEED = 0.5  # m/s


def _pair_across(x_first: float, x_second: float, friction: float = 0.5):
    """Two spheres in an x-periodic box without gravity, meeting obliquely (centres 0.4 d apart
    in y) with spin; ``x_*`` their starting x."""
    raw = _base([PERIOD, 0.06, 0.06], gravity=[0.0, 0.0, 0.0], periodic=["x"])
    raw["interaction"][0]["friction"] = friction
    raw["particle_type"] = [{"name": "grain", "diameter": LARGE, "material": "glass"}]
    raw["particles"] = [{"particle_type": "grain", "positions": [[x_first, 0.03, 0.03], [x_second, 0.034, 0.03]],
                         "velocities": [[SPEED, 0.0, 0.0], [-SPEED, 0.0, 0.0]],
                         "angular_velocities": [[0.0, 0.0, 40.0], [0.0, 0.0, -20.0]]}]
    return Simulation(parse_case(raw, source="<periodic pair>"))


# measured: 2.1e-15 m in position, 5.2e-15 m/s in velocity, 5.8e-13 rad/s in spin (positions
# near the face round to ulp(0.06 m) instead of ulp(0.03 m))
ACROSS_POSITION_TOLERANCE = 3e-14  # m
ACROSS_VELOCITY_TOLERANCE = 1e-13  # m/s
ACROSS_SPIN_TOLERANCE = 1e-11  # rad/s


def test_a_pair_colliding_across_a_periodic_face_is_the_pair_colliding_in_the_middle():
    gap = 0.002
    # across: the first sphere just below x = PERIOD, the second just above x = 0
    across = _pair_across(PERIOD - 0.5 * LARGE - 0.5 * gap, 0.5 * LARGE + 0.5 * gap)
    middle = _pair_across(0.5 * PERIOD - 0.5 * LARGE - 0.5 * gap, 0.5 * PERIOD + 0.5 * LARGE + 0.5 * gap)
    shift = 0.5 * PERIOD
    steps = int(3 * gap / SPEED / across.time_step)
    kept_spring_across = 0.0
    for _ in range(20):
        across.advance(steps // 20)
        middle.advance(steps // 20)
        springs = across.neighbors.pairs.history.to_numpy()[: across.neighbors.total_pairs // 2]
        kept_spring_across = max(kept_spring_across, float(np.abs(springs).max()))
    offset = by_id(across, "position") - by_id(middle, "position")
    offset[:, 0] = (offset[:, 0] + shift) % PERIOD - PERIOD * ((offset[:, 0] + shift) % PERIOD > 0.5 * PERIOD)
    assert np.abs(offset).max() < ACROSS_POSITION_TOLERANCE
    assert np.abs(by_id(across, "velocity") - by_id(middle, "velocity")).max() < ACROSS_VELOCITY_TOLERANCE
    assert np.abs(by_id(across, "angular_velocity") - by_id(middle, "angular_velocity")).max() < ACROSS_SPIN_TOLERANCE
    positions = by_id(across, "position")
    assert np.all((positions[:, 0] >= 0.0) & (positions[:, 0] <= PERIOD))  # wrapped into the domain
    assert kept_spring_across > 1e-8  # a tangential spring built up during the contact (m)
    # the control: without friction the spheres leave otherwise (the spring mattered)
    frictionless = _pair_across(PERIOD - 0.5 * LARGE - 0.5 * gap, 0.5 * LARGE + 0.5 * gap, friction=0.0)
    frictionless.advance(20 * (steps // 20))
    assert np.abs(by_id(frictionless, "velocity") - by_id(across, "velocity")).max() > 1e-3 * SPEED


def test_a_fully_periodic_gas_of_drawn_sizes_keeps_its_momentum():
    """400 spheres of a lognormal distribution in a box periodic along x, y and z, no gravity,
    no walls: every contact force acts on both spheres, so the total momentum stays to round-off."""
    raw = _base([0.08, 0.08, 0.08], gravity=[0.0, 0.0, 0.0], periodic=["x", "y", "z"], seed=3)
    raw["particle_type"] = [{"name": "grain", "material": "glass", "diameter": {
        "distribution": "lognormal", "median": 0.004, "sigma": 0.3, "min": 0.002, "max": 0.008}}]
    raw["insertion"] = [{"particle_type": "grain",
                         "region": {"box_min": [0.0, 0.0, 0.0], "box_max": [0.08, 0.08, 0.08]},
                         "rate": 1e9, "count": 400}]
    sim = Simulation(parse_case(raw, source="<periodic gas>"))
    sim.advance(1)
    rng = np.random.default_rng(2)
    sim.state.set_numpy("velocity", rng.normal(0.0, 0.5, (sim.state.count, 3)))
    def momentum():  # kg·m/s, and Σ m|v| (rows are reordered at each rebuild: read together)
        data = sim.particles(["inverse_mass", "velocity"])
        mass, velocity = 1.0 / data["inverse_mass"][: sim.state.count], data["velocity"][: sim.state.count]
        return (mass[:, None] * velocity).sum(axis=0), float(np.sum(mass * np.linalg.norm(velocity, axis=1)))

    radius = sim.particles(["radius"])["radius"][: sim.state.count]
    assert radius.min() < 0.0015 and radius.max() > 0.003  # sizes were drawn
    before, scale = momentum()
    sim.advance(3000)
    after, _ = momentum()
    assert sim.state.count == 400 and sim.neighbors.rebuilds > 5  # particles crossed the faces and met
    # measured: 1.4e-16 of Σ m|v| (the sums' rounding)
    assert np.abs(after - before).max() < 1e-15 * scale


def test_a_stream_inserted_across_a_periodic_face_overlaps_nothing_by_the_minimum_image():
    raw = _base([0.05, 0.05, 0.1], periodic=["x", "y"], seed=4)
    raw["material"].append({**GLASS, "name": "wall"})
    raw["interaction"].append({**raw["interaction"][0], "materials": ["glass", "wall"]})
    raw["wall"] = [{"name": "floor", "material": "wall", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}]
    raw["particle_type"] = [{"name": "grain", "material": "glass", "diameter": {
        "distribution": "uniform", "min": 0.003, "max": 0.006}}]
    # the region reaches past x = 0.05 and below y = 0: it wraps
    raw["insertion"] = [{"particle_type": "grain",
                         "region": {"box_min": [0.03, -0.02, 0.0], "box_max": [0.07, 0.02, 0.03]},
                         "rate": 1e9, "count": 120}]
    sim = Simulation(parse_case(raw, source="<periodic insertion>"))
    sim.advance(1)
    data = sim.particles(["position", "radius"])
    position, radius = data["position"][: sim.state.count], data["radius"][: sim.state.count]
    assert len(position) == 120
    assert np.all((position[:, :2] >= 0.0) & (position[:, :2] <= 0.05))
    assert np.any(position[:, 0] < 0.02) and np.any(position[:, 1] > 0.03)  # placed beyond the faces, wrapped
    offsets = position[:, None, :] - position[None, :, :]
    offsets[..., :2] -= 0.05 * np.round(offsets[..., :2] / 0.05)
    distance = np.linalg.norm(offsets, axis=-1) + np.eye(len(position))
    assert np.all(distance >= (radius[:, None] + radius[None, :]) * (1.0 - 1e-12))


@pytest.mark.parametrize("change, key, reason", [
    (lambda raw: raw["wall"].append({"name": "slope", "material": "glass",
                                     "plane": {"point": [0, 0, 0], "normal": [1, 0, 1]}}),
     "[[wall]] #1 ('slope').plane.normal", "crosses the periodic faces along x"),
    (lambda raw: raw["simulation"].update(domain_max=[0.025, 0.06, 0.06]), "[simulation].periodic",
     "period along x"),
    (lambda raw: raw["wall"].append({"name": "box", "material": "glass", "builder": "box", "builder_params": {
        "x_min": 0.0, "x_max": 0.06, "y_min": 0.0, "y_max": 0.06, "wall_heights": 0.05}}),
     "[[wall]] #1 ('box')", "periodic face along x"),
])
def test_what_would_cross_a_periodic_face_is_refused_naming_it(change, key, reason):
    raw = _base([PERIOD, 0.06, 0.06], periodic=["x"])
    raw["particle_type"] = [{"name": "grain", "diameter": LARGE, "material": "glass"}]
    raw["wall"] = []
    change(raw)
    with pytest.raises(CaseError) as error:
        Simulation(parse_case(raw, source="periodic.toml"))
    assert str(error.value).startswith(f"periodic.toml: {key}")
    assert reason in str(error.value)


def _brute_force_pairs(position, radius, skin, period=None):
    """Every ordered pair within r_i + r_j + skin (m), by the minimum image along the axes where
    ``period`` (m) is given (nan elsewhere)."""
    offsets = position[:, None, :] - position[None, :, :]
    if period is not None:
        periodic = ~np.isnan(period)
        offsets[..., periodic] -= period[periodic] * np.round(offsets[..., periodic] / period[periodic])
    separation = np.linalg.norm(offsets, axis=2)
    i, j = np.nonzero((separation < radius[:, None] + radius[None, :] + skin) & ~np.eye(len(position), dtype=bool))
    return set(zip(i.tolist(), j.tolist()))


@pytest.mark.parametrize("periodic", [[], ["x", "y"]], ids=["walls", "periodic x-y"])
def test_the_size_level_grids_list_exactly_the_pairs_brute_force_finds(periodic):
    """Binary spheres of size ratio 10 (1 and 10 mm, half the mass each), binned into a size
    level each (a small sphere looks through cells of its size): the list holds exactly
    the pairs within r_i + r_j + skin, also across periodic faces, while the gas moves."""
    raw = _base([0.06, 0.06, 0.06], gravity=[0.0, 0.0, 0.0], periodic=periodic, seed=2)
    raw["particle_type"] = [{"name": "grain", "material": "glass", "diameter": {
        "distribution": "discrete", "diameters": [0.001, 0.01], "fractions": [0.5, 0.5], "by": "mass"}}]
    raw["insertion"] = [{"particle_type": "grain",
                         "region": {"box_min": [0.0, 0.0, 0.0], "box_max": [0.06, 0.06, 0.06]},
                         "rate": 1e9, "count": 1500, "velocity": [0.3, -0.2, 0.1]}]
    sim = Simulation(parse_case(raw, source="<size levels>"))
    sim.advance(1)
    # the cost model (tdem.engine.neighbors.size_levels) gives each size a level of its own
    assert [level.radius for level in sim.size_levels] == [0.0005, 0.005]
    period = np.array([0.06 if axis in periodic else np.nan for axis in "xyz"])
    for _ in range(3):
        data = sim.particles(["position", "radius"])
        n = sim.n_particles
        owner, neighbour, _ = sim.neighbors.pairs_numpy(n)
        assert set(zip(owner.tolist(), neighbour.tolist())) == _brute_force_pairs(
            data["position"][:n], data["radius"][:n], sim.neighbors.skin, period if periodic else None)
        sim.advance(400)
        sim.rebuild_neighbors()


def test_a_narrow_distribution_keeps_one_grid_and_a_binary_one_gets_a_level_per_size():
    """The levels' cost model: levels cost a walk through each level's cells, so a lognormal of
    size ratio 3 is cheapest in one grid, while 1 and 10 mm spheres are cheapest in two grids,
    one per size (where one grid would have each small sphere test ~300 times more candidates)."""
    from tdem.engine.neighbors import neighbour_walk_cost, size_levels

    rng = np.random.default_rng(0)
    narrow = 0.5 * np.clip(np.exp(rng.normal(np.log(0.004), 0.27, 2000)), 0.004 / math.sqrt(3), 0.004 * math.sqrt(3))
    assert len(size_levels([0, 0, 0], [0.1] * 3, narrow.min(), narrow.max(), narrow, np.ones(2000), 0.001)) == 1
    binary, shares = np.array([0.0005, 0.005]), np.array([1000.0, 1.0])  # half the mass each
    levels = size_levels([0, 0, 0], [0.1] * 3, 0.0005, 0.005, binary, shares, 0.0005)
    assert [level.radius for level in levels] == [0.0005, 0.005]
    assert neighbour_walk_cost([0.005], binary, shares, 0.0005) > 20 * neighbour_walk_cost([0.0005, 0.005], binary,
                                                                                          shares, 0.0005)


def test_a_resumed_periodic_pour_of_drawn_sizes_repeats_the_uninterrupted_one_bit_for_bit(tmp_path):
    """A lognormal stream poured into an x–y periodic box, stopped after three snapshot
    intervals and resumed (the size stream's random state and the size drawn for the next
    particle included) ends exactly where the uninterrupted run ends."""
    from tdem.run.simulation import read_snapshot, resume

    raw = _base([0.04, 0.04, 0.1], gravity=[0.0, 0.0, -9.81], periodic=["x", "y"], seed=5, duration=0.1)
    raw["output"] = {"snapshot_interval": 0.02, "log_interval": 0.01}  # outputs where the whole run has them
    raw["material"].append({**GLASS, "name": "wall"})
    raw["interaction"].append({**raw["interaction"][0], "materials": ["glass", "wall"]})
    raw["wall"] = [{"name": "floor", "material": "wall", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}]
    raw["particle_type"] = [{"name": "grain", "material": "glass", "diameter": {
        "distribution": "lognormal", "median": 0.005, "sigma": 0.3, "min": 0.003, "max": 0.009}}]
    # 100 grains at 1500 /s: the stream runs to 0.067 s, past the stop at 0.06 s
    raw["insertion"] = [{"particle_type": "grain", "rate": 1500.0, "count": 100,
                         "region": {"box_min": [0.0, 0.0, 0.03], "box_max": [0.04, 0.04, 0.08]}}]
    Simulation(parse_case(raw)).run(tmp_path / "whole", progress=False)
    time_step = Simulation(parse_case(raw)).time_step
    raw["simulation"]["duration"] = 3 * round(0.02 / time_step) * time_step  # stop at a snapshot, mid-stream
    Simulation(parse_case(raw)).run(tmp_path / "parts", progress=False)
    resume(tmp_path / "parts", {"simulation.duration": 0.1}, progress=False)
    whole, parts = read_snapshot(tmp_path / "whole"), read_snapshot(tmp_path / "parts")
    assert whole["step"] == parts["step"] and len(whole["id"]) == 100
    for name in ("id", "radius", "position", "velocity", "angular_velocity"):
        assert np.array_equal(whole[name], parts[name]), name
    assert np.unique(whole["radius"]).size == 100  # every grain its own size
