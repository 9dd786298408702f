"""``tdem reproduce``: the thesis' binary study (chapter 4) in one command.

Every model (A–F by default) is run for every seed 1..N (or the seeds listed), one run folder
per model and seed under ``out_dir`` (``<case name>-seed<k>``, e.g. ``model_A-seed1`` or
``model_A_quick-seed1``); each run is analysed, then the runs (with the finished runs of other
seeds of these models already in ``out_dir``) are compared with the thesis (``compare.md``,
``compare.json``, ``plots/`` in ``out_dir``, see :mod:`tdem.analysis.compare`): the thesis'
Tables 2, 3, 4, 13 and 14 regenerated, with our verdict on each of its conclusions.

Run again, it picks up where it stopped: a folder whose ``/final`` says ``settled`` or
``completed`` is skipped, an interrupted one (``/final`` missing or ``interrupted``/``failed``, a
complete snapshot present) is resumed (:func:`tdem.simulation.resume`), one that went
``unstable`` is reported and left out (running it again would repeat it). A folder holding a run of
another configuration (other overrides) is refused rather than overwritten.
"""
from __future__ import annotations

import operator
import re
import sys
from dataclasses import dataclass
from pathlib import Path

THESIS_MODELS = "ABCDEF"
DEFAULT_OUT = Path("runs") / "reproduce"
FINISHED_STATUSES = ("settled", "completed")
UNSTABLE_STATUS = "unstable"
SEED_KEY = "simulation.seed"


@dataclass(frozen=True)
class RunOutcome:
    """What ``reproduce`` did with one model and seed: action is "ran", "resumed", "skipped",
    "unstable", "interrupted" or "failed" (then ``message`` says why)."""

    model: str
    seed: int
    run_dir: Path
    action: str
    message: str = ""

    @property
    def usable(self) -> bool:
        return self.action in ("ran", "resumed", "skipped")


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


SEEDS_PATTERN = re.compile(r"\d+(-\d+)?(,\d+(-\d+)?)*")


def parse_seeds(text) -> list[int]:
    """"3" -> seeds 1..3 (N runs per model); a range or list picks seeds: "2-3" -> 2, 3;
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


def run_state(run_dir: Path) -> str:
    """"new" (nothing to resume from), "finished", "unstable" or "interrupted" (resumable)."""
    from .io.run_folder import RunFile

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


def _same_configuration(case, run_dir: Path) -> bool:
    """Whether the run folder's resolved case is the one this reproduction would run (read
    through today's schema: :func:`tdem.analysis.runfile.read_case_resolved`)."""
    from .analysis.runfile import read_case_resolved
    from .case import resolved_toml, tomllib

    return read_case_resolved(run_dir) == tomllib.loads(resolved_toml(case))


def _analyse(run_dir: Path) -> None:
    """analysis.json etc. of a run, unless present and newer than its run.h5."""
    from .analysis import analyze_run

    analysis = run_dir / "analysis.json"
    if not analysis.is_file() or analysis.stat().st_mtime < (run_dir / "run.h5").stat().st_mtime:
        analyze_run(run_dir)


def reproduce_one(model: str, seed: int, out_dir: Path, case_text: str, progress: bool = True) -> RunOutcome:
    """Run (or skip, or resume) one model with one seed from ``case_text``, its resolved case
    as the study read it when it started (:func:`study_cases`: a run does not read the working
    tree's cases/ again, so editing them under a running study changes nothing); analyse it.
    The run folder's lock is held meanwhile: a folder another live process is running is waited
    for, not run twice. Any failure is this run's outcome ("failed"), never the study's end."""
    from .case import parse_case, tomllib
    from .io.run_folder import RunLock

    run_dir = Path(out_dir) / f"{_case_name(case_text)}-seed{seed}"
    try:
        case = parse_case(tomllib.loads(case_text), source=str(run_dir / STUDY_CASE_NAME))
        if run_state(run_dir) == "finished" and _same_configuration(case, run_dir):
            return _finish(model, seed, run_dir, case, "finished", progress)  # no lock to read a finished run
        with RunLock(run_dir, say=lambda line: _say(progress, line)):
            return _finish(model, seed, run_dir, case, run_state(run_dir), progress)
    except Exception as error:  # noqa: BLE001 (one run's failure, whatever it is, is reported, not raised)
        return RunOutcome(model, seed, run_dir, "failed", f"{type(error).__name__}: {error}")


