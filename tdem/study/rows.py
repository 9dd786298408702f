"""What every study reads from its finished runs, written once: the one scanner of a study's
folders (:func:`finished_runs`, :func:`collect`), a run's row (:func:`run_row`: seed, cost,
reported quantities) and the seed statistics of the runs at one value (:func:`seed_statistics`)
that a sweep's table and the error against run time are both made of."""
from __future__ import annotations

import glob
from pathlib import Path

import numpy as np

from tdem.case import parse_override
from tdem.io.run_folder import RunFile, read_compact_final, read_json, read_log, read_toml
from tdem.study.runs import RunOutcome, run_state


# ----------------------------------------------------------------------------- the scanner
def is_finished_run(folder: Path) -> bool:
    """An analysed run folder whose run ended (settled or completed), or the compact copy a
    published study keeps of one (``final.npz`` beside ``analysis.json``)."""
    folder = Path(folder)
    return (folder / "analysis.json").is_file() and ((folder / "final.npz").is_file()
                                                      or run_state(folder) == "finished")


def finished_runs(folder: Path, pattern: str = "*-seed*") -> list[Path]:
    """The finished, analysed run folders (:func:`is_finished_run`) in ``folder`` whose names
    match ``pattern``, in name order."""
    return [run for run in sorted(Path(folder).glob(pattern)) if is_finished_run(run)]


def seed_of(run_dir: Path) -> int:
    """The seed a run folder's name ends with (``<case name>-seed<k>``)."""
    return int(Path(run_dir).name.rsplit("-seed", 1)[1])


def scene_of(run_dir: Path) -> str:
    """A run's scene as a study names it: its case's name (``model_F_quick``), its folder's name
    without the seed."""
    return Path(run_dir).name.rsplit("-seed", 1)[0]


def collect(key: str, out_dir: Path) -> tuple[list, list[RunOutcome]]:
    """The values of ``key`` and the outcomes ("skipped") of every finished, analysed run in a
    sweep's folder ``out_dir`` (``<key>=<value>/<case>-seed<k>/``): a sweep's own runs, or the
    compact copies a published sweep keeps. Values in their order of size where they are
    numbers."""
    outcomes, values = [], []
    for folder in sorted(Path(out_dir).glob(f"{glob.escape(key)}=*")):
        value = parse_override(f"{key}={folder.name.partition('=')[2]}")[1]
        for run in finished_runs(folder):
            outcomes.append(RunOutcome(scene_of(run), seed_of(run), run, "skipped", "", value))
            if value not in values:
                values.append(value)
    if all(isinstance(value, (int, float)) and not isinstance(value, bool) for value in values):
        values.sort()
    return values, outcomes


# ----------------------------------------------------------------------------- a run's row
def _flatten(prefix: str, value, out: dict):
    if isinstance(value, dict):
        for key, item in value.items():
            _flatten(f"{prefix}.{key}" if prefix else str(key), item, out)
    elif isinstance(value, (int, float)) and not isinstance(value, bool) and value is not None:
        out[prefix] = float(value)


def reported_quantities(analysis: dict) -> dict:
    """The quantities studies compare, from a run's ``analysis.json``: mean CN (all, per type,
    partial), global and local packing density, mean height per type, the Lacey index of the
    type it is computed for (the small spheres), RDF first-peak height per type."""
    values: dict = {}
    coordination = {key: value for key, value in analysis.get("coordination", {}).items()
                    if key not in ("contact_tolerance", "includes_wall_contacts", "n_contacts")}
    _flatten("CN", coordination, values)
    _flatten("packing density", {"global": analysis.get("packing_density", {}).get("global")}, values)
    local = analysis.get("local_packing_density", {})
    _flatten("local packing density", {key: local.get(key) for key in analysis.get("n_particles", {})}, values)
    _flatten("mean height", analysis.get("mean_vertical_position_m", {}), values)
    lacey = analysis.get("segregation", {}).get("lacey", {})
    _flatten(f"Lacey index ({lacey.get('type')})", lacey.get("index"), values)
    for kind, rdf in analysis.get("rdf", {}).items():
        _flatten(f"RDF first peak {kind}", rdf.get("peaks", {}).get("first_peak_g"), values)
    return values


def logged_wall_seconds(records: list[dict]) -> float | None:
    """A run's stepping wall time (s) from its log: the sum over its segments (a resumed run's
    log starts its clock again at the resume)."""
    total, last = 0.0, 0.0
    for record in records:
        wall = float(record.get("wall_seconds", 0.0))
        if wall < last:
            total += last
        last = wall
    return total + last if records else None


def run_row(out: Path, seed: int) -> dict:
    """What a study takes from a finished run folder: its seed, stepping wall time (from its log;
    an older stiffness study's ``study_wall_seconds.txt`` where there is one), steps, largest
    overlap and reported quantities. A published copy without ``log.jsonl`` has no wall time and
    no largest overlap (None), its steps from its final state."""
    out = Path(out)
    timing = out / "study_wall_seconds.txt"
    analysis = read_json(out / "analysis.json")
    records = read_log(out) if (out / "log.jsonl").is_file() else []
    if records:
        steps = int(records[-1]["step"])
    elif (out / "final.npz").is_file():
        steps = int(read_compact_final(out / "final.npz")["step"])
    else:
        with RunFile(out) as run:
            steps = int(run.read("final", datasets=())["step"])
    return {"seed": seed,
            "wall_seconds": float(timing.read_text()) if timing.is_file() else logged_wall_seconds(records),
            "steps": steps,
            "max_overlap_ratio": max(record["max_overlap_ratio"] for record in records) if records else None,
            "values": reported_quantities(analysis)}


def read_study_run(folder: Path, key: str) -> dict:
    """A finished run folder of any study (or its published copy) as :func:`run_row` reads it,
    with ``setting``: the value of ``key`` its resolved case gives."""
    case = read_toml(folder / "case.toml")
    table, _, name = key.partition(".")
    for section, entry in ((table, name), ("simulation", "seed")):
        if entry not in case.get(section, {}):
            raise ValueError(f"{folder / 'case.toml'}: [{section}].{entry} is missing (a run folder's "
                             "case.toml is the resolved case, with every key)")
    section, seed = case[table], int(case["simulation"]["seed"])
    return {**run_row(folder, seed), "setting": section[name]}


# ----------------------------------------------------------------------------- seed statistics
def mean_of_known(values):
    """The mean of the values that are known (None when none is: runs of a published study)."""
    known = [value for value in values if value is not None]
    return float(np.mean(known)) if known else None


def max_of_known(values):
    """The largest of the values that are known (None when none is)."""
    known = [value for value in values if value is not None]
    return max(known) if known else None


def seed_statistics(rows: list[dict], quantities) -> dict:
    """The runs at one value (rows of :func:`run_row`): their seeds, mean cost (wall s, steps),
    largest overlap, and per quantity the samples, their mean and their standard deviation over
    the seeds (None with one seed)."""
    samples = {quantity: [row["values"][quantity] for row in rows] for quantity in quantities}
    return {"seeds": [row["seed"] for row in rows],
            "wall_seconds": mean_of_known(row["wall_seconds"] for row in rows),
            "steps": mean_of_known(row["steps"] for row in rows),
            "max_overlap_ratio": max_of_known(row["max_overlap_ratio"] for row in rows),
            "mean": {quantity: mean_of_known(values) for quantity, values in samples.items()},
            "sd": {quantity: (float(np.std(values, ddof=1)) if len(values) > 1 else None)
                   for quantity, values in samples.items()},
            "samples": samples}
