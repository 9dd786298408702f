"""Scenes share engines: the fields and kernels of a scene are reused by the next scene of the
same physics, so a process compiles each kernel a few times, not once per scene.

A thousand scenes of different sizes, time steps, gravities, walls and materials built and
stepped in one process: after the first few scenes no engine is made and no kernel compiled
any more (Taichi's count of compiled kernel instances), and every scene still steps as physics
says (a free fall under its gravity, exact to round-off, from a state left by other scenes).
"""
import numpy as np

from tdem.engine import pool
from tdem.run.simulation import Simulation
from tdem.study.verification import ElasticMaterial
from scenes import lattice_bed_case

SCENES = 1000


def compiled_instances(engine) -> int:
    """Compiled versions Taichi holds of the engine's kernels."""
    return sum(len(getattr(kernels, name)._primal.compiled_kernels)
               for kernels in (engine.state_kernels, engine.neighbor_kernels, engine.step_kernels)
               for name in dir(type(kernels)) if hasattr(getattr(type(kernels), name), "_primal"))


def test_a_thousand_scenes_in_one_process_reuse_a_few_engines_and_their_compiled_kernels():
    rng = np.random.default_rng(7)
    used, after_first_scenes = set(), None
    for scene in range(SCENES):
        diameter = float(rng.uniform(0.002, 0.02))
        case = lattice_bed_case("fcc", columns=int(rng.integers(2, 5)), layers=int(rng.integers(1, 4)),
                                diameter=diameter,
                                particle=ElasticMaterial(float(rng.uniform(1e7, 1e10)), 0.3, float(rng.uniform(1000, 8000))),
                                rayleigh_fraction=float(rng.uniform(0.05, 0.3)),
                                walls="mesh" if scene % 10 == 0 else "plane")
        sim = Simulation(case)
        gravity = np.asarray(case.simulation["gravity"], dtype=float)
        lifted = sim.particles(["position"])["position"] + np.array([0.0, 0.0, 10.0 * diameter])
        sim.state.set_numpy("position", lifted)  # high above the floor: a free fall
        sim.state.set_numpy("position_at_rebuild", lifted)
        sim.rebuild_neighbors()
        sim.advance(3)
        used.add(id(sim.engine))
        if scene == 20:  # by now each kernel was compiled for each way it is launched
            after_first_scenes = (len(pool.engines()), sum(compiled_instances(engine) for engine in pool.engines()))
        if scene % 97 == 0:  # every particle fell freely: v = g t exactly (velocity Verlet)
            velocity = sim.particles(["velocity"])["velocity"]
            assert np.allclose(velocity, gravity * sim.time, rtol=1e-12, atol=0.0)
        del sim
    # a few engines (plane walls, mesh walls, and what earlier tests of the session left free) ...
    assert len(used) <= 2 * pool.FREE_ENGINES_KEPT
    # ... and after the first scenes no engine made and no kernel compiled
    assert (len(pool.engines()), sum(compiled_instances(engine) for engine in pool.engines())) == after_first_scenes


def test_checking_and_exporting_a_case_loads_no_taichi(tmp_path):
    """`tdem check` and `tdem export liggghts` work on the case and its NumPy parameter tables
    alone: Taichi (and its start-up) is the engine's, not theirs."""
    import subprocess
    import sys

    probe = ("import sys, contextlib, io\n"
             "from tdem.cli import main\n"
             "with contextlib.redirect_stdout(io.StringIO()):\n"
             f"    assert main(['check', '--model', 'F']) == 0\n"
             f"    assert main(['export', 'liggghts', '--model', 'F', '--out', {str(tmp_path)!r}]) == 0\n"
             "print(any(name in sys.modules for name in ('taichi', 'quadrants', 'taichi_forge')))\n")
    output = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert output.strip().splitlines()[-1] == "False"


def test_a_cache_lock_left_by_a_killed_process_no_longer_costs_every_later_run_its_compiled_kernels(tmp_path):
    """Taichi's offline cache lock is a bare file; one left by a killed process made every later
    process read no cache and save none. A process of tdem removes it once it is stale (and only
    then), so its kernels are saved to the cache again."""
    import os
    import subprocess
    import sys
    import time

    from tdem.backend.runtime import STALE_TAICHI_CACHE_LOCK_S, TAICHI_CACHE_LOCK_NAME, clear_stale_cache_lock

    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / TAICHI_CACHE_LOCK_NAME).touch()  # a lock a live process holds now: left alone
    assert not clear_stale_cache_lock(fresh) and (fresh / TAICHI_CACHE_LOCK_NAME).exists()
    cache = tmp_path / "cache"
    cache.mkdir()
    left = cache / TAICHI_CACHE_LOCK_NAME
    left.touch()
    killed_at = time.time() - 2 * STALE_TAICHI_CACHE_LOCK_S
    os.utime(left, (killed_at, killed_at))
    probe = ("from tdem.backend.taichi_api import ti\nfrom tdem.backend.runtime import init_taichi\ninit_taichi()\n"
             "x = ti.field(ti.f64, shape=4)\n@ti.kernel\ndef fill():\n    for i in x:\n        x[i] = i\n"
             "fill()\nassert x.to_numpy().sum() == 6.0\n")
    (tmp_path / "probe.py").write_text(probe)  # Taichi reads a kernel's source from its file
    done = subprocess.run([sys.executable, str(tmp_path / "probe.py")], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": str(cache)})
    assert done.returncode == 0, done.stderr
    assert f"removed {left}" in done.stderr and "failed" not in done.stderr
    assert not left.exists() and list(cache.glob("*.tic")), "the kernel was not saved to the cache"
