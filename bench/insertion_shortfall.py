"""Why LIGGGHTS' small spheres settle lower than tdem's (issue 20, part 3): the insertion's
shortfall rule, measured on the quick Model A.

The thesis' large-sphere opening is crowded at its stated 350 /s: neither code can place every
sphere as it falls due. tdem's default makes the shortfall up as soon as there is room
(``[[insertion]].shortfall = "make_up"``), LIGGGHTS leaves it out and goes on at the stated rate
(``"skip"``), so its large spheres arrive later and more of them land on the small ones. This
script runs the quick Model A with each tdem rule and in LIGGGHTS 3.8 (the same deck, through
``bench/liggghts_study.py``), several seeds each, and prints each group's mean ± sd of the small
and large spheres' mean height, CN and Lacey index, with how many large spheres were in at the
nominal end of insertion (count / rate); also tdem with LIGGGHTS' tangential-history rule on
top (``history_rotation = "project"``). Runs already there are reused; ``--merge FILE`` adds the
runs of an earlier ``shortfall.json`` (made with other seeds) to each group, so a published table
gains seeds without its run folders:

    python bench/insertion_shortfall.py --seeds 1 2 3 --out runs/shortfall [--set contact.history_rotation=project]
    python bench/insertion_shortfall.py --seeds 4 5 6 --out runs/shortfall \
        --merge docs/reproduce/liggghts/shortfall/shortfall.json
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

MODEL = "A"
SKIP_BOTH_STREAMS = ['insertion[0].shortfall="skip"', 'insertion[1].shortfall="skip"']


def tdem_run(folder: Path, seed: int, overrides: list[str]) -> Path:
    if not (folder / "analysis.json").is_file():
        command = [sys.executable, "-m", "tdem.cli", "simulate", "--model", MODEL, "--quick", "--quiet",
                   "--threads", "1", "--out", str(folder), "--set", f"simulation.seed={seed}"]
        for text in overrides:
            command += ["--set", text]
        subprocess.run(command, check=True)
    return folder


def large_spheres_in_by(run_dir: Path, time_s: float) -> int:
    """Large spheres (type 0) in the scene at the snapshot nearest ``time_s`` (s)."""
    from tdem.io.run_folder import RunFile

    with RunFile(run_dir) as run:
        names = run.snapshot_names()
        times = [float(run.read(name, datasets=())["time"]) for name in names]
        nearest = names[int(np.argmin(np.abs(np.asarray(times) - time_s)))]
        return int(np.count_nonzero(run.read(nearest, datasets=("type",))["type"] == 0))


def quantities(run_dir: Path, nominal_end_s: float) -> dict:
    from tdem.io.run_folder import read_json

    analysis = read_json(run_dir / "analysis.json")
    height, cn = analysis["mean_vertical_position_m"], analysis["coordination"]
    return {"mean height small (mm)": 1e3 * height["small"], "mean height large (mm)": 1e3 * height["large"],
            "CN all": cn["all"], "CN large": cn["large"], "CN small": cn["small"],
            "Lacey index (small)": analysis["segregation"]["lacey"]["index"],
            f"large spheres in at {nominal_end_s:g} s": large_spheres_in_by(run_dir, nominal_end_s)}


def markdown(table: dict) -> str:
    """The table of ``table`` (group -> one dict of quantities per seed): each group's mean ± sd,
    marked where it differs from LIGGGHTS' beyond both codes' seed spread."""
    from liggghts_study import compared

    names = list(table["LIGGGHTS 3.8"][0])
    lines = ["| quick Model A | " + " | ".join(f"{group} ({len(runs)})" for group, runs in table.items()) + " |",
             "|---|" + "---:|" * len(table)]
    for name in names:
        theirs = [values[name] for values in table["LIGGGHTS 3.8"]]
        cells = []
        for group, runs in table.items():
            spread = compared([values[name] for values in runs], theirs)
            cell = f"{spread['tdem_mean']:.4g}" + ("" if spread["tdem_sd"] is None else f" ± {spread['tdem_sd']:.2g}")
            cells.append(cell + (" *" if group != "LIGGGHTS 3.8" and spread["real"] else ""))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "\\* differs from LIGGGHTS beyond both codes' seed spread (two standard errors of the pooled "
              "spread, tdem.analysis.compare)"]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    from liggghts_study import liggghts_run
    from tdem.case import case_path_for_model, load_case, parse_override

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--out", type=Path, default=Path("runs/shortfall"))
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="also for every run (tdem and LIGGGHTS)")
    parser.add_argument("--merge", type=Path, metavar="FILE",
                        help="an earlier shortfall.json whose runs (other seeds) join each group")
    args = parser.parse_args(argv)
    case = load_case(case_path_for_model(MODEL), quick=True)
    large = next(insertion for insertion in case.insertions if insertion.particle_type == "large")
    nominal_end_s = large.start + large.count / large.rate
    overrides = dict(parse_override(text) for text in args.set)
    groups = {"tdem make_up (shipped)": [], "tdem skip (LIGGGHTS' rule)": [],
              "tdem skip + project (LIGGGHTS' history rule too)": [], "LIGGGHTS 3.8": []}
    for seed in args.seeds:
        groups["tdem make_up (shipped)"].append(tdem_run(args.out / f"make_up-seed{seed}", seed, args.set))
        groups["tdem skip (LIGGGHTS' rule)"].append(
            tdem_run(args.out / f"skip-seed{seed}", seed, args.set + SKIP_BOTH_STREAMS))
        groups["tdem skip + project (LIGGGHTS' history rule too)"].append(
            tdem_run(args.out / f"skip_project-seed{seed}", seed,
                     args.set + SKIP_BOTH_STREAMS + ["contact.history_rotation=project"]))
        groups["LIGGGHTS 3.8"].append(liggghts_run(MODEL, seed, args.out / "liggghts", True, overrides, 1))
    earlier = json.loads(args.merge.read_text()) if args.merge else {}
    table = {group: earlier.get(group, []) + [quantities(run, nominal_end_s) for run in runs]
             for group, runs in groups.items()}
    text = markdown(table)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "shortfall.md").write_text(text)
    (args.out / "shortfall.json").write_text(json.dumps(table, indent=1))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
