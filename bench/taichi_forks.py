"""Upstream Taichi against its maintained forks on tdem's own work (a benchmark, not a test).

Each flavour (``tdem/backend/taichi_api.py``: ``TDEM_TAICHI=taichi | quadrants | taichi-forge``) runs
in its own process with its own Python (a virtual environment where it and tdem are
installed: ``--flavour quadrants=/path/venv/bin/python``); the flavours and thread counts
alternate, ``--repeats`` rounds, medians. Per flavour:

- start-up: from the process' start to the settled 10k bed built and stepped once (its kernels
  from the flavour's warm offline cache: one unmeasured process first fills it);
- the cost of launching an empty kernel (µs);
- stepping the settled 10k bed ``--steps`` steps at 1 and 2 threads (ns per particle-step),
  and whether the final positions are those of the first flavour bit for bit.

    python bench/taichi_forks.py --flavour quadrants=/tmp/venv_q/bin/python \\
        --flavour taichi-forge=/tmp/venv_f/bin/python --repeats 3
"""
import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

PROCESS_START = time.perf_counter()
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # tests/scenes.py: the shared scenes

BED_SIZE = 10000
EMPTY_LAUNCHES = 2000


def child(threads: int, steps: int) -> dict:
    from tdem.backend.runtime import init_taichi

    init_taichi(threads=threads)
    from throughput import BEDS, bed_case

    from tdem.run.simulation import Simulation
    from tdem.backend.taichi_api import FLAVOUR, ti

    sim = Simulation(bed_case(*BEDS[BED_SIZE]), stepping="all threads" if threads > 1 else "one thread")
    sim.advance(1)
    ti.sync()
    start_s = time.perf_counter() - PROCESS_START

    @ti.kernel
    def empty():
        pass

    empty()
    ti.sync()
    begin = time.perf_counter()
    for _ in range(EMPTY_LAUNCHES):
        empty()
    ti.sync()
    launch_us = 1e6 * (time.perf_counter() - begin) / EMPTY_LAUNCHES
    sim.advance(100)  # the kernels of the way of stepping, compiled or loaded
    ti.sync()
    begin = time.perf_counter()
    sim.advance(steps)
    ti.sync()
    seconds = time.perf_counter() - begin
    positions = sim.particles(["position"])["position"]
    return {"flavour": FLAVOUR, "version": ".".join(map(str, ti.__version__)), "start_s": start_s,
            "launch_us": launch_us, "ns_per_particle_step": 1e9 * seconds / (steps * sim.n_particles),
            "positions_sha1": hashlib.sha1(positions.tobytes()).hexdigest()}


def run_child(flavour: str, python: str, threads: int, steps: int) -> dict:
    env = {**os.environ, "TDEM_TAICHI": flavour}
    output = subprocess.run([python, __file__, "--child", str(threads), str(steps)], env=env,
                            capture_output=True, text=True, check=True).stdout
    return json.loads(output.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--flavour", action="append", default=[], metavar="NAME=PYTHON",
                        help="a flavour and the Python it is installed in (taichi with this Python is always measured)")
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(int(args.child[0]), int(args.child[1]))))
        return
    flavours = {"taichi": sys.executable}
    for text in args.flavour:
        name, _, python = text.partition("=")
        flavours[name] = python
    for name, python in flavours.items():  # fill each flavour's kernel cache, unmeasured
        run_child(name, python, 1, 10)
        run_child(name, python, 2, 10)
    results = {(name, threads): [] for name in flavours for threads in (1, 2)}
    for _ in range(args.repeats):
        for name, python in flavours.items():
            for threads in (1, 2):
                results[name, threads].append(run_child(name, python, threads, args.steps))
    reference = {threads: results["taichi", threads][0]["positions_sha1"] for threads in (1, 2)}
    print(f"settled {BED_SIZE} bed, {args.steps} steps; medians of {args.repeats} alternating rounds")
    print("| flavour | start-up (s) | empty launch (µs) | 1 thread (ns/p-step) | 2 threads (ns/p-step) | "
          "1 / 2 threads | positions as taichi's |")
    print("|---|---|---|---|---|---|---|")
    for name in flavours:
        one, two = results[name, 1], results[name, 2]
        median = lambda rows, key: statistics.median(row[key] for row in rows)  # noqa: E731
        same = all(row["positions_sha1"] == reference[threads] for threads in (1, 2)
                   for row in results[name, threads])
        print(f"| {name} {one[0]['version']} | {median(one + two, 'start_s'):.2f} | {median(one + two, 'launch_us'):.1f} | "
              f"{median(one, 'ns_per_particle_step'):.0f} | {median(two, 'ns_per_particle_step'):.0f} | "
              f"{median(one, 'ns_per_particle_step') / median(two, 'ns_per_particle_step'):.2f} | "
              f"{'bit for bit' if same else 'differ'} |", flush=True)


if __name__ == "__main__":
    main()
