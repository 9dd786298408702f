"""What a log record costs the run (a benchmark, not a test; issue 40's third part): the
device reduction it reads (``Simulation.log_measures``) and the last good state it keeps on the
device (``checkpoint.KeptState.keep``: the neighbour list too when it was rebuilt since the last
record, as in a pour; without, as in a settled bed), beside what the same record read before — the host
copies of the arrays (kinetic energy, overlap, settling, the centres behind the walls) and a
host snapshot for the last good state.

    python bench/log_cost.py --size 10000 --threads 1 --repeats 51

The settled fcc bed of bench/throughput.py after a few hundred steps (its pair list full);
prints milliseconds per record each way (medians) and their ratio.
"""
import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))

WARMUP_STEPS = 300


def median_ms(action, repeats: int) -> float:
    from tdem.backend.taichi_api import ti

    times = []
    for _ in range(repeats):
        ti.sync()
        start = time.perf_counter()
        action()
        ti.sync()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=10000, help="spheres of the bed (2000, 5000, 10000, 50000)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=51)
    args = parser.parse_args()

    from tdem.backend.runtime import init_taichi

    init_taichi(threads=args.threads)
    from throughput import BEDS, bed_case

    from tdem.run.checkpoint import KeptState
    from tdem.run.simulation import Simulation

    sim = Simulation(bed_case(*BEDS[args.size]))
    sim.advance(WARMUP_STEPS)
    kept = KeptState()

    def host_reads():  # what a record read before: whole arrays copied to the host
        sim.kinetic_energy(), sim.max_overlap_ratio(), sim.settling(), sim.behind_plane_walls().sum()

    kept.keep(sim)
    figures = {
        "reduction on the device (log_measures)": median_ms(sim.log_measures, args.repeats),
        "state kept on the device, no rebuild since (KeptState.keep)": median_ms(lambda: kept.keep(sim),
                                                                                args.repeats),
        "state kept on the device, the list rebuilt since": median_ms(lambda: KeptState().keep(sim), args.repeats),
        "host reads of the arrays (before)": median_ms(host_reads, args.repeats),
        "host snapshot of the last good state (before)": median_ms(sim.snapshot_data, args.repeats),
    }
    print(f"{sim.n_particles} spheres, {args.threads} thread(s), medians of {args.repeats}:")
    for name, ms in figures.items():
        print(f"  {name:55s} {ms:8.3f} ms")
    names = list(figures)
    before = figures[names[3]] + figures[names[4]]
    for kept_name in names[1:3]:
        now = figures[names[0]] + figures[kept_name]
        print(f"  a record now ({kept_name.split(', ', 1)[1].split(' (')[0]}) {now:.3f} ms, before {before:.3f} ms: "
              f"{before / now:.1f}x less")


if __name__ == "__main__":
    main()
