"""Broad phase: the Verlet list holds exactly the pairs a brute-force search finds, grows
instead of dropping pairs, keeps particles in cell order, and the parallel and single-thread
paths give the same trajectory."""
import numpy as np
import pytest

from tdem.case import parse_case
from tdem.engine.neighbors import INITIAL_PAIRS_PER_PARTICLE
from tdem.run.simulation import Simulation
from tdem.run.stepping_path import ALL_THREADS, ONE_THREAD
from scenes import lattice_bed_case, random_binary_gas


def brute_force_pairs(position, radius, skin):
    separation = np.linalg.norm(position[:, None, :] - position[None, :, :], axis=2)
    cutoff = radius[:, None] + radius[None, :] + skin
    i, j = np.nonzero((separation < cutoff) & ~np.eye(len(position), dtype=bool))
    return set(zip(i.tolist(), j.tolist()))


def listed_pairs(sim):
    owner, neighbour, _ = sim.neighbors.pairs_numpy(sim.n_particles)
    return set(zip(owner.tolist(), neighbour.tolist()))


def test_the_neighbour_list_equals_brute_force_for_a_binary_mixture():
    sim = Simulation(random_binary_gas())
    for _ in range(4):
        data = sim.particles(["position", "radius"])
        assert listed_pairs(sim) == brute_force_pairs(data["position"], data["radius"], sim.neighbors.skin)
        sim.advance(300)
        sim.rebuild_neighbors()


def test_the_pair_list_grows_instead_of_dropping_pairs():
    # a wide skin: ~130 neighbours per particle, more than the engine's first pair buffer holds
    # (INITIAL_PAIRS_PER_PARTICLE per particle of its capacity), so the buffer has grown, in this
    # scene or in an earlier one on the same engine
    sim = Simulation(random_binary_gas(skin=0.04))
    assert sim.neighbors.total_pairs > INITIAL_PAIRS_PER_PARTICLE * sim.engine.capacity.particles
    assert sim.neighbors.pairs.size >= sim.neighbors.total_pairs
    data = sim.particles(["position", "radius"])
    assert listed_pairs(sim) == brute_force_pairs(data["position"], data["radius"], sim.neighbors.skin)


def test_particles_are_kept_in_cell_order():
    sim = Simulation(random_binary_gas())
    sim.advance(500)
    sim.rebuild_neighbors()
    position = sim.particles(["position"])["position"]
    neighbors = sim.neighbors
    cells = np.floor((position - np.asarray(neighbors.origin)) / neighbors.cell_size).astype(int)
    cells = np.clip(cells, 0, np.asarray(neighbors.dims) - 1)
    linear = (cells[:, 2] * neighbors.dims[1] + cells[:, 1]) * neighbors.dims[0] + cells[:, 0]
    assert np.all(np.diff(linear) >= 0)


def test_parallel_kernels_and_the_single_thread_path_agree():
    """Each particle gathers its own forces, so the multi-step kernel on every thread and on
    one thread compute identical trajectories (no atomics, no race on the sums)."""
    case = lattice_bed_case("fcc", columns=5, layers=6, duration=0.01)
    serial = Simulation(case, stepping=ONE_THREAD)
    serial.advance(3000)
    assert serial.serial
    parallel = Simulation(case, stepping=ALL_THREADS)
    parallel.advance(3000)
    assert not parallel.serial
    order_s = np.argsort(serial.particles(["particle_id"])["particle_id"])
    order_p = np.argsort(parallel.particles(["particle_id"])["particle_id"])
    for name in ("position", "velocity", "angular_velocity"):
        assert np.array_equal(serial.particles([name])[name][order_s], parallel.particles([name])[name][order_p])


def test_every_lane_of_the_parallel_kernel_stops_after_the_step_that_needs_a_rebuild():
    """A gas of 612 spheres (a 0.2 mm skin) in which some sphere moves more than half the skin every few steps:
    hundreds of launches of the multi-step parallel kernel end early. Each lane must stop after
    that same step, also a lane whose thread started late and finds the other lanes ahead (it
    once stopped at the first step it read the mark in, leaving a chunk it held undone and the
    other lane waiting for it forever): the steps counted, the rebuilds and the trajectories
    equal one thread's bit for bit."""
    sims = {}
    for stepping in (ONE_THREAD, ALL_THREADS):
        sims[stepping] = sim = Simulation(random_binary_gas(skin=2e-4), stepping=stepping)
        sim.advance(3000)
    one, lanes = sims[ONE_THREAD], sims[ALL_THREADS]
    assert one.step_count == lanes.step_count == 3000
    assert lanes.neighbors.rebuilds == one.neighbors.rebuilds > 100
    for name in ("position", "velocity", "angular_velocity"):
        order = [np.argsort(sim.particles(["particle_id"])["particle_id"]) for sim in (one, lanes)]
        assert np.array_equal(one.particles([name])[name][order[0]], lanes.particles([name])[name][order[1]]), name


