"""The run folder's one owner: ``run.h5`` (snapshots, types, walls, the resolved case), in the
layout of ``shared/spec/interfaces.md`` — the writer (:class:`RunWriter`)
and every reader (:class:`RunFile`, :func:`read_snapshot`, :func:`latest_state`); beside it
:mod:`tdem.io.records` (``log.jsonl``, the JSON and TOML files) and :mod:`tdem.io.run_lock` (who
runs a folder), whose names this module also gives.

Each snapshot is written into a group, flushed, and only then marked complete (attribute
``complete = True``), so the complete snapshots of a run killed mid-write can be trusted.
HDF5 is not journaled, though: ``kill -9`` (or a power cut) between two flushes can leave a
name in ``/snapshots`` whose group was never written (HDF5: "addr overflow"). The readers skip
such names like incomplete snapshots, and a resume first rebuilds the file from what it can
read (:func:`rebuild_run_file`), so nothing is appended to damaged metadata.
"""
from __future__ import annotations

import datetime as _datetime
import json
import os
from pathlib import Path

import h5py
import numpy as np

from tdem.case import CaseError, parse_case, tomllib
from tdem.io.records import finite_json, read_json, read_log, read_removed, read_toml, write_json  # noqa: F401
from tdem.io.run_lock import RunLock  # noqa: F401
from tdem.version import __version__

SNAPSHOT_FIELDS = ("id", "type", "radius", "position", "velocity", "angular_velocity")

# What h5py raises for metadata a killed writer left half-written, depending on which part it
# meets first (a link to nowhere: KeyError; a truncated header: OSError, RuntimeError, ValueError).
DAMAGED = (KeyError, OSError, RuntimeError, ValueError)


class RunWriter:
    """Owns ``run.h5`` and ``log.jsonl`` of one run folder."""

    def __init__(self, run_dir: Path, case_name: str, case_toml: str, type_names, type_diameter,
                 type_density, walls: dict | None = None):
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "case.toml").write_text(case_toml, encoding="utf-8")
        self.h5 = h5py.File(self.run_dir / "run.h5", "w")
        self.h5.attrs["tdem_version"] = __version__
        self.h5.attrs["case_name"] = case_name
        self.h5.attrs["created"] = _datetime.datetime.now().astimezone().isoformat(timespec="seconds")
        self.h5.create_group("case").attrs["toml"] = case_toml
        types = self.h5.create_group("types")
        types.create_dataset("name", data=np.array(list(type_names), dtype=h5py.string_dtype()))
        types.create_dataset("diameter", data=np.asarray(type_diameter, dtype=np.float64))
        types.create_dataset("density", data=np.asarray(type_density, dtype=np.float64))
        wall_group = self.h5.create_group("walls")
        for name, (vertices, faces) in (walls or {}).items():
            group = wall_group.create_group(name)
            group.create_dataset("vertices", data=np.asarray(vertices, dtype=np.float64))
            group.create_dataset("faces", data=np.asarray(faces, dtype=np.int32))
        self.h5.create_group("snapshots")
        self.h5.flush()
        self.n_snapshots = 0
        self.log = open(self.run_dir / "log.jsonl", "w", encoding="utf-8")

    @classmethod
    def append(cls, run_dir: Path, case_toml: str | None = None) -> "RunWriter":
        """Reopen an existing run folder to go on writing snapshots and log lines. ``case_toml``:
        the resolved case the run goes on with; where it differs from the stored one (a resume
        with overrides, e.g. a longer duration) it becomes the folder's case (``case.toml`` and
        ``/case``), the case the run started with is kept in ``/case`` as ``toml_at_start``, and
        the log says so."""
        writer = cls.__new__(cls)
        writer.run_dir = Path(run_dir)
        dropped = rebuild_run_file(writer.run_dir / "run.h5") if needs_rebuild(writer.run_dir / "run.h5") else None
        writer.h5 = h5py.File(writer.run_dir / "run.h5", "a")
        writer.n_snapshots = 1 + max((int(name) for name in writer.h5["snapshots"]), default=-1)
        writer.log = open(writer.run_dir / "log.jsonl", "a", encoding="utf-8")
        if dropped is not None:
            writer.log_line({"run_file_rebuilt": {"dropped_snapshots": dropped}})
        stored = _text(writer.h5["case"].attrs.get("toml", ""))
        if case_toml is not None and tomllib.loads(case_toml) != (tomllib.loads(stored) if stored.strip() else {}):
            case = writer.h5["case"]
            if "toml_at_start" not in case.attrs:
                case.attrs["toml_at_start"] = stored
            case.attrs["toml"] = case_toml
            (writer.run_dir / "case.toml").write_text(case_toml, encoding="utf-8")
            writer.h5.flush()
            writer.log_line({"case_changed_on_resume": True})
        return writer

    def _write_group(self, group, time, step, data):
        group.attrs["time"] = float(time)
        group.attrs["step"] = int(step)
        group.attrs["complete"] = False
        for name in SNAPSHOT_FIELDS:
            group.create_dataset(name, data=data[name])
        for name, values in data.get("extra", {}).items():
            group.create_dataset(name, data=values)
        for name, value in data.get("attrs", {}).items():
            group.attrs[name] = value
        self.h5.flush()
        group.attrs["complete"] = True
        self.h5.flush()

    def snapshot(self, time: float, step: int, data: dict):
        """Append ``/snapshots/<6-digit index>``."""
        group = self.h5["snapshots"].create_group(f"{self.n_snapshots:06d}")
        self._write_group(group, time, step, data)
        self.n_snapshots += 1

    def final(self, time: float, step: int, data: dict, attributes: dict | None = None):
        """Write ``/final`` (replacing an earlier one)."""
        if "final" in self.h5:
            del self.h5["final"]
        group = self.h5.create_group("final")
        for key, value in (attributes or {}).items():
            group.attrs[key] = value
        self._write_group(group, time, step, data)

    def log_line(self, record: dict):
        self.log.write(json.dumps(record) + "\n")
        self.log.flush()

    def close(self):
        if self.h5.id.valid:
            self.h5.close()
        if not self.log.closed:
            self.log.close()


