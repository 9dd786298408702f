"""What the speed-up knobs cost in accuracy: one scene run to a settled bed at several
``stiffness_scale`` (and ``rayleigh_fraction``) values, each in its own process, with the wall
time and the bed statistics side by side.

    python bench/speedup_knobs.py --model F --quick --scales 2e-4 1e-3 5e-3
    python bench/speedup_knobs.py --model zhang2001 --quick --scales 0.01 0.1 1

Prints a Markdown table: time step, steps, wall time, settled time, final maximum overlap,
mean CN (all and per type), global packing density, bed surface and the mean height of each
type. Differences smaller than the seed-to-seed spread of the scene are noise (a pour is
chaotic); run ``--seeds 1 2 3`` to see that spread.
"""
import argparse
import itertools
import json
import subprocess
import sys
import time
from pathlib import Path

import h5py

TDEM = [sys.executable, "-c", "import sys; from tdem.cli import main; sys.exit(main())"]


def run(model, quick, scale, fraction, seed, out, threads):
    command = TDEM + ["simulate", "--model", model, "--out", str(out), "--quiet",
                      "--set", f"simulation.stiffness_scale={scale}",
                      "--set", f"simulation.rayleigh_fraction={fraction}",
                      "--set", f"simulation.seed={seed}"]
    if quick:
        command.append("--quick")
    if threads:
        command += ["--threads", str(threads)]
    timing = out / "wall_seconds.txt"
    if not timing.exists():  # a finished configuration is not run again
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True, text=True)
        timing.write_text(f"{time.perf_counter() - start}\n")
    wall = float(timing.read_text())
    analysis = json.loads((out / "analysis.json").read_text())
    last = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()
            if line.startswith('{"time"')][-1]
    with h5py.File(out / "run.h5", "r") as h5:
        final = dict(h5["final"].attrs)
    return {"scale": scale, "fraction": fraction, "seed": seed, "wall_s": wall,
            "dt": float(final["time"]) / max(int(final["step"]), 1),
            "steps": int(final["step"]), "t_end": float(final["time"]), "status": final["status"],
            "removed": int(final["removed"]), "max_overlap": last["max_overlap_ratio"],
            "cn": analysis["coordination"], "phi": analysis["packing_density"]["global"],
            "surface": analysis["bed_surface_m"], "mean_z": analysis["mean_vertical_position_m"]}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", default="F")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--scales", type=float, nargs="+", default=[2e-4, 1e-3])
    parser.add_argument("--fractions", type=float, nargs="+", default=[0.2])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--out", default="runs/speedup_knobs")
    args = parser.parse_args()

    rows = []
    for scale, fraction, seed in itertools.product(args.scales, args.fractions, args.seeds):
        out = Path(args.out) / f"{args.model}{'_quick' if args.quick else ''}-s{scale:g}-f{fraction:g}-seed{seed}"
        rows.append(run(args.model, args.quick, scale, fraction, seed, out, args.threads))
        print(f"done: {out} ({rows[-1]['wall_s']:.0f} s)", file=sys.stderr)
    types = [name for name in rows[0]["mean_z"] if name != "all"]
    header = (["stiffness_scale", "dt/T_R", "seed", "dt (s)", "steps", "wall (s)", "end (s)", "removed",
               "max overlap / d", "CN all"] + [f"CN {name}" for name in types]
              + ["φ global", "bed surface (m)"] + [f"mean z {name} (m)" for name in types])
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    number = lambda value, digits: "—" if value is None else f"{value:.{digits}f}"  # noqa: E731
    for row in rows:
        cells = ([f"{row['scale']:g}", f"{row['fraction']:g}", str(row["seed"]), f"{row['dt']:.3g}",
                  str(row["steps"]), f"{row['wall_s']:.0f}", f"{row['t_end']:.2f} ({row['status']})",
                  str(row["removed"]), f"{100 * row['max_overlap']:.2f} %", number(row["cn"]["all"], 3)]
                 + [number(row["cn"][name], 3) for name in types]
                 + [number(row["phi"], 4), number(row["surface"], 4)]
                 + [number(row["mean_z"][name], 4) for name in types])
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
