"""Where a step's time goes, stage by stage, on one thread (a benchmark, not a test): the whole
step (``Simulation.advance``), the force pass' two stages each alone (the pairs each particle
owns; the gather of the mirrored pairs and the plane walls), and the rest (kick, drift, the
launch) by difference — beside LAMMPS' section table (Pair / Modify) of the same bed, which
``bench/compare_liggghts.py --scenes e --keep DIR`` leaves in ``DIR/e_10000_lammps/log.bench``.

    python bench/stages.py --scene e --rounds 12        # the settled random bed
    python bench/stages.py --scene a --rounds 12        # the fcc bed

Each stage is timed ``--rounds`` times (``--steps`` each; the whole steps first, then the two
stages in turn) and its fastest round kept: the shared host only ever adds time. Prints ns per particle-step and the bed's neighbour-list
entries and touching pairs per sphere.
"""
import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))

WARMUP_STEPS = 300


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="e", choices=["a", "c", "e"], help="bench/compare_liggghts.py's scenes")
    parser.add_argument("--size", type=int, default=10000)
    parser.add_argument("--steps", type=int, default=300, help="steps a round")
    parser.add_argument("--rounds", type=int, default=12)
    args = parser.parse_args()

    from tdem.backend.runtime import init_taichi

    init_taichi(threads=1)
    import compare_liggghts

    from tdem.engine.neighbors import neighbor_arrays
    from tdem.run.simulation import Simulation
    from tdem.backend.taichi_api import ti

    sim = Simulation(compare_liggghts.build_case(args.scene, args.size), stepping="one thread")
    sim.advance(WARMUP_STEPS)
    n, neighbors = sim.state.count, sim.neighbors
    kernels = sim.stepper.kernels
    engine = kernels.engine
    OWNED, GATHER = 0, 1

    @ti.kernel
    def force_stage(n: ti.i32, repeats: ti.i32, stage: ti.template(), pairs: ti.template(),
                    triangle_index: ti.template()):
        state, rows, scalars = ti.static(engine.state, engine.rows, engine.scalars)
        arrays = ti.static(neighbor_arrays(rows, pairs, triangle_index))
        ti.loop_config(serialize=True)
        for _ in range(repeats):
            for p in range(n):
                if ti.static(stage == OWNED):
                    kernels.forces.owned_pairs(state, arrays, engine.tables, scalars, p, scalars.time_step)
                else:
                    kernels.forces.gather(state, arrays, engine.planes, engine.triangles, engine.tables, scalars,
                                          engine.flags, p, scalars.time_step)

    def ns_per_particle_step(action) -> float:
        ti.sync()
        start = time.perf_counter()
        action()
        ti.sync()
        return 1e9 * (time.perf_counter() - start) / (args.steps * n)

    pairs, triangles = neighbors.pairs, neighbors.triangle_index
    stages = {"whole step": lambda: sim.advance(args.steps),
              "owned pairs": lambda: force_stage(n, args.steps, OWNED, pairs, triangles),
              "gather (mirrored pairs, plane walls)": lambda: force_stage(n, args.steps, GATHER, pairs, triangles)}
    # the whole steps first: the stages alone, repeated, wind the springs and pile up the forces
    # of a bed that does not move, so no step may follow them
    best = {name: min(ns_per_particle_step(action) for _ in range(args.rounds)) for name, action in stages.items()
            if name == "whole step"}
    start = neighbors.start.to_numpy()[: n + 1]
    owned = int(start[n] - neighbors.lower.to_numpy()[:n].sum())
    live = neighbors.pairs.live.to_numpy()[:owned] > 0  # the other pairs' results are stale
    touching = int((live & (neighbors.pairs.result.to_numpy()[:owned, -1] > 0)).sum())
    for _ in range(args.rounds):
        for name, action in stages.items():
            if name != "whole step":
                best[name] = min(best.get(name, float("inf")), ns_per_particle_step(action))
    print(f"scene {args.scene}: {n} spheres, {start[n] / n:.1f} list entries and {2 * touching / n:.2f} touching "
          f"pairs a sphere; fastest of {args.rounds} rounds of {args.steps} steps, one thread, ns per particle-step:")
    for name, ns in best.items():
        print(f"  {name:40s} {ns:6.1f}")
    rest = best["whole step"] - best["owned pairs"] - best["gather (mirrored pairs, plane walls)"]
    print(f"  {'the rest (kick + drift, launch)':40s} {rest:6.1f}")


if __name__ == "__main__":
    main()