def open_run_file(path: str | Path) -> h5py.File:
    """Open a run's ``run.h5`` for reading. While a simulation is still writing it, HDF5's file
    lock refuses readers: that is reported as such (an OSError saying what to do), not as
    HDF5's "unable to lock file"."""
    path = Path(path)
    try:
        return h5py.File(path, "r")
    except BlockingIOError:
        raise OSError(f"{path} is open for writing by a running simulation; wait for the run to end "
                      f"(or Ctrl-C it: its data are kept), or read a copy of the file") from None
    except FileNotFoundError:
        raise OSError(f"{path} does not exist: is {path.parent} a tdem run folder?") from None
    except OSError as error:  # HDF5's own words ("file signature not found") name no file
        raise OSError(f"{path} is not a readable HDF5 file (h5py: {error}); a tdem run folder's run.h5 is "
                      "written by `tdem simulate` (layout: docs/guide/command-line.md#run-folder)") from None


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


class RunFile:
    """``run.h5`` open for reading (a context manager): the parts of the layout by name."""

    def __init__(self, run_dir: str | Path):
        run_dir = Path(run_dir)
        self.path = run_dir / "run.h5" if run_dir.is_dir() or not run_dir.suffix else run_dir
        self.run_dir = self.path.parent

    def __enter__(self) -> "RunFile":
        self.h5 = open_run_file(self.path)
        return self

    def __exit__(self, *exc):
        self.h5.close()

    def type_names(self) -> list[str]:
        return [_text(name) for name in self.h5["types/name"][...]] if "types" in self.h5 else []

    def type_diameters(self) -> np.ndarray:
        """m"""
        return np.asarray(self.h5["types/diameter"][...], dtype=float) if "types" in self.h5 else np.zeros(0)

    def type_densities(self) -> np.ndarray:
        """kg/m³ (zeros in files written before densities were kept)"""
        types = self.h5["types"] if "types" in self.h5 else {}
        return (np.asarray(types["density"][...], dtype=float) if "density" in types
                else np.zeros(len(self.type_names())))

    def walls(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Mesh walls: name → (vertices m, faces)."""
        return {name: (np.asarray(group["vertices"][...], dtype=float), np.asarray(group["faces"][...], dtype=np.int64))
                for name, group in self.h5.get("walls", {}).items()}

    def case_toml(self) -> str:
        return _text(self.h5["case"].attrs.get("toml", "")) if "case" in self.h5 else ""

    def case_name(self, default: str = "") -> str:
        return _text(self.h5.attrs.get("case_name", default))

    def snapshot_groups(self) -> dict:
        """``/snapshots``' groups that can be opened, by name (in order); a name left dangling by
        a killed write is left out."""
        return dict(_openable_snapshots(self.h5)[0])

    def snapshot_names(self, complete_only: bool = True) -> list[str]:
        return [name for name, group in self.snapshot_groups().items()
                if not complete_only or bool(group.attrs.get("complete", False))]

    def has_final(self) -> bool:
        return "final" in self.h5

    def final_status(self) -> str | None:
        return _text(self.h5["final"].attrs["status"]) if "final" in self.h5 and "status" in self.h5["final"].attrs \
            else None

    def stopped_by(self) -> str | None:
        """The signal that interrupted the run ("SIGINT", "SIGTERM"), or None."""
        attrs = self.h5["final"].attrs if "final" in self.h5 else {}
        return _text(attrs["stopped_by"]) if "stopped_by" in attrs else None

    def group(self, name: str):
        """``/final`` or ``/snapshots/<name>`` (a 6-digit index; an int is formatted)."""
        if name == "final":
            return self.h5["final"]
        return self.h5["snapshots"][name if isinstance(name, str) else f"{int(name):06d}"]

    def read(self, name: str = "final", datasets=None) -> dict:
        """A snapshot's datasets (all, or those of ``datasets`` present) and attributes as NumPy
        values (SI), ``time`` and ``step`` among them."""
        group = self.group(name)
        data = {key: group[key][()] for key in group if datasets is None or key in datasets}
        data.update({key: group.attrs[key] for key in group.attrs})
        return data

    def complete_groups(self) -> list:
        """Every complete snapshot and a complete ``/final`` that is not an unstable run's."""
        groups = list(self.snapshot_groups().values())
        if "final" in self.h5 and self.final_status() != "unstable":
            groups.append(self.h5["final"])
        return [group for group in groups if group.attrs.get("complete")]


def _openable_snapshots(h5: h5py.File) -> tuple[list, list[str]]:
    """``/snapshots``' (name, group) pairs that open, in name order, and the names that do not."""
    snapshots = h5.get("snapshots", {})
    try:
        names = sorted(snapshots)
    except DAMAGED as error:
        raise OSError(f"{h5.filename}: the list of snapshots cannot be read ({error}); the file is "
                      "damaged beyond what tdem can mend: run the case again") from None
    openable, dangling = [], []
    for name in names:
        try:
            group = snapshots[name]
            group.attrs.get("complete")
            openable.append((name, group))
        except DAMAGED:  # HDF5's "addr overflow": a link to a group never written
            dangling.append(name)
    return openable, dangling


def _final_state(h5: h5py.File) -> str:
    """"absent", "complete" or "damaged" (there, but unreadable or not marked complete)."""
    try:
        if "final" not in h5:
            return "absent"
        return "complete" if h5["final"].attrs.get("complete", False) else "damaged"
    except DAMAGED:
        return "damaged"


def needs_rebuild(path: str | Path) -> bool:
    """Whether ``run.h5`` was left by a writer that did not close it: no complete ``/final`` (a
    closed run always writes one, an interrupted run too), or a snapshot that is dangling or
    incomplete."""
    with open_run_file(path) as h5:
        openable, dangling = _openable_snapshots(h5)
        return (_final_state(h5) != "complete" or bool(dangling)
                or not all(group.attrs.get("complete", False) for _, group in openable))


def rebuild_run_file(path: str | Path) -> list[str]:
    """Rewrite ``run.h5`` from what can be read of it (a run killed mid-write): its attributes and
    every top-level part (case, types, walls, ...), every complete snapshot under its own name
    and a complete ``/final``, into a new file that then replaces it (written to disk first, then
    ``os.replace``: the old file stays until the new one is whole). Returns the names of the
    snapshots left out (dangling or incomplete; ``final`` where it was damaged). A file whose
    ``/case`` or ``/types`` cannot be read is an OSError naming it."""
    path = Path(path)
    rebuilt = path.with_name(path.name + ".rebuilding")
    try:
        with open_run_file(path) as old, h5py.File(rebuilt, "w") as new:
            dropped = _copy_readable(path, old, new)
        with open(rebuilt, "rb") as written:
            os.fsync(written.fileno())
    except BaseException:
        rebuilt.unlink(missing_ok=True)  # the damaged file stays as it was
        raise
    os.replace(rebuilt, path)
    _sync_folder(path.parent)
    return dropped


def _sync_folder(folder: Path):
    """The folder's entries (a rename) on disk; where a folder cannot be opened (Windows) the
    file system's own order stands."""
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


# The parts of run.h5 without which a resumed run cannot go on (the case it runs, its types).
ESSENTIAL_PARTS = ("case", "types")


def _copy_readable(path: Path, old: h5py.File, new: h5py.File) -> list[str]:
    """:func:`rebuild_run_file`'s copy from ``old`` into ``new``; the names of the snapshots left out."""
    for key, value in old.attrs.items():
        new.attrs[key] = value
    for name in [name for name in old if name not in ("snapshots", "final")]:
        try:
            old.copy(old[name], new, name=name)
        except DAMAGED as error:
            if name in ESSENTIAL_PARTS:
                raise OSError(f"{path}: /{name} cannot be read ({error}); the file is damaged beyond "
                              "what a resume can mend: run the case again") from None
    snapshots = new.create_group("snapshots")
    openable, dropped = _openable_snapshots(old)
    for name, group in openable:
        if not (group.attrs.get("complete", False) and _copied(old, group, snapshots, name)):
            dropped.append(name)
    final = _final_state(old)
    if final == "damaged" or (final == "complete" and not _copied(old, old["final"], new, "final")):
        dropped.append("final")
    return sorted(dropped)


def _copied(source: h5py.File, group, destination, name: str) -> bool:
    """Copy ``group`` to ``destination[name]``; False (and nothing left there) where part of it
    cannot be read."""
    try:
        source.copy(group, destination, name=name)
        return True
    except DAMAGED:
        if name in destination:
            del destination[name]
        return False


# What a compact final state keeps of /final (ids, types, radii m, positions m): enough to
# render the bed or analyse it again, a few hundred kB per thesis scene.
COMPACT_FIELDS = ("id", "type", "radius", "position")


def write_compact_final(run_dir: str | Path, path: str | Path) -> Path:
    """``/final``'s :data:`COMPACT_FIELDS` as a compressed NumPy file (``numpy.load(path)``), with
    its time (s), step and status."""
    with RunFile(run_dir) as run:
        final = run.read("final", datasets=COMPACT_FIELDS)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **{name: final[name] for name in COMPACT_FIELDS}, time=float(final["time"]),
                        step=int(final["step"]), status=str(final.get("status", "")))
    return path


