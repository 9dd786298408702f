"""The engine compiles its kernels once per choice of physics and takes every scene as data.

A thousand scenes of different sizes, time steps, gravities, walls and materials built and
stepped in one process: each kernel is compiled once (Taichi's count of its instances), and
every scene still steps as physics says (a free fall under its own gravity, exact to round-off).
"""
import numpy as np

from tdem.engine.forces import compile_key, force_functions
from tdem.engine.integrate import step_kernels
from tdem.simulation import Simulation
from tdem.verification import Material, lattice_bed_case

SCENES = 1000


def compiled_instances(kernels) -> int:
    """How many compiled versions Taichi holds of the stepping kernel."""
    return len(kernels.run._primal.compiled_kernels)


def test_a_thousand_scenes_in_one_process_share_one_compilation_of_each_kernel():
    rng = np.random.default_rng(7)
    keys, instances, after_first_scenes = set(), {}, None
    for scene in range(SCENES):
        columns = int(rng.integers(2, 5))
        case = lattice_bed_case("fcc", columns=columns, layers=int(rng.integers(1, 4)),
                                diameter=float(rng.uniform(0.002, 0.02)),
                                particle=Material(float(rng.uniform(1e7, 1e10)), 0.3, float(rng.uniform(1000, 8000))),
                                rayleigh_fraction=float(rng.uniform(0.05, 0.3)),
                                walls="mesh" if scene % 10 == 0 else "plane")
        sim = Simulation(case)
        gravity = np.asarray(case.simulation["gravity"], dtype=float)
        lifted = sim.particles(["position"])["position"] + np.array([0.0, 0.0, 10.0 * case.particle_types[0].diameter])
        sim.state.set_numpy("position", lifted)  # high above the floor: a free fall
        sim.state.set_numpy("position_at_rebuild", lifted)
        sim.rebuild_neighbors()
        sim.advance(3)
        key = compile_key(sim.slots, sim.triangles.n > 0)
        keys.add(key)
        instances[key] = compiled_instances(step_kernels(key))
        if scene == 20:  # by now each kernel was compiled for each way it is launched
            after_first_scenes = dict(instances)
        if scene % 97 == 0:  # every particle fell freely: v = g t exactly (velocity Verlet)
            velocity = sim.particles(["velocity"])["velocity"]
            assert np.allclose(velocity, gravity * sim.time, rtol=1e-12, atol=0.0)
        del sim
    assert len(keys) == 2  # plane walls and mesh walls
    assert instances == after_first_scenes  # no kernel compiled again for the 980 scenes after
    assert all(force_functions(key) is step_kernels(key).forces for key in keys)