# The resolved case a study hands each of its runs, written into the run folder when it starts.
STUDY_CASE_NAME = "study_case.toml"


def _case_name(case_text: str) -> str:
    from .case import tomllib

    return tomllib.loads(case_text)["simulation"]["name"]  # a resolved case names itself


def study_cases(jobs, quick: bool, overrides: dict, out_dir: Path) -> list[str]:
    """Every run's resolved case, read once before any run starts: a bad override or case file
    stops the study with its one-line :class:`tdem.case.CaseError` before a worker starts (not in
    the middle of one); each is written into its run folder as :data:`STUDY_CASE_NAME` (the
    copy the run uses), and returned as text for the workers."""
    from .case import case_path_for_model, load_case, resolved_toml

    texts = []
    for model, seed in jobs:
        case = load_case(case_path_for_model(model), overrides={**overrides, SEED_KEY: seed}, quick=quick)
        text = resolved_toml(case)
        run_dir = Path(out_dir) / f"{case.name}-seed{seed}"
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / STUDY_CASE_NAME).write_text(text, encoding="utf-8")
        texts.append(text)
    return texts


def _finish(model: str, seed: int, run_dir: Path, case, state: str, progress: bool) -> RunOutcome:
    from .simulation import Simulation, resume

    if state != "new" and not _same_configuration(case, run_dir):
        return RunOutcome(model, seed, run_dir, "failed",
                          f"{run_dir} holds a run of another configuration (its case.toml differs); "
                          "give another --out or remove the folder")
    if state == "unstable":
        return RunOutcome(model, seed, run_dir, "unstable",
                          f"{run_dir} went numerically unstable; left out (lower simulation.rayleigh_fraction)")
    action = {"finished": "skipped", "interrupted": "resumed", "new": "ran"}[state]
    _say(progress, f"model {model}, seed {seed}: {action if action != 'ran' else 'running'} -> {run_dir}")
    try:
        if state == "interrupted":
            resume(run_dir, progress=progress)
        elif state == "new":
            Simulation(case).run(run_dir, progress=progress)
        _analyse(run_dir)
    except (RuntimeError, ValueError, OSError) as error:  # one failed run does not stop the study
        return RunOutcome(model, seed, run_dir, "failed", f"{type(error).__name__}: {error}")
    if run_state(run_dir) != "finished":  # Ctrl-C or SIGTERM ended the run cleanly: stop the study
        return RunOutcome(model, seed, run_dir, "interrupted",
                          f"{run_dir} was interrupted; run the same command again to resume it")
    return RunOutcome(model, seed, run_dir, action)


def run_on_worker(model: str, seed: int, out_dir: str, case_text: str, threads: int | None,
                  arch: str) -> tuple[RunOutcome, float, str, bool]:
    """:func:`reproduce_one` as a Dask task: Taichi started in the worker's process (once, with
    ``threads``), no progress lines of its own; returns (outcome, wall seconds, a summary,
    whether it ran or resumed a run)."""
    import time

    from .runtime import init_taichi

    init_taichi(arch=arch, threads=threads)
    start = time.perf_counter()
    outcome = reproduce_one(model, seed, Path(out_dir), case_text, progress=False)
    return (outcome, time.perf_counter() - start, outcome.action + (f" ({outcome.message})" if outcome.message else ""),
            outcome.action in ("ran", "resumed"))


def _say(progress: bool, line: str) -> None:
    if progress:
        print(line, file=sys.stderr, flush=True)