def read_compact_final(path: str | Path) -> dict:
    """A file :func:`write_compact_final` wrote, as a dict of NumPy arrays (``time`` s, ``step``,
    ``status`` among them)."""
    with np.load(path) as data:
        return {name: data[name] for name in data.files}


def read_snapshot(run_dir: str | Path, which: str = "final") -> dict:
    """Read ``/final`` or ``/snapshots/<index>`` of a run folder into NumPy arrays (SI), with
    ``time`` and ``step``."""
    with RunFile(run_dir) as run:
        return run.read(which if which == "final" else f"{int(which):06d}")


def latest_state(run_dir: str | Path) -> dict:
    """The complete snapshot (or /final) with the largest step, read like :func:`read_snapshot`."""
    with RunFile(run_dir) as run:
        complete = run.complete_groups()
        if not complete:
            raise RuntimeError(f"{run_dir} holds no complete snapshot to resume from")
        group = max(complete, key=lambda g: int(g.attrs["step"]))
        data = {name: group[name][()] for name in group}
        data.update({key: group.attrs[key] for key in group.attrs})
    return data


def case_from_final(case, run_dir: str | Path):
    """``case`` (a :class:`tdem.case.CaseSpec`) with its ``[[particles]]`` and ``[[insertion]]``
    replaced by ``run_dir``'s final particles — positions (m), velocities (m/s), angular
    velocities (rad/s), types matched by name and (largest) diameter, each particle's own diameter
    where its type has a size distribution: a run that starts from a bed
    settled before, by tdem or by LIGGGHTS (``tdem import liggghts``)."""
    import copy

    with RunFile(run_dir) as run:
        names, diameters = run.type_names(), run.type_diameters()
        final = run.read("final", datasets=("type", "position", "velocity", "angular_velocity", "radius"))
    raw = copy.deepcopy(case.resolved)
    raw.pop("insertion", None)
    sizes = {kind.name: kind.sizes for kind in case.particle_types}
    case_diameters = {name: distribution.largest for name, distribution in sizes.items()}
    blocks = []
    for index, name in enumerate(names):
        chosen = final["type"] == index
        if not np.any(chosen):
            continue
        if name not in case_diameters:
            raise CaseError(case.source, "--start-from", f"{run_dir} holds particles of type {name!r}, and the case "
                            f"has no [[particle_type]] of that name (it has {', '.join(case_diameters)})")
        if not np.isclose(case_diameters[name], diameters[index], rtol=1e-9, atol=0.0):
            raise CaseError(case.source, "--start-from", f"type {name!r} has diameter {diameters[index]:g} m in "
                            f"{run_dir} and {case_diameters[name]:g} m in the case")
        block = {"particle_type": name, "positions": final["position"][chosen].tolist(),
                 "velocities": final["velocity"][chosen].tolist(),
                 "angular_velocities": final["angular_velocity"][chosen].tolist()}
        if not sizes[name].is_fixed:
            block["diameters"] = (2.0 * final["radius"][chosen]).tolist()
        blocks.append(block)
    raw["particles"] = blocks
    return parse_case(raw, source=case.source)
