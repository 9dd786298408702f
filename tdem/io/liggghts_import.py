"""LIGGGHTS results as a tdem run folder: ``tdem import liggghts DUMP_FILES --case CASE``.

The dumps of a deck written by :mod:`tdem.io.liggghts_export` (or any ``dump custom`` with the
columns of :data:`tdem.io.liggghts_export.DUMP_COLUMNS`, ``units si``) become ``run.h5`` in the
layout of ``shared/spec/interfaces.md``, written by tdem's own :class:`~tdem.io.run_folder.RunWriter`:
one snapshot per dumped step, ``/final`` = the last step, the case's types and wall meshes, the
resolved case. ``tdem analyze``, ``render`` and ``compare`` then read it as a tdem run.

Mapping: LIGGGHTS atom type t is the case's t-th ``[[particle_type]]`` (the export's order);
atom id k becomes tdem id k − 1 (explicit particles then carry the ids tdem gives them). Time is
step × the case's time step. Each dumped radius must lie within its type's sizes (its one
diameter, or its size distribution's smallest to largest). The contact histories are not in the
dumps, so an imported run can be analysed and rendered but not resumed.

Periodic sides (``[simulation] periodic``; the export writes ``boundary p`` along them): the
dumped box along a periodic axis must be the case's domain there (the period). LIGGGHTS maps
atoms back into a periodic box only when it rebuilds its neighbour lists, so a dumped position
may lie a little beyond a periodic face; it is wrapped into the domain, as tdem stores
positions. Image flags (``ix iy iz``), where a dump holds them, are not kept (run.h5 holds the
wrapped positions only). The overlap diagnostic of the log measures pairs by the minimum image
along the periodic axes, so a contact through a periodic face counts.
"""
from __future__ import annotations

import glob
import math
from pathlib import Path

import numpy as np

from tdem.case import CaseSpec, resolved_toml
from tdem.case.periodic import PeriodicBox, tree_frame
from tdem.io.liggghts_dump import DumpError, DumpFrame, read_dump_frames
from tdem.io.liggghts_export import DUMP_COLUMNS
from tdem.io.run_folder import RunWriter
from tdem.scene import build_scene, steps_for_duration

__all__ = ["LiggghtsImportError", "import_liggghts", "frame_snapshot"]

# A dumped radius may differ from the case's by this much (relative) and still be its type's.
RADIUS_TOLERANCE = 1e-9
# The dumped box along a periodic axis may differ from the case's domain by this share of the period.
PERIOD_TOLERANCE = 1e-9
# Solid sphere moment of inertia I = 2/5 m r² (kinetic energy of the log lines).
SPHERE_INERTIA_FACTOR = 0.4
# Value of /final's "source" attribute and of each snapshot's.
SOURCE = "liggghts"


class LiggghtsImportError(DumpError):
    """Dumps that do not belong to the case (types, radii, columns); the message says how."""


def _expand(dump_files) -> list[Path]:
    """The dump files, with shell-style patterns expanded (for callers that pass a pattern)."""
    paths = []
    for item in dump_files:
        text = str(item)
        matches = sorted(glob.glob(text)) if any(ch in text for ch in "*?[") else [text]
        if not matches:
            raise LiggghtsImportError(f"{text}: no dump file matches")
        paths.extend(Path(match) for match in matches)
    return paths


def _periodic_sides(scene) -> PeriodicBox | None:
    """The periodic sides of a built scene's domain (None: it has none)."""
    if not scene.periodic_axes:
        return None
    return PeriodicBox(scene.domain_min, scene.domain_max, scene.periodic_axes)


def _check_periodic_box(frame: DumpFrame, images: PeriodicBox) -> None:
    """The dumped box along each periodic axis must be the case's domain there."""
    for axis in images.axes:
        low, high = float(images.lo[axis]), float(images.hi[axis])
        dumped = [float(bound) for bound in frame.box_bounds[axis]]
        if max(abs(dumped[0] - low), abs(dumped[1] - high)) > PERIOD_TOLERANCE * images.period[axis]:
            raise LiggghtsImportError(f"{frame.source}: the dump's box along periodic {'xyz'[axis]} is "
                                      f"[{dumped[0]!r}, {dumped[1]!r}] m, the case's domain (the period) "
                                      f"[{low!r}, {high!r}] m: the dumps are not of this case")


def _wrapped(position: np.ndarray, images: PeriodicBox | None) -> np.ndarray:
    """Positions (N, 3) in m with those beyond a periodic face brought into the domain (the others
    as they are, bit for bit)."""
    if images is None:
        return position
    outside = images.mask & ((position < images.lo) | (position >= images.hi))
    return np.where(outside, images.wrap(position), position)


