"""One thread, every thread, and the default's choice between them, on the same work (a
benchmark, not a test): the way of stepping (:mod:`tdem.run.stepping_path`) should never be slower
than the better of the two forced ones.

Scenes (each run is its own process, since Taichi starts once per process; the three ways
alternate, ``--repeats`` rounds, medians):
- ``pour``: Model F from a snapshot of a real run (``--from RUN --snapshot K``), ``--steps``
  steps with its insertion going on;
- ``bed``: the settled 10k fcc bed of bench/throughput.py, ``--steps`` steps;
- ``quick``: the whole quick Model F pour (``tdem simulate --model F --quick --no-analysis``),
  its stepping wall time (the run's own, set-up excluded).

    python bench/threads.py --scenes bed pour --from runs/model_F-... --snapshot 39 --repeats 3
    python bench/threads.py --scenes quick --repeats 3

On a machine it does not own (issue 40's cases): ``--cpus 0`` runs each process under
``taskset -c 0`` (one CPU of affinity, as a SLURM task or a container may get), ``--at-once 2``
runs two processes of each way at the same time (a second study run on the cores), and
``--bed-size 2000`` takes the 2 000-sphere bed:

    python bench/threads.py --scenes bed --bed-size 2000 --steps 20000 --cpus 0 --repeats 5
    python bench/threads.py --scenes bed --bed-size 2000 --steps 20000 --at-once 2 --repeats 5

Prints seconds per way and the ratios: one thread / every thread (the second thread's gain)
and default / the better forced way (≤ 1.05: the default choice holds).
"""
import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # tests/scenes.py: the shared scenes

WAYS = {"1 thread": 1, "2 threads": 2, "default": None}
BED_SIZE = 10000


def _stepping_seconds(sim, steps: int) -> float:
    start = time.perf_counter()
    sim.advance(steps)
    from tdem.backend.taichi_api import ti

    ti.sync()
    return time.perf_counter() - start


def measure(scene: str, threads: int | None, steps: int, run_dir: str | None, snapshot: str | None,
            bed_size: int = BED_SIZE) -> dict:
    from tdem.backend.runtime import init_taichi

    init_taichi(threads=threads)
    from tdem.run.simulation import Simulation, read_snapshot

    if scene == "pour":
        from tdem.case import case_path_for_model, load_case

        sim = Simulation(load_case(Path(run_dir) / "case.toml" if run_dir else case_path_for_model("F")))
        sim.restore(read_snapshot(run_dir, snapshot))
    else:
        from throughput import BEDS, bed_case

        sim = Simulation(bed_case(*BEDS[bed_size]))
    # compile (or load) the kernels of both ways outside the timing, as a run's first steps do
    sim.advance(100)
    particles = sim.n_particles
    seconds = _stepping_seconds(sim, steps)
    return {"seconds": seconds, "particles": particles, "ns_per_particle_step": 1e9 * seconds / (steps * particles),
            "trials": sim.stepping.history}


def quick_pour(threads: int | None) -> dict:
    """The quick Model F's whole run in a process of its own: the run's stepping wall time."""
    import shutil
    import tempfile

    out = Path(tempfile.gettempdir()) / "tdem-bench-threads-quick"
    shutil.rmtree(out, ignore_errors=True)  # a run folder of an earlier round
    command = [sys.executable, "-m", "tdem.cli", "simulate", "--model", "F", "--quick", "--no-analysis", "--quiet",
               "--set", "output.snapshot_interval=0", "--out", str(out)]
    if threads:
        command += ["--threads", str(threads)]
    subprocess.run(command, check=True, capture_output=True, text=True)
    records = [json.loads(line) for line in open(out / "log.jsonl") if '"time"' in line]
    first = records[0]
    return {"seconds": records[-1]["wall_seconds"] - first["wall_seconds"], "particles": records[-1]["particles"],
            "simulated_s": records[-1]["time"]}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", nargs="+", default=["bed", "pour", "quick"], choices=["bed", "pour", "quick"])
    parser.add_argument("--from", dest="run_dir", help="the run folder whose snapshot the pour starts from")
    parser.add_argument("--snapshot", default="final")
    parser.add_argument("--steps", type=int, default=20000, help="steps of the pour and the bed")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--bed-size", type=int, default=BED_SIZE, help="spheres of the bed scene (2000, 5000, 10000)")
    parser.add_argument("--cpus", help="run every process under taskset -c CPUS (e.g. 0: one CPU)")
    parser.add_argument("--at-once", type=int, default=1, help="processes of each way running at the same time")
    parser.add_argument("--child", nargs=6, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        scene, threads, steps, run_dir, snapshot, bed_size = args.child
        threads = None if threads == "default" else int(threads)
        result = (quick_pour(threads) if scene == "quick"
                  else measure(scene, threads, int(steps), run_dir, snapshot, int(bed_size)))
        print(json.dumps(result))
        return
    if "pour" in args.scenes and not args.run_dir:
        parser.error("the pour scene needs --from RUN (a Model F run folder) and --snapshot")
    for scene in args.scenes:
        seconds = {way: [] for way in WAYS}
        default_choices = []  # the default's trials' choices, each process
        particles = None
        for _ in range(args.repeats):
            for way, threads in WAYS.items():
                command = [sys.executable, __file__, "--child", scene, str(threads or "default"), str(args.steps),
                           str(args.run_dir), str(args.snapshot), str(args.bed_size)]
                if args.cpus:
                    command = ["taskset", "-c", args.cpus] + command
                children = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                            for _ in range(args.at_once)]
                for child in children:
                    output, errors = child.communicate()
                    if child.returncode:
                        raise SystemExit(f"{way}: {errors}")
                    result = json.loads(output.strip().splitlines()[-1])
                    seconds[way].append(result["seconds"])  # each process's own stepping time
                    if way == "default":
                        default_choices.append("/".join(
                            trial["chosen"] + (" (shared CPUs)" if trial.get("shared_cpus") or trial.get("reason")
                                               else "") for trial in result.get("trials", [])) or "no trial")
                    particles = result["particles"]
        median = {way: statistics.median(values) for way, values in seconds.items()}
        best_forced = min(median["1 thread"], median["2 threads"])
        print(f"{scene}: {particles} particles; median s of {args.repeats} alternating rounds: "
              + ", ".join(f"{way} {median[way]:.2f} ({', '.join(f'{v:.2f}' for v in seconds[way])})" for way in WAYS))
        print(f"  one thread / two: {median['1 thread'] / median['2 threads']:.2f}x;  "
              f"default / the better forced: {median['default'] / best_forced:.3f}", flush=True)
        if default_choices:
            print("  the default's choices: " + "; ".join(default_choices), flush=True)


if __name__ == "__main__":
    main()
