"""The runs of every study (``tdem reproduce``, ``tdem study sweep``, ``tdem study stiffness``):
which runs there are, where they live, and running each once.

A study is a list of :class:`Job` (a scene, the swept key's value, a seed). Before any run starts,
:func:`resolve_cases` reads every job's case with its overrides (a bad case or override stops the
study in one line, before a worker starts) and writes the resolved case into the job's run folder
as :data:`STUDY_CASE_NAME`; the run is made from that copy, so editing cases/ under a running
study changes nothing. :func:`run_jobs` runs them one after another in this process or as tasks on
a Dask cluster (:mod:`tdem.study.cluster`). Each run (:func:`run_one`) is idempotent: a folder whose
``/final`` says ``settled`` or ``completed`` is skipped, an interrupted one (a complete snapshot
present) is resumed bit for bit, one that went ``unstable`` is reported and left out, a folder
holding a run of another configuration is refused rather than overwritten, and a folder another
live process is running is waited for (:class:`tdem.io.run_folder.RunLock`). Any failure is that
run's outcome, never the study's end.

Run folders: ``OUT/<case name>-seed<k>`` when no key is swept (``tdem reproduce``), and
``OUT/<key>=<value>/<case name>-seed<k>`` in a sweep (:func:`value_folder`).
"""
from __future__ import annotations

import operator
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tdem.backend.runtime import ensure_taichi, init_taichi
from tdem.case import load_case, parse_case, resolved_toml, tomllib
from tdem.study.cluster import dask_client, run_all

FINISHED_STATUSES = ("settled", "completed")
UNSTABLE_STATUS = "unstable"
SEED_KEY = "simulation.seed"
# The resolved case a study hands each of its runs, written into the run folder when it starts.
STUDY_CASE_NAME = "study_case.toml"


@dataclass(frozen=True)
class Job:
    """One run of a study: the scene ``label`` (a thesis model's letter, or the case's name) read
    from ``case_path``, the swept ``key``'s ``value`` (both None when no key is swept) and the
    ``seed``."""

    label: str
    case_path: Path
    seed: int
    key: str | None = None
    value: Any = None

    @property
    def name(self) -> str:
        """How progress lines and summaries name the run."""
        swept = f", {self.key} = {format_value(self.value)}" if self.key is not None else ""
        return f"{self.label}{swept}, seed {self.seed}"


@dataclass(frozen=True)
class RunOutcome:
    """What the study did with one job: ``action`` is "ran", "resumed", "skipped", "unstable",
    "interrupted" or "failed" (then ``message`` says why). ``model`` is the job's scene label."""

    model: str
    seed: int
    run_dir: Path
    action: str
    message: str = ""
    value: Any = None

    @property
    def usable(self) -> bool:
        return self.action in ("ran", "resumed", "skipped")


SEEDS_PATTERN = re.compile(r"\d+(-\d+)?(,\d+(-\d+)?)*")


def parse_seeds(text) -> list[int]:
    """The seeds of every study's ``--seeds``: "3" -> seeds 1..3 (N runs per scene); a range or list picks seeds: "2-3" -> 2, 3;
    "4,6" -> 4, 6; "1-2,5" -> 1, 2, 5 (a study grown in parts, or shared between machines). An
    int is N; a list of ints is those seeds."""
    if isinstance(text, str):
        compact = "".join(text.split())
        if not SEEDS_PATTERN.fullmatch(compact):
            raise ValueError(f"--seeds: {text!r} is not N, a range (2-3) or a list (4,6) of seeds")
        if compact.isdigit():
            seeds = list(range(1, int(compact) + 1))
        else:
            seeds = []
            for part in compact.split(","):
                lo, _, hi = part.partition("-")
                seeds += range(int(lo), int(hi or lo) + 1)
    else:
        try:
            seeds = list(range(1, operator.index(text) + 1))
        except TypeError:
            seeds = [operator.index(seed) for seed in text]
    if not seeds or min(seeds) < 1:
        raise ValueError(f"--seeds: {text!r} names no seed of 1 or more (N runs seeds 1..N)")
    return list(dict.fromkeys(seeds))


