"""``tdem study sweep KEY --values V1 V2 ...``: does a case key change the packing?

Every scene (a thesis model or a case file) is run at every value of KEY (any key ``--set``
takes: ``interaction[0].friction``, ``simulation.stiffness_scale``, ``insertion[1].rate`` ...)
with every seed, as the runs of one study (:mod:`tdem.study_runs`: resolved cases written before
any run starts, finished runs reused, interrupted ones resumed, on Dask or in this process), in
``OUT/<KEY>=<value>/<case name>-seed<k>``. Then (:func:`summarise`), from each run's
``analysis.json``:

- for every reported quantity (:func:`tdem.study.reported_quantities`: CN all / per type /
  partial, packing density global and local, mean height per type, Lacey index, RDF first peaks)
  and every (scene, value): the mean ± standard deviation over the seeds, and the change from
  the first value with the verdict of ``tdem compare``'s rule
  (:func:`tdem.analysis.compare.difference_is_real`: a change only beyond
  ``REAL_STANDARD_ERRORS`` standard errors of the seed spread);
- with several thesis scenes: at every value, the thesis comparison of those scenes
  (``compare.md`` in the value's folder) and each conclusion's scene-to-scene difference and
  verdict, and whether the verdict holds along the values;
- where KEY is a numerical setting (:data:`NUMERICAL_KEYS`): the error against run time of every
  quantity, each value's deviation from the most accurate value beside the seed spread
  (:func:`tdem.study.error_against_run_time`, as ``tdem study stiffness`` reports it).

``study.json`` holds all of it, ``study.md`` the tables, ``study.png`` each quantity against the
values (and ``error.png`` the error against run time for a numerical key).
"""
from __future__ import annotations

import glob
import json
import math
from pathlib import Path

import numpy as np

from .study_runs import Job, RunOutcome, format_value, left_out_text, resolve_cases, run_jobs

# Numerical settings, whose values change the accuracy and the cost, not the physics asked
# about: which value is the most accurate reference for the error against run time.
NUMERICAL_KEYS = {"simulation.stiffness_scale": "largest", "simulation.rayleigh_fraction": "smallest",
                  "simulation.neighbor_skin": "first"}
# The quantities drawn in study.png (the reported ones that are there), one panel each.
PLOTTED = ("CN.all", "CN.large", "CN.small", "CN.large-small", "packing density.global",
           "mean height.small", "Lacey index (small)", "local packing density.large")


def scene_jobs(key: str | None, values: list, scenes: list[tuple[str, Path]], seeds: list[int]) -> list[Job]:
    """Scenes × values × seeds, the cheapest-first order of the values kept as given."""
    return [Job(label, path, seed, key, value) for value in values for label, path in scenes for seed in seeds]


def sweep(key: str, values: list, scenes: list[tuple[str, Path]], seeds: list[int], quick: bool = False,
          overrides: dict | None = None, out_dir: str | Path = "runs/sweep", cluster=None, progress: bool = True,
          arch: str = "cpu") -> dict:
    """Run (or reuse, or resume) every scene at every value of ``key`` with every seed under
    ``out_dir``, then :func:`summarise` them; ``scenes`` are (label, case file) pairs, ``values``
    as ``--set`` reads them. Writes study.json, study.md and the plots into ``out_dir`` and the
    thesis comparison of each value's runs into its folder; returns the summary."""
    outcomes = sweep_runs(key, values, scenes, seeds, quick, overrides, out_dir, cluster, progress, arch)
    result = summarise(key, values, outcomes)
    write(result, Path(out_dir))
    return result


def sweep_runs(key: str, values: list, scenes: list[tuple[str, Path]], seeds: list[int], quick: bool = False,
               overrides: dict | None = None, out_dir: str | Path = "runs/sweep", cluster=None,
               progress: bool = True, arch: str = "cpu") -> list:
    """The runs of :func:`sweep` alone, without its summary: their outcomes."""
    jobs = scene_jobs(key, values, scenes, seeds)
    return run_jobs(jobs, resolve_cases(jobs, quick, dict(overrides or {}), Path(out_dir)), cluster, progress, arch)


def scene_of(run_dir: Path) -> str:
    """A run's scene as a sweep names it: its case's name (``model_F_quick``), its folder's name
    without the seed."""
    return Path(run_dir).name.rsplit("-seed", 1)[0]


