"""``tdem reproduce``: the thesis' binary study (chapter 4) in one command.

Every model (A–F by default) is run for every seed 1..N (or the seeds listed), one run folder
per model and seed under ``out_dir`` (``<case name>-seed<k>``, e.g. ``model_A-seed1`` or
``model_A_quick-seed1``); each run is analysed, then the runs (with the finished runs of other
seeds of these models already in ``out_dir``) are compared with the thesis (``compare.md``,
``compare.json``, ``plots/`` in ``out_dir``, see :mod:`tdem.analysis.compare`): the thesis'
Tables 2, 3, 4, 13 and 14 regenerated, with our verdict on each of its conclusions.

Run again, it picks up where it stopped: the runs are a study's (:mod:`tdem.study.runs`: a
finished run is skipped, an interrupted one resumed, an unstable or failed one reported and left
out of the comparison); it is the sweep of no key (:mod:`tdem.study.sweep`).
"""
from __future__ import annotations

import glob
from pathlib import Path

from tdem.analysis import compare_runs
from tdem.case import case_path_for_model
from tdem.study.publish import copy_run
from tdem.study.rows import finished_runs, scene_of
from tdem.study.runs import Job, left_out_text, parse_seeds, resolve_cases, run_jobs

THESIS_MODELS = "ABCDEF"
DEFAULT_OUT = Path("runs") / "reproduce"


def parse_models(text: str) -> list[str]:
    """"A-F" -> A..F; "A,C,E" or "ACE" -> those; ranges and lists mix ("A-C,F")."""
    models: list[str] = []
    for part in text.replace(" ", "").upper().split(","):
        if len(part) == 3 and part[1] == "-":
            lo, hi = part[0], part[2]
            if lo not in THESIS_MODELS or hi not in THESIS_MODELS or lo > hi:
                raise ValueError(f"--models: bad range {part!r} (models are {THESIS_MODELS[0]}-{THESIS_MODELS[-1]})")
            chosen = THESIS_MODELS[THESIS_MODELS.index(lo):THESIS_MODELS.index(hi) + 1]
        else:
            chosen = part
        for model in chosen:
            if model not in THESIS_MODELS:
                raise ValueError(f"--models: unknown model {model!r} (models are {', '.join(THESIS_MODELS)})")
            if model not in models:
                models.append(model)
    if not models:
        raise ValueError("--models: no model given")
    return models


def reproduce(models=THESIS_MODELS, seeds: int | str | list[int] = 1, quick: bool = False,
              out_dir: str | Path = DEFAULT_OUT, overrides: dict | None = None, progress: bool = True,
              cluster=None, arch: str = "cpu") -> dict:
    """Run every model for seeds 1..``seeds`` (or the seeds listed: :func:`parse_seeds`) under
    ``out_dir``, then compare them with the thesis, beside the finished runs of other seeds of
    the same models already there. ``cluster``: a :class:`tdem.study.cluster.ClusterSpec` (None or
    one local worker: the runs one after another in this process). Returns {"runs":
    [RunOutcome], "comparison": path of compare.md or None, "markdown": its text}."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    jobs = [Job(f"model {model}", case_path_for_model(model), seed) for model in models for seed in parse_seeds(seeds)]
    outcomes = run_jobs(jobs, resolve_cases(jobs, quick, dict(overrides or {}), out_dir), cluster, progress, arch)
    usable = [outcome.run_dir for outcome in outcomes if outcome.usable]
    if not usable:
        return {"runs": outcomes, "comparison": None, "markdown": ""}
    markdown = compare_runs(usable + _finished_runs_of_models(outcomes, out_dir), out_dir=out_dir)
    left_out = left_out_text(outcomes)
    if left_out:  # the summary says which runs are missing from it, and why
        markdown += left_out.replace("## Runs left out", "## Runs left out of this comparison")
        (out_dir / "compare.md").write_text(markdown, encoding="utf-8")
    return {"runs": outcomes, "comparison": out_dir / "compare.md", "markdown": markdown}


def _finished_runs_of_models(outcomes, out_dir: Path) -> list[Path]:
    """The finished, analysed runs in ``out_dir`` of the models of ``outcomes``, including those
    of seeds this call did not ask for (a study grown in parts: ``--seeds 3-3`` beside seeds 1
    and 2); this call's own runs among them are counted once by :func:`tdem.analysis.compare.group_runs`."""
    prefixes = sorted({scene_of(outcome.run_dir) for outcome in outcomes})
    return [folder for prefix in prefixes for folder in finished_runs(out_dir, f"{glob.escape(prefix)}-seed*")]


def publish(result: dict, target: str | Path) -> Path:
    """A compact copy of a study (:func:`reproduce`'s ``result``) in ``target``: per usable run
    ``<run folder name>/`` (:func:`tdem.study.publish.copy_run`), and the comparison rebuilt from
    the copies alone (``compare.md``, ``compare.json``, ``summary.md``, ``plots/``), as ``tdem
    compare TARGET/*/`` rebuilds it. Copies already in ``target`` (a study published in parts, by
    several sessions or machines) stay and join the comparison; a run of the same folder name
    replaces its copy. Runs of another configuration of a model form a group of their own there,
    and the verdicts then say "undetermined" rather than mix them."""
    target = Path(target)
    for outcome in result["runs"]:
        if outcome.usable:
            copy_run(outcome.run_dir, target / outcome.run_dir.name)
    published = finished_runs(target)  # this call's copies and earlier ones
    if published:
        compare_runs(published, out_dir=target)
    return target