def format_value(value) -> str:
    """A swept value as folders and tables name it: numbers in their shortest form (1e-3 and
    0.001 are one folder, ``0.001``), booleans as TOML writes them, anything else as text."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return f"{value:g}"
    return str(value)


def value_folder(out_dir: Path, key: str | None, value) -> Path:
    """The folder of a sweep's runs at one value (``OUT/<key>=<value>``), or ``out_dir`` itself
    when no key is swept."""
    if key is None:
        return Path(out_dir)
    text = format_value(value)
    if "/" in text or "\\" in text:
        raise ValueError(f"{key}: the value {text!r} cannot name a folder (it holds a path separator)")
    return Path(out_dir) / f"{key}={text}"


def run_state(run_dir: Path) -> str:
    """"new" (nothing to resume from), "finished", "unstable" or "interrupted" (resumable)."""
    from tdem.io.run_folder import RunFile

    if not (Path(run_dir) / "run.h5").is_file():
        return "new"
    try:
        with RunFile(run_dir) as run:
            status = run.final_status()
            if status in FINISHED_STATUSES:
                return "finished"
            if status == UNSTABLE_STATUS:
                return "unstable"
            resumable = bool(run.complete_groups())
    except OSError:  # a file cut off before its first flush
        return "new"
    return "interrupted" if resumable else "new"


def case_name(case_text: str) -> str:
    """The name a resolved case gives itself."""
    return tomllib.loads(case_text)["simulation"]["name"]


def resolve_cases(jobs: list[Job], quick: bool, overrides: dict, out_dir: Path) -> list[tuple[Path, str]]:
    """Every job's (value folder, resolved case text), read once before any run starts: a bad
    override or case file stops the study with its one-line :class:`tdem.case.CaseError` here.
    Each resolved case is written into its run folder as :data:`STUDY_CASE_NAME`, the copy the
    run uses."""
    resolved = []
    for job in jobs:
        swept = {job.key: job.value} if job.key is not None else {}
        case = load_case(job.case_path, overrides={**overrides, **swept, SEED_KEY: job.seed}, quick=quick)
        text = resolved_toml(case)
        folder = value_folder(out_dir, job.key, job.value)
        run_dir = folder / f"{case.name}-seed{job.seed}"
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / STUDY_CASE_NAME).write_text(text, encoding="utf-8")
        resolved.append((folder, text))
    return resolved


def _same_configuration(case, run_dir: Path) -> bool:
    """Whether the run folder's resolved case is the one this study would run (read through
    today's schema: :func:`tdem.io.packing.read_case_resolved`)."""
    from tdem.io.packing import read_case_resolved

    return read_case_resolved(run_dir) == tomllib.loads(resolved_toml(case))


def _analyse(run_dir: Path) -> None:
    """analysis.json etc. of a run, unless present and newer than its run.h5."""
    from tdem.analysis import analyze_run

    analysis = run_dir / "analysis.json"
    if not analysis.is_file() or analysis.stat().st_mtime < (run_dir / "run.h5").stat().st_mtime:
        analyze_run(run_dir)


def run_one(model: str, seed: int, out_dir: Path, case_text: str, progress: bool = True,
            value=None) -> RunOutcome:
    """Run (or skip, or resume) one scene with one seed from ``case_text`` (its resolved case as
    the study read it when it started) in ``out_dir/<case name>-seed<seed>``; analyse it. The
    run folder's lock is held meanwhile. Any failure is this run's outcome ("failed")."""
    from tdem.io.run_folder import RunLock

    run_dir = Path(out_dir) / f"{case_name(case_text)}-seed{seed}"
    try:
        case = parse_case(tomllib.loads(case_text), source=str(run_dir / STUDY_CASE_NAME))
        if run_state(run_dir) == "finished" and _same_configuration(case, run_dir):
            return _finish(model, seed, run_dir, case, "finished", progress, value)  # no lock to read it
        with RunLock(run_dir, say=lambda line: _say(progress, line)):
            return _finish(model, seed, run_dir, case, run_state(run_dir), progress, value)
    except Exception as error:  # noqa: BLE001 (one run's failure, whatever it is, is reported, not raised)
        return RunOutcome(model, seed, run_dir, "failed", f"{type(error).__name__}: {error}", value)


def _finish(model: str, seed: int, run_dir: Path, case, state: str, progress: bool, value) -> RunOutcome:
    from tdem.run.simulation import Simulation, resume

    if state != "new" and not _same_configuration(case, run_dir):
        return RunOutcome(model, seed, run_dir, "failed",
                          f"{run_dir} holds a run of another configuration (its case.toml differs); "
                          "give another --out or remove the folder", value)
    if state == "unstable":
        return RunOutcome(model, seed, run_dir, "unstable",
                          f"{run_dir} went numerically unstable; left out (lower simulation.rayleigh_fraction)",
                          value)
    action = {"finished": "skipped", "interrupted": "resumed", "new": "ran"}[state]
    _say(progress, f"{model}, seed {seed}: {action if action != 'ran' else 'running'} -> {run_dir}")
    try:
        if state == "interrupted":
            resume(run_dir, progress=progress)
        elif state == "new":
            Simulation(case).run(run_dir, progress=progress)
        _analyse(run_dir)
    except (RuntimeError, ValueError, OSError) as error:  # one failed run does not stop the study
        return RunOutcome(model, seed, run_dir, "failed", f"{type(error).__name__}: {error}", value)
    if run_state(run_dir) != "finished":  # Ctrl-C or SIGTERM ended the run cleanly: stop the study
        return RunOutcome(model, seed, run_dir, "interrupted",
                          f"{run_dir} was interrupted; run the same command again to resume it", value)
    return RunOutcome(model, seed, run_dir, action, "", value)