def collect(key: str, out_dir: Path) -> tuple[list, list]:
    """The values of ``key`` and the outcomes ("skipped") of every finished, analysed run in a
    sweep's folder ``out_dir`` (``<key>=<value>/<case>-seed<k>/``): a sweep's own runs, or the
    compact copies :func:`publish` keeps. Values in their order of size where they are numbers."""
    from .case import parse_override
    from .study_runs import run_state

    outcomes, values = [], []
    for folder in sorted(Path(out_dir).glob(f"{glob.escape(key)}=*")):
        value = parse_override(f"{key}={folder.name.partition('=')[2]}")[1]
        for run in sorted(folder.glob("*-seed*")):
            finished = (run / "final.npz").is_file() or run_state(run) == "finished"
            if (run / "analysis.json").is_file() and finished:
                seed = int(run.name.rsplit("-seed", 1)[1])
                outcomes.append(RunOutcome(scene_of(run), seed, run, "skipped", "", value))
                if value not in values:
                    values.append(value)
    if all(isinstance(value, (int, float)) and not isinstance(value, bool) for value in values):
        values.sort()
    return values, outcomes


def summarise(key: str, values: list, outcomes) -> dict:
    """The sweep's result from its runs' outcomes (:class:`tdem.study_runs.RunOutcome`; those
    not usable are listed, not counted), each scene named by :func:`scene_of`."""
    from .analysis.compare import REAL_STANDARD_ERRORS, difference_is_real, pooled_spread
    from .study import max_of_known, mean_of_known, run_row

    runs = [{"scene": scene_of(outcome.run_dir), "value": outcome.value, "run_dir": str(outcome.run_dir),
             **run_row(outcome.run_dir, outcome.seed)} for outcome in outcomes if outcome.usable]
    scenes = list(dict.fromkeys(run["scene"] for run in runs))
    quantities = sorted(set.intersection(*(set(run["values"]) for run in runs))) if runs else []
    cells = {}
    for scene in scenes:
        mine = [[run for run in runs if run["scene"] == scene and run["value"] == value] for value in values]
        rows = []
        for value, at_value in zip(values, mine):
            samples = {q: [run["values"][q] for run in at_value] for q in quantities}
            rows.append({"value": value, "seeds": [run["seed"] for run in at_value],
                         "wall_seconds": mean_of_known(run["wall_seconds"] for run in at_value),
                         "steps": mean_of_known(run["steps"] for run in at_value),
                         "max_overlap_ratio": max_of_known(run["max_overlap_ratio"] for run in at_value),
                         "mean": {q: mean_of_known(s) for q, s in samples.items()},
                         "sd": {q: (float(np.std(s, ddof=1)) if len(s) > 1 else None) for q, s in samples.items()},
                         "samples": samples})
        for quantity in quantities:
            spread = pooled_spread([row["samples"][quantity] for row in rows if row["samples"][quantity]])
            first = rows[0]["samples"][quantity]
            for row in rows:
                values_here = row["samples"][quantity]
                change = (float(np.mean(values_here) - np.mean(first)) if values_here and first else None)
                real = difference_is_real(values_here, first, spread)
                row.setdefault("change", {})[quantity] = {
                    "change": change, "spread": spread, "real": real,
                    "verdict": _change_verdict(real, row is rows[0])}
        cells[scene] = rows
    result = {"kind": "sweep", "key": key, "values": list(values), "scenes": scenes,
              "seeds": sorted({run["seed"] for run in runs}), "quantities": quantities, "cells": cells,
              "rule": {"real_standard_errors": REAL_STANDARD_ERRORS}, "runs": runs,
              "left_out": [{"scene": o.model, "value": o.value, "seed": o.seed, "action": o.action,
                            "message": o.message} for o in outcomes if not o.usable],
              "left_out_markdown": left_out_text(list(outcomes), key)}
    result["conclusions"] = conclusions_along_values(values, runs) if len(scenes) > 1 else []
    for run in runs:  # where the run folders are is the caller's: the summary holds their names
        run["run_dir"] = str(Path(run["run_dir"]).relative_to(Path(run["run_dir"]).parents[1]))
    if key in NUMERICAL_KEYS:
        from .study import error_against_run_time

        result["error_against_run_time"] = {
            scene: error_against_run_time([{**run, "setting": run["value"]} for run in runs if run["scene"] == scene],
                                          key, scene, NUMERICAL_KEYS[key], values)
            for scene in scenes if any(run["scene"] == scene for run in runs)}
    return result


def _change_verdict(real: bool | None, is_first: bool) -> str:
    if is_first:
        return "reference"
    if real is None:
        return "undetermined: no spread (one seed)"
    return "changes" if real else "no change beyond the spread"


