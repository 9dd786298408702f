"""How much a change of the solver moved a thesis scene's reported quantities: a new run's
``analysis.json`` against the same scene, settings and seed run before (a row of a
``tdem study stiffness`` JSON), beside the seed-to-seed spread the study measured.

    python bench/rerun_effect.py RUN_DIR --before docs/study/F_full/study.json --scale 0.001 \\
        --spread-scale 0.0002 > docs/rerun_after_seam_fix/model_F.md

Prints a Markdown table: each quantity before and after, the change in %, and the relative
standard deviation between seeds (taken at ``--spread-scale``, the stiffness with several seeds,
when the scene's own has one seed only).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tdem.io.run_folder import read_json  # noqa: E402
from tdem.study.rows import reported_quantities  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--before", type=Path, required=True, help="a tdem study stiffness JSON")
    parser.add_argument("--scale", type=float, required=True, help="its row of the run before")
    parser.add_argument("--spread-scale", type=float, help="its row with several seeds (default --scale)")
    args = parser.parse_args()
    study = json.loads(args.before.read_text())
    rows = {row["stiffness_scale"]: row for row in study["rows"]}
    before = rows[args.scale]
    spread_row = rows[args.spread_scale if args.spread_scale is not None else args.scale]
    after = reported_quantities(read_json(args.run_dir / "analysis.json"))
    print(f"| quantity | before ({args.before}, scale {args.scale:g}, seed {before['seeds']}) | after "
          f"({args.run_dir.name}) | change | seed spread (scale {spread_row['stiffness_scale']:g}, "
          f"seeds {spread_row['seeds']}) |")
    print("|---|---|---|---|---|")
    for name, old in before["mean"].items():
        new = after.get(name)
        spread = spread_row["seed_spread"].get(name)
        change = f"{100 * (new - old) / old:+.2f} %" if new is not None and old else "—"
        print(f"| {name} | {old:.4g} | {'—' if new is None else f'{new:.4g}'} | {change} | "
              + (f"{100 * spread:.2f} %" if spread is not None else "—") + " |")


if __name__ == "__main__":
    main()