def run_on_worker(model: str, seed: int, out_dir: str, case_text: str, threads: int | None, arch: str,
                  value=None) -> tuple[RunOutcome, float, str, bool]:
    """:func:`run_one` as a Dask task: Taichi started in the worker's process (once, with
    ``threads``), no progress lines of its own; returns (outcome, wall seconds, a summary,
    whether it ran or resumed a run)."""
    import time

    init_taichi(arch=arch, threads=threads)
    start = time.perf_counter()
    outcome = run_one(model, seed, Path(out_dir), case_text, progress=False, value=value)
    return (outcome, time.perf_counter() - start, outcome.action + (f" ({outcome.message})" if outcome.message else ""),
            outcome.action in ("ran", "resumed"))


def run_jobs(jobs: list[Job], resolved: list[tuple[Path, str]], cluster=None, progress: bool = True,
             arch: str = "cpu") -> list[RunOutcome]:
    """Run every job from its resolved case (:func:`resolve_cases`): one after another in this
    process (``cluster`` None or one local worker; its Taichi started here unless it runs
    already; an interrupted run stops the rest), else as Dask tasks (:func:`tdem.study.cluster.run_all`). The
    runs that are not usable are named on stderr."""
    if cluster is None or cluster.in_process:
        ensure_taichi(arch=arch, threads=cluster.run_threads if cluster else None)  # the cases are read by now
        outcomes = []
        for job, (folder, text) in zip(jobs, resolved):
            outcomes.append(run_one(job.label, job.seed, folder, text, progress, job.value))
            if outcomes[-1].action == "interrupted":
                break
    else:
        say = lambda line: _say(progress, line)  # noqa: E731
        with dask_client(cluster, say) as client:
            outcomes = run_all(client, run_on_worker,
                               [(job.label, job.seed, str(folder.resolve()), text, cluster.run_threads, arch, job.value)
                                for job, (folder, text) in zip(jobs, resolved)],
                               [job.name for job in jobs], say)
    for outcome in outcomes:
        if not outcome.usable:
            _say(progress, f"{outcome.model}, seed {outcome.seed}: {outcome.action}: {outcome.message}")
    return outcomes


def scene_jobs(key: str | None, values: list, scenes: list[tuple[str, Path]], seeds: list[int]) -> list[Job]:
    """Scenes × values × seeds, the cheapest-first order of the values kept as given."""
    return [Job(label, path, seed, key, value) for value in values for label, path in scenes for seed in seeds]


def sweep_runs(key: str, values: list, scenes: list[tuple[str, Path]], seeds: list[int], quick: bool = False,
               overrides: dict | None = None, out_dir: str | Path = "runs/sweep", cluster=None,
               progress: bool = True, arch: str = "cpu") -> list[RunOutcome]:
    """Run (or reuse, or resume) every scene (``scenes``: (label, case file) pairs) at every value
    of ``key`` with every seed under ``out_dir`` (``<key>=<value>/<case name>-seed<k>``); their
    outcomes."""
    jobs = scene_jobs(key, values, scenes, seeds)
    return run_jobs(jobs, resolve_cases(jobs, quick, dict(overrides or {}), Path(out_dir)), cluster, progress, arch)


def left_out_text(outcomes: list[RunOutcome], key: str | None = None) -> str:
    """The Markdown section that names the runs a study's summary is missing, and why ("" when
    none is)."""
    left_out = [outcome for outcome in outcomes if not outcome.usable]
    if not left_out:
        return ""
    swept = (lambda outcome: f", {key} = {format_value(outcome.value)}") if key else (lambda outcome: "")
    return "\n## Runs left out\n\n" + "".join(
        f"- {outcome.model}{swept(outcome)}, seed {outcome.seed}: {outcome.action}: {outcome.message}\n"
        for outcome in left_out)


def _say(progress: bool, line: str) -> None:
    if progress:
        print(line, file=sys.stderr, flush=True)
