"""The final packing of a run folder as analysis and rendering read it: ``run.h5``'s ``/final`` (or a
snapshot), its types, walls and case (layout: shared/spec/interfaces.md), as plain NumPy objects,
with the case's periodic sides (``[simulation] periodic``) and each type's size distribution.

Everything is in SI units: positions and radii in m, densities in kg/m³.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from tdem.case import CaseError, load_case, resolved_toml
from tdem.case.periodic import AXIS_NAMES, PeriodicBox
from tdem.case.sizes import SizeDistribution, size_distribution
from tdem.io.run_folder import RunFile, read_toml

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib



@dataclass(frozen=True)
class Packing:
    """The state of a packing: sphere centres (N, 3) in m, radii (N,) in m, type ids (N,), and the
    periodic sides of its domain (``None``: none, the packing is bounded every way)."""

    position: np.ndarray
    radius: np.ndarray
    type_id: np.ndarray
    type_names: tuple[str, ...]
    type_diameter: np.ndarray  # (T,) nominal diameter of each type, m
    periodic: PeriodicBox | None = None

    @property
    def n(self) -> int:
        return int(self.radius.shape[0])

    @property
    def periodic_axes(self) -> tuple[int, ...]:
        """The axes (0, 1, 2 for x, y, z) along which the packing repeats; () when bounded."""
        return self.periodic.axes if self.periodic is not None else ()

    def mask_of(self, type_name: str) -> np.ndarray:
        return self.type_id == self.type_names.index(type_name)

    def present_types(self) -> tuple[str, ...]:
        """Type names that have at least one particle, in type-id order."""
        ids = set(np.unique(self.type_id).tolist())
        return tuple(name for i, name in enumerate(self.type_names) if i in ids)


@dataclass(frozen=True)
class StoredPlane:
    """An infinite plane wall through ``point`` (m) with unit ``normal``."""

    name: str
    point: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class StoredMesh:
    """A triangle-mesh wall: vertices (V, 3) in m, faces (F, 3) vertex indices."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray


@dataclass(frozen=True)
class StoredRun:
    """What analysis needs from a run folder: the final packing, the case and its walls, and each
    particle type's size distribution by type name (``type_sizes``; empty when the case names none)."""

    run_dir: Path
    case_name: str
    case: dict
    packing: Packing
    plane_walls: tuple[StoredPlane, ...] = ()
    mesh_walls: tuple[StoredMesh, ...] = ()
    time_s: float | None = None
    type_density: np.ndarray = field(default_factory=lambda: np.zeros(0))
    type_sizes: dict[str, SizeDistribution] = field(default_factory=dict)


def read_packing(group: h5py.Group, type_names, type_diameter, periodic: PeriodicBox | None = None) -> Packing:
    """Read one snapshot-like group (``/final`` or ``/snapshots/NNNNNN``); ``periodic``: the
    domain's periodic sides (:func:`periodic_box_from_case`)."""
    return Packing(
        position=np.asarray(group["position"][...], dtype=float).reshape(-1, 3),
        radius=np.asarray(group["radius"][...], dtype=float).reshape(-1),
        type_id=np.asarray(group["type"][...], dtype=np.int64).reshape(-1),
        type_names=tuple(type_names),
        type_diameter=np.asarray(type_diameter, dtype=float),
        periodic=periodic,
    )


def periodic_box_from_case(case: dict) -> PeriodicBox | None:
    """The periodic sides of a resolved case (``[simulation] periodic``, the axes' names, and the
    domain box ``domain_min``–``domain_max`` in m); ``None`` when it has none (a case written
    before periodic sides existed has none)."""
    simulation = case.get("simulation", {}) or {}
    names = simulation.get("periodic") or []
    if not names:
        return None
    return PeriodicBox(lo=np.asarray(simulation["domain_min"], dtype=float),
                       hi=np.asarray(simulation["domain_max"], dtype=float),
                       axes=tuple(sorted(AXIS_NAMES.index(name) for name in names)))


def type_sizes_from_case(case: dict) -> dict[str, SizeDistribution]:
    """Each ``[[particle_type]]``'s diameters (one, or a distribution) by type name, read from the
    resolved case's ``diameter`` (a number in m, or the distribution's table)."""
    sizes = {}
    for index, entry in enumerate(case.get("particle_type", []) or []):
        if "name" in entry and "diameter" in entry:
            sizes[entry["name"]] = size_distribution("case", f"particle_type[{index}].diameter", entry["diameter"])
    return sizes


def plane_walls_from_case(case: dict) -> tuple[StoredPlane, ...]:
    """The ``[[wall]] plane = {point, normal}`` entries of a case, normals made unit."""
    walls = []
    for i, wall in enumerate(case.get("wall", []) or []):
        plane = wall.get("plane")
        if not plane:
            continue
        normal = np.asarray(plane["normal"], dtype=float)
        walls.append(StoredPlane(name=str(wall.get("name", f"plane{i}")),
                               point=np.asarray(plane["point"], dtype=float),
                               normal=normal / np.linalg.norm(normal)))
    return tuple(walls)


def read_case(run_dir: str | Path) -> dict:
    """The resolved case of a run folder as a dict: ``case.toml`` when present, else the text kept
    in ``run.h5``'s ``/case`` (without reading any particles)."""
    run_dir = Path(run_dir)
    if (run_dir / "case.toml").is_file():
        return read_toml(run_dir / "case.toml")
    with RunFile(run_dir) as run:
        text = run.case_toml()
    return tomllib.loads(text) if text.strip() else {}


def read_case_resolved(run_dir: str | Path) -> dict:
    """The run folder's case read through today's schema and resolved (keys added since the run
    was written take their defaults, so runs of one case made by different tdem versions compare
    equal), as a dict; the case as stored when today's tdem does not take it."""
    stored = Path(run_dir) / "case.toml"
    if stored.is_file():
        try:
            return tomllib.loads(resolved_toml(load_case(stored)))
        except CaseError:
            pass
    return read_case(run_dir)


def read_run(run_dir: str | Path, snapshot: str = "final") -> StoredRun:
    """Read ``RUN_DIR/run.h5``: the ``/final`` group (or ``/snapshots/<snapshot>``), types, walls, case,
    the domain's periodic sides and the types' size distributions."""
    with RunFile(run_dir) as run:
        type_names, type_diameter = run.type_names(), run.type_diameters()
        type_density = run.type_densities()
        group = run.group(snapshot)
        time_s = float(group.attrs["time"]) if "time" in group.attrs else None
        case_text = run.case_toml()
        case = tomllib.loads(case_text) if case_text.strip() else {}
        case_name = run.case_name(case.get("name", run.run_dir.name))
        packing = read_packing(group, type_names, type_diameter, periodic_box_from_case(case))
        meshes = [StoredMesh(name=name, vertices=vertices, faces=faces) for name, (vertices, faces) in run.walls().items()]
    return StoredRun(run_dir=run.run_dir, case_name=case_name, case=case, packing=packing,
               plane_walls=plane_walls_from_case(case), mesh_walls=tuple(meshes),
               time_s=time_s, type_density=type_density, type_sizes=type_sizes_from_case(case))