def conclusions_along_values(values: list, runs: list[dict]) -> list[dict]:
    """Each thesis conclusion (and open question) at every value, from the thesis comparison of
    that value's runs (``compare.json`` written beside them): its verdict, its scene-to-scene
    difference (the change over the complexity range, ± its standard error) and whether the
    verdict is the same at every value."""
    from .analysis import compare_runs
    from .io.run_folder import read_json

    by_value, spans = {}, {}  # per value: its conclusions, and the complexity range (mm) of its scenes
    for value in values:
        run_dirs = [Path(run["run_dir"]) for run in runs if run["value"] == value]
        if not run_dirs:
            continue
        folder = run_dirs[0].parent
        compare_runs(run_dirs, out_dir=folder)
        comparison = read_json(folder / "compare.json")
        complexities = [group["complexity_mm"] for group in comparison["groups"]
                        if group["thesis_model"] is not None and group["complexity_mm"] is not None]
        spans[format_value(value)] = max(complexities) - min(complexities) if complexities else None
        by_value[format_value(value)] = comparison["conclusions"] + [
            {**question, "number": "open", "claim": "changes"} for question in comparison["open_questions"]]
    if not by_value:
        return []
    first = next(iter(by_value.values()))
    out = []
    for index, conclusion in enumerate(first):
        at_values = []
        for text, entries in by_value.items():
            entry = entries[index]
            ours = entry["ours"]
            at_values.append({"value": text, "verdict": entry["verdict"], **_difference(ours, spans[text])})
        verdicts = {item["verdict"] for item in at_values}
        out.append({"number": conclusion["number"], "wording": conclusion["wording"],
                    "quantity": conclusion["quantity"], "at_values": at_values,
                    "stable": len(verdicts) == 1 and len(at_values) == len(values)})
    return out


def _difference(ours: dict, span_mm: float | None) -> dict:
    """A conclusion's measure at one value: the change over the complexity range (``span_mm``)
    ± its standard error (a trend), Pearson's r and p (conclusion 10), or the runs with the split
    peak (6)."""
    if "change_over_range" in ours:
        error = ours.get("slope_standard_error")
        return {"difference": ours["change_over_range"],
                "standard_error": error * span_mm if error is not None and span_mm is not None else None}
    if "pearson_r" in ours:
        return {"pearson_r": ours["pearson_r"], "p_value": ours["p_value"]}
    return {"runs_with_split_peak": ours.get("runs_with_split_peak"), "n_runs": ours.get("n_runs")}


# What a published sweep keeps of each run folder: enough to rebuild the summary (the resolved
# case, the analysis, the log for the cost) and to look at the bed (final.npz).
PUBLISHED_FILES = ("case.toml", "analysis.json", "report.md", "log.jsonl")


def publish(key: str, out_dir: Path, target: Path) -> dict:
    """A compact copy of the sweep in ``out_dir`` in ``target``: per finished run
    ``<key>=<value>/<run folder>/`` with :data:`PUBLISHED_FILES` and ``final.npz``, and the
    summary rebuilt from the copies alone (as ``tdem study sweep KEY --collect --out TARGET``
    rebuilds it); copies already there (a sweep published in parts) stay and join it."""
    import shutil

    from .io.run_folder import write_compact_final

    _, outcomes = collect(key, out_dir)
    for outcome in outcomes:
        copy = Path(target) / outcome.run_dir.parent.name / outcome.run_dir.name
        copy.mkdir(parents=True, exist_ok=True)
        for name in PUBLISHED_FILES:
            if (outcome.run_dir / name).is_file():
                shutil.copy2(outcome.run_dir / name, copy / name)
        if (outcome.run_dir / "run.h5").is_file():
            write_compact_final(outcome.run_dir, copy / "final.npz")
    values, published = collect(key, target)
    result = summarise(key, values, published)
    write(result, Path(target))
    return result


# ----------------------------------------------------------------------------- output
def _number(value) -> str:
    return "—" if value is None else f"{value:.4g}"


def _whole(value) -> str:
    return "—" if value is None else f"{value:.0f}"


def _signed(value) -> str:
    return "—" if value is None else f"{value:+.3g}"


