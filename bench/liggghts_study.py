"""The thesis' scenes in LIGGGHTS 3.8 beside tdem's study (issue 20, part 3): the same case
exported, run to a settled bed with several insertion seeds, imported and analysed by the same
code, and each reported quantity compared — a difference counts as real only beyond both codes'
seed spread (tdem.analysis.compare's rule: the means differ by more than two standard errors of
the pooled spread).

    python bench/liggghts_study.py --models A F --seeds 1 2 --tdem runs/study --out runs/liggghts_study
    python bench/liggghts_study.py --models A --seeds 1 2 --quick --set simulation.duration=0.3 ...  # smoke

For each model and seed, in ``OUT/model_X-seedK/``: ``deck/`` (``tdem export liggghts`` of the
case with ``simulation.seed = K``), LIGGGHTS run there (skipped when ``deck/post/final.dump``
exists: the script resumes a study by skipping what is done), ``run/`` (``tdem import liggghts``)
and its ``analysis.json``. tdem's side is the study folder given with ``--tdem`` (``tdem
reproduce --out``: ``model_X-seedK/analysis.json``, the same settings). Writes ``OUT/side_by_side.md``
and ``.json`` (tdem's side: every seed of the same case in ``--tdem``); ``--ranks N`` runs
LIGGGHTS under ``mpirun -np N``; ``--publish DIR`` keeps a compact copy (docs/reproduce/liggghts);
``--liggghts-published DIR`` reads the runs a compact copy has and runs only the others, so a
published comparison gains a seed without its run folders:

    python bench/liggghts_study.py --models A F --seeds 1 2 --tdem docs/reproduce --out runs/liggghts_study \
        --set simulation.stiffness_scale=1e-3 --liggghts-published docs/reproduce/liggghts --publish docs/reproduce/liggghts
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def liggghts_run(model: str, seed: int, out: Path, quick: bool, overrides: dict, ranks: int,
                 run_liggghts: bool = True) -> Path | None:
    """Export, run (unless done) and import one model and seed; returns the imported run folder,
    or None when LIGGGHTS has not settled this bed and ``run_liggghts`` is false."""
    from tdem.analysis import analyze_run
    from tdem.case import case_path_for_model, load_case
    from tdem.io.liggghts_export import DECK_NAME, write_deck
    from tdem.io.liggghts_import import import_liggghts

    case = load_case(case_path_for_model(model), overrides={**overrides, "simulation.seed": seed}, quick=quick)
    folder = out / f"{case.name}-seed{seed}"
    deck = folder / "deck"
    if not (deck / "post" / "final.dump").is_file():
        if not run_liggghts:
            return None
        write_deck(case, deck)
        launcher = (["mpirun", "--allow-run-as-root", "-np", str(ranks)] if ranks > 1 else []) + [
            shutil.which("liggghts") or "liggghts", "-in", DECK_NAME, "-log", "log.liggghts"]
        start = time.perf_counter()
        with open(deck / "screen.txt", "w") as screen:  # LIGGGHTS 3.8 crashes with -screen none and an STL
            done = subprocess.run(launcher, cwd=deck, stdout=screen, stderr=subprocess.STDOUT)
        if done.returncode:
            raise RuntimeError(f"LIGGGHTS failed on {deck}: {(deck / 'screen.txt').read_text()[-1500:]}")
        (folder / "liggghts_wall_seconds.txt").write_text(f"{time.perf_counter() - start}\n")
    run = folder / "run"
    if not (run / "analysis.json").is_file():
        if run.exists():
            shutil.rmtree(run)
        import_liggghts([deck / "post" / "*.dump"], case, run)
        analyze_run(run)
    return run


def published_run(published: Path, model: str, seed: int, quick: bool, overrides: dict) -> Path | None:
    """The folder of a published LIGGGHTS run of this model and seed (its analysis.json), or None."""
    from tdem.case import case_path_for_model, load_case

    case = load_case(case_path_for_model(model), overrides={**overrides, "simulation.seed": seed}, quick=quick)
    folder = published / f"{case.name}-seed{seed}"
    return folder if (folder / "analysis.json").is_file() else None


def quantities(analysis: dict) -> dict:
    """What is compared: the quantities every study reports (with the small spheres' Lacey index)."""
    from tdem.study.rows import reported_quantities

    return reported_quantities(analysis)


def compared(ours: list, theirs: list) -> dict:
    """One quantity over the seeds of each code: the values, each code's mean and sd (None with one
    seed) and whether they differ beyond both codes' seed spread (None: undetermined)."""
    import numpy as np

    from tdem.analysis.compare import difference_is_real, pooled_spread

    return {"tdem": ours, "liggghts": theirs, "tdem_mean": float(np.mean(ours)), "liggghts_mean": float(np.mean(theirs)),
            "tdem_sd": float(np.std(ours, ddof=1)) if len(ours) > 1 else None,
            "liggghts_sd": float(np.std(theirs, ddof=1)) if len(theirs) > 1 else None,
            "real": difference_is_real(ours, theirs, pooled_spread([ours, theirs]))}


def side_by_side(tdem_runs: dict, liggghts_runs: dict) -> dict:
    """Per model and quantity: each code's values, mean and sd, and whether they differ."""
    from tdem.io.run_folder import read_json

    table = {}
    for model in liggghts_runs:
        ours = [quantities(read_json(run / "analysis.json")) for run in tdem_runs.get(model, [])]
        theirs = [quantities(read_json(run / "analysis.json")) for run in liggghts_runs[model]]
        names = sorted(set.intersection(*(set(values) for values in ours + theirs))) if ours else []
        table[model] = {name: compared([values[name] for values in ours], [values[name] for values in theirs])
                        for name in names}
    return table


def markdown(table: dict) -> str:
    def number(value):
        return "–" if value is None else f"{value:.4g}"

    lines = ["# tdem beside LIGGGHTS 3.8 on the thesis' scenes", "",
             "Means ± sd over the seeds; 'differs' only beyond both codes' seed spread (two standard errors "
             "of the pooled spread); 'undetermined' with one seed per code.", ""]
    for model, rows in table.items():
        lines += [f"## Model {model}", "", "| quantity | tdem | LIGGGHTS | verdict |", "|---|---:|---:|---|"]
        for name, row in rows.items():
            verdict = {True: "differs", False: "same within the spread", None: "undetermined"}[row["real"]]
            lines.append(f"| {name} | {number(row['tdem_mean'])} ± {number(row['tdem_sd'])} "
                         f"({len(row['tdem'])}) | {number(row['liggghts_mean'])} ± {number(row['liggghts_sd'])} "
                         f"({len(row['liggghts'])}) | {verdict} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    from tdem.case import case_path_for_model, load_case, parse_override

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", nargs="+", default=["A", "F"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--tdem", type=Path, required=True, help="tdem's study folder (tdem reproduce --out)")
    parser.add_argument("--out", type=Path, default=Path("runs/liggghts_study"))
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--ranks", type=int, default=1, help="LIGGGHTS MPI ranks")
    parser.add_argument("--liggghts-published", type=Path, metavar="DIR",
                        help="LIGGGHTS' side from a published copy (DIR/model_X-seedK/analysis.json, e.g. "
                        "docs/reproduce/liggghts) where it has the model and seed, run where it has not: "
                        "to set other tdem runs beside them, or to add a seed to a published comparison")
    parser.add_argument("--no-run", action="store_true", help="start no LIGGGHTS run: compare the beds "
                        "LIGGGHTS has settled so far (those of a study still running beside are left out)")
    parser.add_argument("--publish", type=Path, metavar="DIR", help="afterwards, a compact copy in DIR "
                        "(side_by_side.*, each LIGGGHTS run's analysis.json, deck input and final.npz)")
    args = parser.parse_args(argv)
    overrides = dict(parse_override(text) for text in args.set)
    liggghts_runs, tdem_runs, run_here = {}, {}, []
    for model in args.models:
        for seed in args.seeds:
            run = (published_run(args.liggghts_published, model, seed, args.quick, overrides)
                   if args.liggghts_published else None)
            if run is None:
                run = liggghts_run(model, seed, args.out, args.quick, overrides, args.ranks, not args.no_run)
                if run is not None:
                    run_here.append(run)
            if run is None:
                print(f"model {model}, seed {seed}: no settled LIGGGHTS bed yet (--no-run): left out", flush=True)
                continue
            liggghts_runs.setdefault(model, []).append(run)
            print(f"model {model}, seed {seed}: LIGGGHTS bed analysed in {run}", flush=True)
        if model not in liggghts_runs:
            continue
        # tdem's side: every seed of the same case in its study (the same folder names as reproduce's)
        case_name = load_case(case_path_for_model(model), overrides=overrides, quick=args.quick).name
        tdem_runs[model] = sorted(run.parent for run in args.tdem.glob(f"{case_name}-seed*/analysis.json"))
        if not tdem_runs[model]:
            print(f"  no tdem run {args.tdem}/{case_name}-seed* (run tdem reproduce with the same settings)", flush=True)
    table = side_by_side(tdem_runs, liggghts_runs)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "side_by_side.json").write_text(json.dumps(table, indent=1))
    text = markdown(table)
    (args.out / "side_by_side.md").write_text(text)
    print(text)
    if args.publish:
        publish(args.out, args.publish, run_here)
    return 0


def publish(out: Path, target: Path, runs: list[Path]) -> None:
    """A compact copy in ``target``: side_by_side.md/.json, and per LIGGGHTS run folder of
    ``out`` run here (``runs``; those read from a published copy are there already) its analysis, the
    deck's input and the settled bed (``final.npz``), as ``tdem reproduce --publish`` keeps
    tdem's runs."""
    from tdem.io.run_folder import write_compact_final

    target.mkdir(parents=True, exist_ok=True)
    for name in ("side_by_side.md", "side_by_side.json"):
        shutil.copy2(out / name, target / name)
    for run in runs:
        copy = target / run.parent.name
        copy.mkdir(parents=True, exist_ok=True)
        for source, name in ((run / "analysis.json", "analysis.json"), (run.parent / "deck" / "in.tdem", "in.tdem"),
                             (run.parent / "liggghts_wall_seconds.txt", "liggghts_wall_seconds.txt")):
            if source.is_file():
                shutil.copy2(source, copy / name)
        write_compact_final(run, copy / "final.npz")


if __name__ == "__main__":
    sys.exit(main())