def reproduce(models=THESIS_MODELS, seeds: int | str | list[int] = 1, quick: bool = False,
              out_dir: str | Path = DEFAULT_OUT, overrides: dict | None = None, progress: bool = True,
              cluster=None, arch: str = "cpu") -> dict:
    """Run every model for seeds 1..``seeds`` (or the seeds listed: :func:`parse_seeds`) under
    ``out_dir``, then compare them with the thesis, beside the finished runs of other seeds of
    the same models already there. ``cluster``: a :class:`tdem.distribute.ClusterSpec` (None or
    one local worker: the runs one after another in this process, whose Taichi must be
    started). Returns {"runs": [RunOutcome], "comparison": path of compare.md or None, "markdown":
    its text}."""
    from .analysis import compare_runs

    seeds = parse_seeds(seeds)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    overrides = dict(overrides or {})
    jobs = [(model, seed) for model in models for seed in seeds]
    cases = study_cases(jobs, quick, overrides, out_dir)
    if cluster is None or cluster.in_process:
        outcomes = []
        for (model, seed), case_text in zip(jobs, cases):
            outcomes.append(reproduce_one(model, seed, out_dir, case_text, progress))
            if outcomes[-1].action == "interrupted":
                break
    else:
        from .distribute import dask_client, run_all

        say = lambda line: _say(progress, line)  # noqa: E731
        with dask_client(cluster, say) as client:
            outcomes = run_all(client, run_on_worker,
                               [(model, seed, str(out_dir.resolve()), case_text, cluster.run_threads, arch)
                                for (model, seed), case_text in zip(jobs, cases)],
                               [f"model {model}, seed {seed}" for model, seed in jobs], say)
    for outcome in outcomes:
        if not outcome.usable:
            _say(progress, f"model {outcome.model}, seed {outcome.seed}: {outcome.action}: {outcome.message}")
    usable = [outcome.run_dir for outcome in outcomes if outcome.usable]
    if not usable:
        return {"runs": outcomes, "comparison": None, "markdown": ""}
    markdown = compare_runs(usable + _finished_runs_of_models(outcomes, out_dir), out_dir=out_dir)
    left_out = [outcome for outcome in outcomes if not outcome.usable]
    if left_out:  # the summary says which runs are missing from it, and why
        markdown += "\n## Runs left out of this comparison\n\n" + "".join(
            f"- model {outcome.model}, seed {outcome.seed}: {outcome.action}: {outcome.message}\n"
            for outcome in left_out)
        (out_dir / "compare.md").write_text(markdown, encoding="utf-8")
    return {"runs": outcomes, "comparison": out_dir / "compare.md", "markdown": markdown}


def _finished_runs_of_models(outcomes, out_dir: Path) -> list[Path]:
    """The finished, analysed runs in ``out_dir`` of the models of ``outcomes``, including those
    of seeds this call did not ask for (a study grown in parts: ``--seeds 3-3`` beside seeds 1
    and 2); this call's own runs among them are counted once by :func:`tdem.analysis.compare.group_runs`."""
    prefixes = sorted({outcome.run_dir.name.rsplit("-seed", 1)[0] for outcome in outcomes})
    return [folder for prefix in prefixes for folder in out_dir.glob(f"{prefix}-seed*")
            if (folder / "analysis.json").is_file() and run_state(folder) == "finished"]


# What a published study keeps of each run folder: enough for `tdem compare` to rebuild the
# comparison (the resolved case and the analysis) and for a reader to look at the bed.
PUBLISHED_FILES = ("case.toml", "analysis.json", "report.md")


def publish(result: dict, target: str | Path) -> Path:
    """A compact copy of a study (:func:`reproduce`'s ``result``) in ``target``: per usable run
    ``<run folder name>/`` with :data:`PUBLISHED_FILES` and ``final.npz``
    (:func:`tdem.io.run_folder.write_compact_final`), and the comparison rebuilt from the copies
    alone (``compare.md``, ``compare.json``, ``summary.md``, ``plots/``), as ``tdem compare
    TARGET/*/`` rebuilds it. Copies already in ``target`` (a study published in parts, by several
    sessions or machines) stay and join the comparison; a run of the same folder name replaces
    its copy. Runs of another configuration of a model form a group of their own there, and the
    verdicts then say "undetermined" rather than mix them."""
    import shutil

    from .analysis import compare_runs
    from .io.run_folder import write_compact_final

    target = Path(target)
    for outcome in result["runs"]:
        if not outcome.usable:
            continue
        copy = target / outcome.run_dir.name
        copy.mkdir(parents=True, exist_ok=True)
        for name in PUBLISHED_FILES:
            if (outcome.run_dir / name).is_file():
                shutil.copy2(outcome.run_dir / name, copy / name)
        write_compact_final(outcome.run_dir, copy / "final.npz")
    published = [folder for folder in target.glob("*-seed*")  # this call's copies and earlier ones
                 if all((folder / name).is_file() for name in ("case.toml", "analysis.json"))]
    if published:
        compare_runs(published, out_dir=target)
    return target
