"""``tdem study sweep KEY --values V1 V2 ...``: does a case key change the packing?

Every scene (a thesis model or a case file) is run at every value of KEY (any key ``--set``
takes: ``interaction[0].friction``, ``simulation.stiffness_scale``, ``insertion[1].rate`` ...)
with every seed, as the runs of one study (:mod:`tdem.study.runs`: resolved cases written before
any run starts, finished runs reused, interrupted ones resumed, on Dask or in this process), in
``OUT/<KEY>=<value>/<case name>-seed<k>``. Then (:func:`summarise`), from each run's
``analysis.json``:

- for every reported quantity (:func:`tdem.study.rows.reported_quantities`: CN all / per type /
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
  (:func:`tdem.study.stiffness.error_against_run_time`, as ``tdem study stiffness`` reports it).

``study.json`` holds all of it, ``study.md`` the tables, ``study.png`` each quantity against the
values (and ``error.png`` the error against run time for a numerical key).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tdem.analysis import compare_runs
from tdem.analysis.compare import REAL_STANDARD_ERRORS, difference_is_real, pooled_spread
from tdem.io.run_folder import read_json
from tdem.study.publish import copy_run
from tdem.study.report import write
from tdem.study.rows import collect, run_row, scene_of, seed_statistics
from tdem.study.runs import format_value, left_out_text, sweep_runs
from tdem.study.stiffness import error_against_run_time

# Numerical settings, whose values change the accuracy and the cost, not the physics asked
# about: which value is the most accurate reference for the error against run time.
NUMERICAL_KEYS = {"simulation.stiffness_scale": "largest", "simulation.rayleigh_fraction": "smallest",
                  "simulation.neighbor_skin": "first"}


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


def summarise(key: str, values: list, outcomes) -> dict:
    """The sweep's result from its runs' outcomes (:class:`tdem.study.runs.RunOutcome`; those
    not usable are listed, not counted), each scene named by :func:`scene_of`."""
    runs = [{"scene": scene_of(outcome.run_dir), "value": outcome.value, "run_dir": str(outcome.run_dir),
             **run_row(outcome.run_dir, outcome.seed)} for outcome in outcomes if outcome.usable]
    scenes = list(dict.fromkeys(run["scene"] for run in runs))
    quantities = sorted(set.intersection(*(set(run["values"]) for run in runs))) if runs else []
    cells = {}
    for scene in scenes:
        rows = [{"value": value, **seed_statistics([run for run in runs if run["scene"] == scene
                                                    and run["value"] == value], quantities)}
                for value in values]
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


def publish(key: str, out_dir: Path, target: Path) -> dict:
    """A compact copy of the sweep in ``out_dir`` in ``target``: per finished run
    ``<key>=<value>/<run folder>/`` (:func:`tdem.study.publish.copy_run`), and the summary
    rebuilt from the copies alone (as ``tdem study sweep KEY --collect --out TARGET`` rebuilds
    it); copies already there (a sweep published in parts) stay and join it."""
    _, outcomes = collect(key, out_dir)
    for outcome in outcomes:
        copy_run(outcome.run_dir, Path(target) / outcome.run_dir.parent.name / outcome.run_dir.name)
    values, published = collect(key, target)
    result = summarise(key, values, published)
    write(result, Path(target))
    return result