def markdown(result: dict) -> str:
    key, values = result["key"], result["values"]
    labels = [format_value(value) for value in values]
    lines = [f"# Sweep of {key} over {', '.join(labels)}", "",
             f"Scenes: {', '.join(result['scenes'])}; seeds {' '.join(map(str, result['seeds']))}. Each cell: the "
             "mean ± standard deviation over the seeds; beside it the change from the first value, **bold** where "
             f"it is beyond {result['rule']['real_standard_errors']:g} standard errors of the seed spread "
             "(`tdem compare`'s rule).", ""]
    for scene, rows in result["cells"].items():
        lines += [f"## {scene}", "", "| quantity | " + " | ".join(f"{key} = {label}" for label in labels) + " |",
                  "|---|" + "---|" * len(rows)]
        lines.append("| runs (steps, wall s) | " + " | ".join(
            f"{len(row['seeds'])} ({_whole(row['steps'])}, {_whole(row['wall_seconds'])})" for row in rows) + " |")
        for quantity in result["quantities"]:
            cells = []
            for row in rows:
                mean, sd = row["mean"][quantity], row["sd"][quantity]
                text = _number(mean) + (f" ± {sd:.2g}" if sd is not None else "")
                change = row["change"][quantity]
                if change["verdict"] != "reference":
                    delta = _signed(change["change"])
                    text += f" ({'**' + delta + '**' if change['real'] else delta})"
                cells.append(text)
            lines.append(f"| {quantity} | " + " | ".join(cells) + " |")
        lines.append("")
    if result["conclusions"]:
        lines += ["## The thesis' conclusions at each value", "",
                  "The verdict of each conclusion from the runs at that value (the thesis comparison in "
                  f"`{key}=<value>/compare.md`), with the scene-to-scene difference over the complexity range "
                  "± its standard error (conclusion 10: Pearson's r and p; 6: runs with the split peak).", "",
                  "| conclusion | " + " | ".join(labels) + " | the same at every value |",
                  "|---|" + "---|" * (len(labels) + 1)]
        for conclusion in result["conclusions"]:
            cells = [item["verdict"] if _measure(item) in item["verdict"] else f"{item['verdict']} ({_measure(item)})"
                     for item in conclusion["at_values"]]
            lines.append(f"| {conclusion['number']}: {conclusion['wording']} | " + " | ".join(cells)
                         + f" | {'yes' if conclusion['stable'] else '**no**'} |")
        lines.append("")
    for scene, study in result.get("error_against_run_time", {}).items():
        from .study import markdown as error_markdown

        lines += [error_markdown(study).replace("# ", "## ", 1)]
    text = "\n".join(lines)
    return text + (result["left_out_markdown"] or "")


def _measure(item: dict) -> str:
    if "difference" in item:
        error = item.get("standard_error")
        return _signed(item["difference"]) + (f" ± {error:.2g}" if error is not None else "")
    if "pearson_r" in item:
        return "—" if item["pearson_r"] is None else f"r {item['pearson_r']:+.2f}, p {item['p_value']:.2g}"
    return f"{item.get('runs_with_split_peak')} of {item.get('n_runs')} runs"


def plot(result: dict, path: Path) -> Path:
    """Each plotted quantity's mean ± sd against the values, one line per scene (a log axis
    for positive numbers that span more than a factor of ten)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [q for q in PLOTTED if q in result["quantities"]] or result["quantities"][:6]
    numeric = all(isinstance(value, (int, float)) and not isinstance(value, bool) for value in result["values"])
    x = (np.array(result["values"], dtype=float) if numeric else np.arange(len(result["values"])))
    columns = min(4, max(1, len(shown)))
    rows_of_panels = max(1, math.ceil(len(shown) / columns))
    figure, axes = plt.subplots(rows_of_panels, columns, figsize=(3.6 * columns, 3.0 * rows_of_panels), squeeze=False)
    for panel, quantity in zip(axes.flat, shown):
        for scene, rows in result["cells"].items():
            mean = np.array([np.nan if row["mean"][quantity] is None else row["mean"][quantity] for row in rows])
            sd = np.array([0.0 if row["sd"][quantity] is None else row["sd"][quantity] for row in rows])
            panel.errorbar(x, mean, yerr=sd, marker="o", capsize=3, label=scene)
        if numeric and np.all(x > 0) and x.max() / x.min() > 10:
            panel.set_xscale("log")
        if not numeric:
            panel.set_xticks(x, [format_value(value) for value in result["values"]])
        panel.set_title(quantity, fontsize=9)
        panel.grid(True, alpha=0.3)
    for panel in list(axes.flat)[len(shown):]:
        panel.axis("off")
    axes.flat[0].legend(fontsize=7)
    figure.supxlabel(result["key"])
    figure.suptitle(f"sweep of {result['key']} (mean ± sd over the seeds)", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def write(result: dict, out: Path) -> Path:
    from .analysis.analyze import _finite
    from .study import plot as error_plot

    out.mkdir(parents=True, exist_ok=True)
    (out / "study.json").write_text(json.dumps(_finite(result), indent=1, allow_nan=False, default=format_value)
                                    + "\n", encoding="utf-8")
    (out / "study.md").write_text(markdown(result), encoding="utf-8")
    plot(result, out / "study.png")
    for scene, study in result.get("error_against_run_time", {}).items():
        error_plot(study, out / f"error-{scene.replace(' ', '_')}.png")
    return out
