"""Error against run time (``tdem study stiffness``, and a sweep of any numerical setting):
what softer particles (or a longer step, a wider skin) cost in accuracy.

:func:`stiffness_study` runs a packing scene at several ``stiffness_scale`` values (and seeds)
as a sweep and gives the deviation of every reported quantity from the stiffest run beside the
seed-to-seed spread (:func:`error_against_run_time`): a pour is chaotic, so a deviation within
the spread is no error. :func:`recommend` picks the fastest value within it;
:mod:`tdem.study.report` writes ``study.json``, ``study.md`` and ``study.png``.
"""
from __future__ import annotations

import re
from pathlib import Path

from tdem.study.rows import collect, finished_runs, read_study_run, run_row, scene_of, seed_statistics
from tdem.study.runs import sweep_runs

DEFAULT_SCALES = (1.0, 1e-1, 1e-2, 1e-3, 1e-4)
STIFFNESS_KEY = "simulation.stiffness_scale"


def runs_of_scene(out: Path, name: str, seeded_studies=(), key: str = STIFFNESS_KEY) -> list[dict]:
    """Every finished run of the scene ``name`` in a study folder ``out``, whatever its values of
    ``key`` and seeds (a study whose runs were started separately, or on other machines): the
    sweep's folders ``OUT/<key>=<value>/<name>-seed<k>`` (and an older stiffness study's
    ``OUT/<name>-s<scale>-seed<k>``); and every analysed run of the scene in each of
    ``seeded_studies`` (``tdem reproduce`` folders or their published copies), at the value
    their cases give."""
    _, outcomes = collect(key, out)
    runs = [{**run_row(outcome.run_dir, outcome.seed), "setting": outcome.value} for outcome in outcomes
            if scene_of(outcome.run_dir) == name]
    legacy = re.compile(rf"^{re.escape(name)}-s(.+)-seed(\d+)$")
    runs += [read_study_run(folder, key) for folder in sorted(Path(out).glob(f"{name}-s*-seed*"))
             if legacy.match(folder.name) and (folder / "study_wall_seconds.txt").exists()]
    for study_dir in seeded_studies:
        runs += [read_study_run(folder, key) for folder in finished_runs(study_dir, f"{name}-seed*")]
    if not runs:
        raise ValueError(f"no finished runs of {name} in {out} (folders {key}=<value>/{name}-seed<k> with "
                         "analysis.json)")
    return runs


def error_against_run_time(runs: list[dict], key: str, scene: str, reference: str = "largest",
                           values=None) -> dict:
    """Per value of ``key`` (each run's ``setting``), the mean over its seeds of each quantity,
    its deviation (relative) from the most accurate value (``reference``: "largest", "smallest"
    or "first" of ``values``) and the seed spread (relative standard deviation at that value,
    when it has several seeds); the steps, wall time and largest overlap they cost, and the
    fastest value within the spread (:func:`recommend`)."""
    settings = sorted({run["setting"] for run in runs}, reverse=reference == "largest")
    if reference == "first" and values:
        settings = [value for value in values if value in settings] + [s for s in settings if s not in values]
    names = sorted(set.intersection(*(set(run["values"]) for run in runs)))
    setting_name = key.rpartition(".")[2]
    rows = []
    for setting in settings:
        statistics = seed_statistics([run for run in runs if run["setting"] == setting], names)
        rows.append({setting_name: setting, "seeds": statistics["seeds"],
                     "wall_seconds": statistics["wall_seconds"], "steps": int(statistics["steps"]),
                     "max_overlap_ratio": statistics["max_overlap_ratio"], "mean": statistics["mean"],
                     "seed_spread": {quantity: (statistics["sd"][quantity] / abs(statistics["mean"][quantity])
                                                if statistics["sd"][quantity] is not None
                                                and statistics["mean"][quantity] else None)
                                     for quantity in names}})
    first = rows[0]["mean"]
    for row in rows:
        row["deviation"] = {quantity: (abs(row["mean"][quantity] - first[quantity]) / abs(first[quantity])
                                       if first[quantity] else None) for quantity in names}
    result = {"kind": "stiffness" if key == STIFFNESS_KEY else "setting", "key": key, "setting_name": setting_name,
              "scene": scene, "seeds": sorted({run["seed"] for run in runs}), "quantities": names, "rows": rows,
              "reference_scale": settings[0]}
    result["recommendation"] = recommend(result)
    return result


def stiffness_study(scene: tuple[str, Path], name: str, scales=DEFAULT_SCALES, seeds=(1,),
                    out: Path = Path("runs/study"), quick: bool = False, overrides: dict | None = None,
                    collect: bool = False, cluster=None, progress: bool = True, seeded_studies=(),
                    arch: str = "cpu") -> dict:
    """The sweep of ``simulation.stiffness_scale`` (:func:`tdem.study.runs.sweep_runs`) over one scene, a
    (label, case file) pair whose resolved case is named ``name``, read as error against run
    time: the deviation of each quantity from the stiffest scale beside the seed spread, over
    every finished run of the scene in ``out`` (:func:`runs_of_scene`: this call's and earlier
    ones', with those of ``seeded_studies``). ``collect``: run nothing."""
    if not collect:
        sweep_runs(STIFFNESS_KEY, [float(scale) for scale in scales], [scene], list(seeds), quick, overrides, out,
                   cluster, progress, arch)
    return error_against_run_time(runs_of_scene(out, name, seeded_studies), STIFFNESS_KEY, name)


# Tolerances of the choice of defaults (issue 9): a deviation within the seed spread is no
# error; beyond it, packing densities may deviate by 1 % and coordination numbers by 3 %.
TOLERANCES = {"packing density": 0.01, "local packing density": 0.01, "CN": 0.03}


def tolerance(quantity: str) -> float:
    """The fixed tolerance of a quantity (0 where only the seed spread counts)."""
    head = quantity.split(".")[0]
    return TOLERANCES.get(head, 0.0)


def recommend(study: dict) -> dict:
    """The fastest scale whose every quantity deviates from the reference by no more than the
    seed spread (the larger of its own and the reference's) or the quantity's tolerance; with the
    quantities that decided it. A quantity with no spread (one seed) and no tolerance is not
    judged, and says so."""
    rows = study["rows"]
    reference = rows[0]
    setting = study.get("setting_name", "stiffness_scale")
    verdicts = []
    for row in rows:
        failing, unjudged = [], []
        for quantity in study["quantities"]:
            deviation = row["deviation"][quantity]
            spreads = [value for value in (row["seed_spread"][quantity], reference["seed_spread"][quantity])
                       if value is not None]
            allowed = max(spreads + [tolerance(quantity)])
            if deviation is None:
                continue
            if not spreads and not tolerance(quantity):
                unjudged.append(quantity)
            elif deviation > allowed:
                failing.append(quantity)
        verdicts.append({setting: row[setting], "wall_seconds": row["wall_seconds"],
                         "steps": row.get("steps"), "within": not failing, "beyond": failing,
                         "not_judged": unjudged})
    acceptable = [verdict for verdict in verdicts if verdict["within"]]
    # the cost: wall time where every row has one, else the steps (a scene's cost per step does
    # not depend on its stiffness)
    cost = "wall_seconds" if all(row["wall_seconds"] is not None for row in rows) else "steps"
    fastest = min(acceptable, key=lambda verdict: verdict[cost])
    return {setting: fastest[setting], "setting_name": setting, "cost": cost, "verdicts": verdicts}
