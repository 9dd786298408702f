"""How fast a stretch of a real run steps (a benchmark, not a test): a run folder's snapshot
restored into a new Simulation at the case's own settings (default threads and stepping) and
stepped ``--steps`` more, timed; the same stretch in two checkouts compares their engines on
the main job's own bed (the shared host's speed moves by the hour, so alternate them).

    python bench/stretch.py runs/model_F-... --snapshot 60 --steps 50000 --repeats 3
    PYTHONPATH=/path/to/other/checkout python bench/stretch.py ...        # the other engine

Prints the seconds of each repeat, their median and ns per particle-step.
"""
import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--snapshot", default="final", help="the snapshot's index, or final")
    parser.add_argument("--steps", type=int, default=50000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    import tdem
    from tdem.case import load_case
    from tdem.io.run_folder import read_snapshot
    from tdem.run.simulation import Simulation

    case = load_case(args.run_dir / "case.toml")
    snapshot = read_snapshot(args.run_dir, args.snapshot)
    seconds = []
    for _ in range(args.repeats):
        sim = Simulation(case)
        sim.restore(snapshot)
        sim.advance(10)  # compiled, the first list built
        start = time.perf_counter()
        sim.advance(args.steps)
        seconds.append(time.perf_counter() - start)
    particles = sim.n_particles
    median = statistics.median(seconds)
    print(f"tdem from {Path(tdem.__file__).parents[1]}: {particles} particles from t = {float(snapshot['time']):.3f} s, "
          f"{args.steps} steps: " + ", ".join(f"{s:.2f}" for s in seconds)
          + f" s; median {median:.2f} s, {1e9 * median / (args.steps * particles):.1f} ns per particle-step")


if __name__ == "__main__":
    main()