def frame_snapshot(frame: DumpFrame, case: CaseSpec, type_radius: np.ndarray,
                   type_radius_max: np.ndarray | None = None, images: PeriodicBox | None = None) -> dict:
    """One dump frame in the run.h5 snapshot layout (tdem ids and types, sorted by id); each
    radius (m) must be its type's, or within its size distribution's [smallest, largest]. With
    ``images`` (the case's periodic sides, :func:`_periodic_sides`) the dumped box must span the
    domain along the periodic axes, and positions are wrapped into it."""
    missing = [name for name in DUMP_COLUMNS if name not in frame.columns]
    if missing:
        raise LiggghtsImportError(f"{frame.source}: the dump lacks the columns {' '.join(missing)} "
                           f"(tdem needs {' '.join(DUMP_COLUMNS)})")
    ids = np.rint(frame.columns["id"]).astype(np.int64) - 1
    liggghts_type = np.rint(frame.columns["type"]).astype(np.int64)
    n_types = len(case.particle_types)
    wrong = np.nonzero((liggghts_type < 1) | (liggghts_type > n_types))[0]
    if wrong.size:
        raise LiggghtsImportError(f"{frame.source}: atom {ids[wrong[0]] + 1} has type {liggghts_type[wrong[0]]}, but the "
                           f"case has {n_types} particle types (LIGGGHTS types 1..{n_types})")
    types = (liggghts_type - 1).astype(np.int32)
    radius = frame.columns["radius"]
    smallest = type_radius[types]
    largest = smallest if type_radius_max is None else type_radius_max[types]
    off = np.nonzero((radius < smallest * (1.0 - RADIUS_TOLERANCE)) | (radius > largest * (1.0 + RADIUS_TOLERANCE)))[0]
    if off.size:
        k = off[0]
        sizes = f"{smallest[k]!r} m" if smallest[k] == largest[k] else f"[{smallest[k]!r}, {largest[k]!r}] m"
        raise LiggghtsImportError(f"{frame.source}: atom {ids[k] + 1} (type {types[k] + 1}, "
                           f"{case.particle_types[types[k]].name!r}) has radius {radius[k]!r} m, the case's "
                           f"type has {sizes}: the dumps are not of this case")
    if images is not None:
        _check_periodic_box(frame, images)
    order = np.argsort(ids, kind="stable")
    return {
        "id": ids[order],
        "type": types[order],
        "radius": radius[order],
        "position": _wrapped(frame.vectors("x", "y", "z"), images)[order],
        "velocity": frame.vectors("vx", "vy", "vz")[order],
        "angular_velocity": frame.vectors("omegax", "omegay", "omegaz")[order],
        "attrs": {"source": SOURCE, "dump": frame.source},
    }


def _kinetic_energy(data: dict, type_density: np.ndarray) -> float:
    """Translational + rotational kinetic energy, J."""
    mass = 4.0 / 3.0 * math.pi * data["radius"] ** 3 * type_density[data["type"]]
    inertia = SPHERE_INERTIA_FACTOR * mass * data["radius"] ** 2
    return float(0.5 * np.sum(mass * np.sum(data["velocity"] ** 2, axis=1))
                 + 0.5 * np.sum(inertia * np.sum(data["angular_velocity"] ** 2, axis=1)))


def _max_overlap_ratio(data: dict, images: PeriodicBox | None = None) -> float:
    """Largest particle-particle overlap / the smaller diameter (walls are not in the dumps); with
    ``images`` (the periodic sides) pairs are measured by the minimum image, positions in the
    domain."""
    from scipy.spatial import cKDTree

    if len(data["radius"]) < 2:
        return 0.0
    radius, position = data["radius"], data["position"]
    reach = 2.0 * float(radius.max())
    frame = tree_frame(position, images, reach)
    tree = cKDTree(frame.coordinates(position), boxsize=frame.boxsize)
    pairs = tree.query_pairs(reach, output_type="ndarray")
    if not len(pairs):
        return 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    separation = position[i] - position[j]
    if images is not None:
        separation = images.minimum_image(separation)
    overlap = radius[i] + radius[j] - np.linalg.norm(separation, axis=1)
    return float(max(0.0, np.max(overlap / (2.0 * np.minimum(radius[i], radius[j])))))


def import_liggghts(dump_files, case: CaseSpec, out_dir, progress=None) -> Path:
    """Write the run folder ``out_dir`` (case.toml, run.h5, log.jsonl) from LIGGGHTS dumps of
    ``case``; returns ``out_dir``. ``dump_files``: paths (or patterns) of ``dump custom`` files.
    ``progress``: a text stream for one line per snapshot, or None."""
    frames = read_dump_frames(_expand(dump_files))
    scene = build_scene(case)
    dt = scene.step.time_step
    n_steps = steps_for_duration(case.simulation["duration"], dt)
    images = _periodic_sides(scene)
    snapshots = [frame_snapshot(frame, case, scene.type_radius, scene.type_radius_max, images) for frame in frames]
    out_dir = Path(out_dir)
    writer = RunWriter(out_dir, case.name, resolved_toml(case), scene.type_names, 2.0 * scene.type_radius_max,
                       scene.type_density, {mesh.name: (mesh.vertices, mesh.faces) for mesh in case.mesh_walls})
    try:
        seen_ids: set = set()
        removed = 0
        for frame, data in zip(frames, snapshots):
            time = frame.step * dt
            writer.snapshot(time, frame.step, data)
            ids = set(data["id"].tolist())
            removed += len(seen_ids - ids)
            seen_ids = ids
            writer.log_line({"time": time, "step": frame.step, "particles": len(data["id"]),
                             "kinetic_energy": _kinetic_energy(data, scene.type_density),
                             "max_overlap_ratio": _max_overlap_ratio(data, images), "removed": removed,
                             "wall_seconds": None, "source": SOURCE, "dump": frame.source})
            if progress is not None:
                print(f"step {frame.step} (t = {time:.6g} s): {len(data['id'])} particles", file=progress)
        last = frames[-1]
        if last.step >= n_steps:
            status = "completed"
        elif case.simulation["stop_when_settled"]:
            status = "settled"
        else:
            status = "interrupted"
        writer.final(last.step * dt, last.step, snapshots[-1],
                     {"status": status, "removed": removed, "source": SOURCE,
                      "dump_files": len({frame.source.rsplit(':', 1)[0] for frame in frames})})
    finally:
        writer.close()
    return out_dir
