"""Reading LIGGGHTS/LAMMPS ``dump custom`` text files.

A file holds one or more frames, each::

    ITEM: TIMESTEP
    <step>
    ITEM: NUMBER OF ATOMS
    <n>
    ITEM: BOX BOUNDS ff ff ff
    <xlo> <xhi>
    <ylo> <yhi>
    <zlo> <zhi>
    ITEM: ATOMS id type radius x y z ...
    <n lines of numbers>

:func:`read_dump_frames` reads every frame of many files (one file per step, or many steps per
file, as ``dump custom`` writes them) in step order. Values are what the dump holds: SI when the
deck uses ``units si`` (m, m/s, rad/s).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["DumpError", "DumpFrame", "read_dump_file", "read_dump_frames"]


class DumpError(ValueError):
    """A dump file that cannot be read; the message names the file and the line."""


@dataclass(frozen=True)
class DumpFrame:
    """One time step of a dump: its step, box (3, 2) in m, and each per-atom column by its
    LIGGGHTS name (``id``, ``type``, ``x``, ``vx``, ``omegax``, ...), in file order."""

    step: int
    box_bounds: np.ndarray
    columns: dict
    source: str  # "file:line" where the frame starts

    @property
    def n_atoms(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def vectors(self, *names: str) -> np.ndarray:
        """Columns stacked as (N, len(names)), e.g. ``frame.vectors("x", "y", "z")``."""
        return np.stack([self.columns[name] for name in names], axis=1)


def _parse_int(path, number, text, what):
    try:
        return int(text.split()[0])
    except (ValueError, IndexError):
        raise DumpError(f"{path}:{number}: expected {what}, got {text.strip()!r}") from None


def read_dump_file(path) -> list[DumpFrame]:
    """Every frame of one dump file, in file order."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as error:
        raise DumpError(f"{path}: cannot read: {error.strerror}") from None
    frames = []
    row = 0
    while row < len(lines):
        if not lines[row].strip():
            row += 1
            continue
        start = row + 1  # 1-based line number for messages
        if not lines[row].startswith("ITEM: TIMESTEP"):
            raise DumpError(f"{path}:{start}: expected 'ITEM: TIMESTEP', got {lines[row].strip()!r} "
                            "(not a LIGGGHTS dump custom file?)")
        if row + 9 > len(lines):
            raise DumpError(f"{path}:{start}: frame header is cut short")
        step = _parse_int(path, row + 2, lines[row + 1], "a time step")
        if not lines[row + 2].startswith("ITEM: NUMBER OF ATOMS"):
            raise DumpError(f"{path}:{row + 3}: expected 'ITEM: NUMBER OF ATOMS'")
        n_atoms = _parse_int(path, row + 4, lines[row + 3], "an atom count")
        if not lines[row + 4].startswith("ITEM: BOX BOUNDS"):
            raise DumpError(f"{path}:{row + 5}: expected 'ITEM: BOX BOUNDS'")
        try:
            box = np.array([[float(value) for value in lines[row + 5 + axis].split()[:2]] for axis in range(3)])
        except ValueError:
            raise DumpError(f"{path}:{row + 6}: box bounds are not numbers") from None
        header = lines[row + 8]
        if not header.startswith("ITEM: ATOMS"):
            raise DumpError(f"{path}:{row + 9}: expected 'ITEM: ATOMS <columns>'")
        names = header.split()[2:]
        body = lines[row + 9: row + 9 + n_atoms]
        if len(body) != n_atoms:
            raise DumpError(f"{path}:{row + 10}: frame of step {step} announces {n_atoms} atoms but holds "
                            f"{len(body)} lines (file cut short?)")
        if n_atoms:
            try:
                values = np.array(" ".join(body).split(), dtype=np.float64)
            except ValueError:
                raise DumpError(f"{path}:{row + 10}: atom lines of step {step} hold something that is "
                                "not a number") from None
            if values.size != n_atoms * len(names):
                raise DumpError(f"{path}:{row + 10}: atom lines of step {step} do not have "
                                f"{len(names)} values each ({' '.join(names)})")
            table = values.reshape(n_atoms, len(names))
        else:
            table = np.zeros((0, len(names)))
        columns = {name: table[:, index].copy() for index, name in enumerate(names)}
        frames.append(DumpFrame(step, box, columns, f"{path}:{start}"))
        row += 9 + n_atoms
    return frames


def read_dump_frames(paths) -> list[DumpFrame]:
    """Frames of all ``paths``, sorted by step. A step found twice (e.g. the last periodic dump
    and ``final.dump`` of the same step) must hold the same atoms; it is kept once."""
    by_step: dict[int, DumpFrame] = {}
    for path in paths:
        for frame in read_dump_file(path):
            seen = by_step.get(frame.step)
            if seen is not None and not _same_atoms(seen, frame):
                raise DumpError(f"{frame.source}: step {frame.step} is also in {seen.source} with other "
                                "atoms (dumps of two different runs?)")
            by_step[frame.step] = frame
    if not by_step:
        raise DumpError("no frames in the dump files given: " + ", ".join(map(str, paths)))
    return [by_step[step] for step in sorted(by_step)]


def _same_atoms(first: DumpFrame, second: DumpFrame) -> bool:
    if "id" not in first.columns or "id" not in second.columns or first.n_atoms != second.n_atoms:
        return first.n_atoms == second.n_atoms
    return bool(np.array_equal(np.sort(first.columns["id"]), np.sort(second.columns["id"])))
