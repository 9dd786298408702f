"""The run folder's small files: ``log.jsonl`` (progress records and removed particles), and the
JSON (``analysis.json``, ``compare.json``, ``study.json``) and TOML (``case.toml``) files of runs
and studies — each read with an error naming the file, JSON written without NaN."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from tdem.case import tomllib


def read_log(run_dir: str | Path) -> list[dict]:
    """``log.jsonl``'s progress records (time, step, kinetic energy, overlap, wall time, ...), in
    order; the other lines (removed particles) are left out. A line that is not JSON is a
    ValueError naming the file and line."""
    return [record for record in _log_lines(run_dir) if "time" in record and "step" in record]


def read_removed(run_dir: str | Path) -> list[dict]:
    """The particles that left the simulation domain, from ``log.jsonl`` (every part of a resumed
    run): one dict each with ``id``, ``time`` (s), ``position`` (m) and ``velocity`` (m/s) as
    they left."""
    return [particle for record in _log_lines(run_dir) for particle in record.get("removed_particles", [])]


def _log_lines(run_dir: str | Path) -> list[dict]:
    path = Path(run_dir) / "log.jsonl"
    records = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        try:
            records.append(json.loads(line))
        except ValueError as error:
            raise ValueError(f"{path}, line {number}: not a JSON record ({error})") from None
    return records


def finite_json(value):
    """``value`` with every NaN and infinity as None (JSON has neither) and NumPy scalars as
    Python's, ready for :func:`json.dumps`."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    if isinstance(value, np.generic):
        return finite_json(value.item())
    return value


def write_json(path: str | Path, value, default=None) -> Path:
    """Write ``value`` (:func:`finite_json`) as the JSON file ``path`` (``analysis.json``,
    ``compare.json``, ``study.json``); ``default`` turns what JSON cannot hold into what it can."""
    Path(path).write_text(json.dumps(finite_json(value), indent=1, allow_nan=False, default=default) + "\n",
                          encoding="utf-8")
    return Path(path)


def read_json(path: str | Path) -> dict:
    """A JSON file of a run or a study (``analysis.json``, ``compare.json``, ...) as a dict; one
    that is not JSON is a ValueError naming it."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except ValueError as error:
        raise ValueError(f"{path}: not valid JSON ({error}); write it again (e.g. `tdem analyze` for "
                         "analysis.json)") from None


def read_toml(path: str | Path) -> dict:
    """A run folder's ``case.toml`` (or another TOML file) as a dict; one that is not TOML is a
    ValueError naming it."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML ({error})") from None
