"""Does the engine still compute what it computed? Reference scenes stepped and their final
states written, or compared with states written before (a check for engine rewrites, not a test:
it takes minutes).

Scenes: the 510-sphere fcc bed (``lattice_bed_case``, 7 columns, 12 layers; one thread, many steps
per launch) in a box of plane walls and in the same box as a mesh, each 3 000 steps from rest, and
a 1 878-sphere bed (13 columns, 12 layers; parallel kernels) 1 000 steps in both boxes; the box_drop
example (insertion, plane walls) 4 000 steps; Model F's first 20 000 steps (insertion, ramp,
disruptors, container mesh); a cohesive powder pour; and a resume (Model F stopped after 10 000
steps, its snapshot restored into a new Simulation and stepped to 20 000).

    python bench/engine_equivalence.py --write /tmp/engine_before      # with the old engine
    python bench/engine_equivalence.py --compare /tmp/engine_before    # with the new one

The comparison prints, per scene and quantity, the largest difference (0 = bit for bit).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # tests/scenes.py: the shared scenes
QUANTITIES = ("position", "velocity", "angular_velocity", "force", "torque")


def _state(sim) -> dict:
    data = sim.particles(["particle_id"] + list(QUANTITIES))
    order = np.argsort(data["particle_id"])
    return {name: np.asarray(values)[order] for name, values in data.items()}


def _bed(walls: str, columns: int = 7):
    from tdem.study.verification import ElasticMaterial
    from scenes import lattice_bed_case

    return lattice_bed_case("fcc", columns=columns, layers=12, diameter=0.01, particle=ElasticMaterial(6e10, 0.25, 2500.0),
                            wall=ElasticMaterial(6e10, 0.25, 2500.0), restitution=0.3, friction=0.5,
                            rayleigh_fraction=0.2, walls=walls)


def _load(name: str, **overrides):
    from tdem.case import load_case

    return load_case(ROOT / "cases" / name, overrides=overrides or None)


def scenes():
    """(name, case builder, steps)."""
    return [
        ("bed_plane", lambda: _bed("plane"), 3000),
        ("bed_mesh", lambda: _bed("mesh"), 3000),
        ("large_bed_plane", lambda: _bed("plane", 13), 1000),
        ("large_bed_mesh", lambda: _bed("mesh", 13), 1000),
        ("box_drop", lambda: _load("examples/box_drop.toml"), 4000),
        ("cohesive_powder", lambda: _load("examples/cohesive_powder.toml"), 4000),
        ("model_F", lambda: _load("model_F.toml"), 20000),
    ]


def run_all(only=None) -> dict[str, dict]:
    from tdem.run.simulation import Simulation

    results = {}
    for name, build, steps in scenes():
        if only and name not in only:
            continue
        start = time.perf_counter()
        sim = Simulation(build())
        sim.advance(steps)
        results[name] = _state(sim)
        print(f"{name}: {sim.n_particles} particles, {steps} steps, {time.perf_counter() - start:.1f} s",
              file=sys.stderr)
        if name == "model_F" and (not only or "model_F_resumed" in only):  # the resume: stop halfway, restore into a new Simulation, go on
            first = Simulation(build())
            first.advance(steps // 2)
            snapshot = first.snapshot_data()
            flat = {key: value for key, value in snapshot.items() if key not in ("extra", "attrs")}
            flat.update(snapshot["extra"])
            flat.update(snapshot["attrs"])
            flat["step"] = first.step_count
            resumed = Simulation(build())
            resumed.restore(flat)
            resumed.advance(steps - steps // 2)
            results["model_F_resumed"] = _state(resumed)
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path, help="folder to write the final states into")
    group.add_argument("--compare", type=Path, help="folder of states written before")
    parser.add_argument("--scenes", nargs="+", help="only these scenes (default: all)")
    parser.add_argument("--threads", type=int, default=None,
                        help="CPU threads (1: every scene on the single-thread path; default all cores)")
    args = parser.parse_args()
    from tdem.backend.runtime import init_taichi

    init_taichi(threads=args.threads)
    results = run_all(args.scenes)
    if args.write:
        args.write.mkdir(parents=True, exist_ok=True)
        for name, state in results.items():
            np.savez(args.write / f"{name}.npz", **state)
        return
    worst = 0.0
    for name, state in results.items():
        if not (args.compare / f"{name}.npz").exists():
            print(f"{name}: no state written before")
            continue
        before = np.load(args.compare / f"{name}.npz")
        if not np.array_equal(before["particle_id"], state["particle_id"]):
            print(f"{name}: different particles ({len(before['particle_id'])} before, {len(state['particle_id'])} now)")
            worst = np.inf
            continue
        differences = {quantity: float(np.max(np.abs(before[quantity] - state[quantity]), initial=0.0))
                       for quantity in QUANTITIES}
        worst = max(worst, *differences.values())
        print(f"{name}: " + ", ".join(f"{quantity} {value:.3g}" for quantity, value in differences.items()))
    print("bit for bit" if worst == 0.0 else f"largest difference {worst:.3g}")


if __name__ == "__main__":
    main()