def test_the_gpu_path_steps_one_launch_a_step_and_never_compiles_the_lanes(monkeypatch):
    """On a GPU a step is one launch of parallel loops (tdem.engine.integrate.Stepper.step): the
    CPU's multi-step lane kernel is neither compiled nor launched, no trial of CPU ways is made,
    and the numbers are one CPU thread's bit for bit. Run here with tdem told it is on a GPU,
    the same kernels on Taichi's CPU backend (bench/gpu_check.py runs them on a real one)."""
    import tdem.run.simulation as simulation
    import tdem.run.stepping_path as stepping_path
    from tdem.engine.integrate import Stepper

    one = Simulation(random_binary_gas(skin=2e-4), stepping=ONE_THREAD)
    one.advance(3000)
    monkeypatch.setattr(simulation, "on_gpu", lambda: True)
    # as a CPU run would choose between the ways (the suite's workers have one thread and no choice)
    monkeypatch.setattr(simulation, "cpu_threads", lambda: 2)
    monkeypatch.setattr(stepping_path, "MIN_PARTICLES_FOR_THREADS", 256)
    lane_launches = []
    monkeypatch.setattr(Stepper, "parallel_steps", lambda *args: lane_launches.append(args))
    gpu = Simulation(random_binary_gas(skin=2e-4))
    gpu.advance(3000)
    assert lane_launches == [] and simulation.ALL_THREADS not in gpu._compiled_paths
    assert gpu.stepping.history == [] and gpu.stepping_now == "gpu" and not gpu.serial
    assert gpu.neighbors.rebuilds == one.neighbors.rebuilds > 100
    for name in ("position", "velocity", "angular_velocity"):
        order = [np.argsort(sim.particles(["particle_id"])["particle_id"]) for sim in (one, gpu)]
        assert np.array_equal(one.particles([name])[name][order[0]], gpu.particles([name])[name][order[1]]), name


@pytest.mark.parametrize("small_radius, count, contact_time", [(0.0025, 40, 1.1e-4), (0.001, 250, 7e-5)],
                         ids=["size ratio 4", "size ratio 10"])
def test_a_large_sphere_touching_dozens_of_small_ones_feels_every_contact(small_radius, count, contact_time):
    """A 20 mm sphere in a shell of 5 mm (or 2 mm) spheres all moving inward: the contacts found
    by the solver are exactly those a brute-force overlap test finds, none dropped — the pair
    list grows from its initial 16 slots per particle to the large sphere's 250 neighbours."""
    large_radius = 0.01
    directions = []
    golden = np.pi * (3.0 - np.sqrt(5.0))
    for k in range(count):  # Fibonacci sphere: evenly spread directions
        z = 1 - 2 * (k + 0.5) / count
        r = np.sqrt(1 - z * z)
        directions.append([r * np.cos(golden * k), r * np.sin(golden * k), z])
    directions = np.asarray(directions)
    shell = directions * (large_radius + small_radius + 1e-5)
    raw = {
        "simulation": {"duration": 1.0, "gravity": [0, 0, 0], "domain_min": [-0.05] * 3, "domain_max": [0.05] * 3},
        "material": [{"name": "grain", "youngs_modulus": 1e9, "poisson_ratio": 0.3, "density": 2700.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.5, "friction": 0.5}],
        "particle_type": [{"name": "large", "diameter": 2 * large_radius, "material": "grain"},
                          {"name": "small", "diameter": 2 * small_radius, "material": "grain"}],
        "particles": [{"particle_type": "large", "positions": [[0, 0, 0]]},
                      {"particle_type": "small", "positions": shell.tolist(),
                       "velocities": (-0.2 * directions).tolist()}],
    }
    sim = Simulation(parse_case(raw))
    sim.advance(int(contact_time / sim.time_step))  # approach, then about half the Hertz contact time
    data = sim.particles(["position", "radius", "particle_id", "force"])
    large = np.nonzero(data["particle_id"] == 0)[0][0]
    distance = np.linalg.norm(data["position"] - data["position"][large], axis=1)
    touching = (distance < data["radius"] + large_radius) & (np.arange(len(distance)) != large)
    assert touching.sum() == count
    # every small sphere is pushed outward by the large one, none ignored
    outward = np.einsum("ij,ij->i", data["force"], data["position"] - data["position"][large])
    assert np.all(outward[touching] > 0)
    # action = reaction: the large sphere feels exactly the sum of what it exerts
    total = data["force"][large] + data["force"][touching].sum(axis=0)
    assert np.linalg.norm(total) < 1e-12 * np.abs(data["force"][touching]).sum()
