"""Where the time of a scene goes: the Taichi kernel profiler over a stretch of steps, started
from a snapshot of an earlier run (so a pour can be profiled mid-flow).

    python bench/profile.py --model F --set simulation.stiffness_scale=1e-4 \
        --from runs/model_F-... --snapshot 20 --steps 5000 --threads 2

Prints wall time per step and per particle-step, neighbour rebuilds, and the kernels sorted by
total time (Taichi's table).
"""
import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tdem.case import load_case, parse_override  # noqa: E402
from tdem.case import case_path_for_model  # noqa: E402
from tdem.backend.runtime import init_taichi  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--case")
    source.add_argument("--model")
    parser.add_argument("--set", action="append", default=[])
    parser.add_argument("--from", dest="run_dir", help="run folder to take the starting state from")
    parser.add_argument("--snapshot", default="final", help="snapshot index in --from (default final)")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--stepping", choices=["one thread", "all threads"], default=None,
                        help="force this way of stepping (default: as --threads forces, else measured)")
    args = parser.parse_args()

    init_taichi(threads=args.threads, kernel_profiler=True)
    from tdem.backend.taichi_api import ti

    from tdem.run.simulation import Simulation, read_snapshot

    path = Path(args.case) if args.case else case_path_for_model(args.model)
    case = load_case(path, overrides=dict(parse_override(text) for text in args.set))
    sim = Simulation(case, stepping=args.stepping)
    if args.run_dir:
        sim.restore(read_snapshot(args.run_dir, args.snapshot))
    sim.advance(50)  # compile everything before timing
    ti.sync()
    ti.profiler.clear_kernel_profiler_info()
    spent = {}

    def timed(owner, name, label):
        method = getattr(owner, name)

        def wrapper(*args, **kwargs):
            begin = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - begin
        setattr(owner, name, wrapper)

    timed(sim, "_insert", "insertion (placement + rebuild)")
    timed(sim.inserter, "place", "insertion: placement") if sim.inserter else None
    timed(sim.state, "add", "insertion: adding to the state")
    timed(sim, "_rebuild", "neighbour rebuilds (all)")
    timed(sim, "_compute_forces", "force pass after a rebuild")
    timed(sim.stepper, "serial_steps", "steps on one thread (launch + kernel)")
    timed(sim.stepper, "parallel_steps", "steps on every thread (launch + kernel)")
    timed(sim.stepper, "step", "steps, one per launch (GPU)")
    rebuilds = sim.neighbors.rebuilds
    particles = sim.n_particles
    start = time.perf_counter()
    sim.advance(args.steps)
    ti.sync()
    wall = time.perf_counter() - start
    print(f"{case.name}: t = {sim.time:.4g} s, {particles}->{sim.n_particles} particles, {args.steps} steps "
          f"in {wall:.2f} s: {1e3 * wall / args.steps:.3f} ms/step, "
          f"{1e9 * wall / (args.steps * max(particles, 1)):.0f} ns/particle-step, "
          f"{sim.neighbors.rebuilds - rebuilds} rebuilds, {sim.neighbors.total_pairs} list entries")
    for trial in sim.stepping.history:
        print("  stepping trial:", trial)
    for label, seconds in spent.items():
        print(f"  {label:40s} {seconds:7.3f} s  ({100 * seconds / wall:4.1f} %)")
    ti.profiler.print_kernel_profiler_info()


if __name__ == "__main__":
    main()
