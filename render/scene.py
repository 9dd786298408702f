"""What a frame shows, read from a run folder: the particles of one snapshot and the walls.

:class:`RunScene` opens ``RUN_DIR/run.h5`` (layout: ``shared/spec/interfaces.md``) read-only and
hands out :class:`ParticleFrame` s one snapshot at a time, so a long video never holds more than
one in memory. Mesh walls come from ``/walls``; plane walls (only in the case text, ``/case``)
are drawn as the polygon where the plane cuts the simulation domain. The case's periodic sides
(``[simulation] periodic``) and its types' size distributions come from the case text too.
Lengths in m, times in s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tdem.io.packing import PeriodicBox

#: Two triangles whose normals differ by more than this meet at a drawn (feature) edge (rad).
FEATURE_EDGE_ANGLE_RAD = math.radians(20.0)


@dataclass(frozen=True)
class DrawnMesh:
    """A triangle mesh wall: ``vertices`` (V, 3) in m, ``faces`` (F, 3) vertex indices."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray

    @property
    def triangles(self) -> np.ndarray:
        """(F, 3, 3) corner coordinates, m."""
        return np.asarray(self.vertices, dtype=np.float64)[np.asarray(self.faces, dtype=np.int64)]

    def feature_edges(self, angle_rad: float = FEATURE_EDGE_ANGLE_RAD) -> np.ndarray:
        """Edges (E, 2, 3) in m worth drawing: boundary edges (one triangle) and edges where the
        normals of the two triangles differ by more than ``angle_rad``."""
        faces = np.asarray(self.faces, dtype=np.int64)
        vertices = np.asarray(self.vertices, dtype=np.float64)
        if len(faces) == 0:
            return np.zeros((0, 2, 3))
        corners = vertices[faces]
        normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        half_edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        owner = np.tile(np.arange(len(faces)), 3)
        keys = np.sort(half_edges, axis=1)
        order = np.lexsort((keys[:, 1], keys[:, 0]))
        keys, owner = keys[order], owner[order]
        unique, start, count = np.unique(keys, axis=0, return_index=True, return_counts=True)
        drawn = count != 2                      # boundary (1) or non-manifold (> 2) edges
        pairs = np.flatnonzero(count == 2)
        cosine = np.einsum("ij,ij->i", normals[owner[start[pairs]]], normals[owner[start[pairs] + 1]])
        # two-sided walls: a face pair folded back on itself (cosine -1) is a thin plate's edge
        drawn[pairs] = np.abs(cosine) < math.cos(angle_rad)
        return vertices[unique[drawn]]


def plane_in_box(point, normal, box_min, box_max) -> DrawnMesh | None:
    """The convex polygon where a plane cuts an axis-aligned box, as a triangle fan (None if the
    plane misses the box)."""
    point, normal = np.asarray(point, float), np.asarray(normal, float)
    normal = normal / np.linalg.norm(normal)
    lo, hi = np.asarray(box_min, float), np.asarray(box_max, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    height = (corners - point) @ normal
    crossings = []
    for a in range(8):
        for b in range(a + 1, 8):
            if np.count_nonzero(corners[a] != corners[b]) != 1:
                continue                             # not a box edge
            if height[a] == 0.0:
                crossings.append(corners[a])
            if height[a] * height[b] < 0.0:
                fraction = height[a] / (height[a] - height[b])
                crossings.append(corners[a] + fraction * (corners[b] - corners[a]))
    if len(crossings) < 3:
        return None
    polygon = np.unique(np.round(np.array(crossings), 12), axis=0)
    if len(polygon) < 3:
        return None
    centre = polygon.mean(axis=0)
    u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    angle = np.arctan2((polygon - centre) @ v, (polygon - centre) @ u)
    polygon = polygon[np.argsort(angle)]
    faces = np.array([[0, i, i + 1] for i in range(1, len(polygon) - 1)], dtype=np.int64)
    return DrawnMesh("plane", polygon, faces)


@dataclass(frozen=True)
class ParticleFrame:
    """The particles of one snapshot (SI): positions (N, 3) m, radii (N,) m, velocities (N, 3)
    m/s, type ids (N,), ids (N,), at ``time`` s."""

    position: np.ndarray
    radius: np.ndarray
    type: np.ndarray
    id: np.ndarray
    velocity: np.ndarray
    time: float = 0.0
    step: int = 0
    name: str = ""

    @classmethod
    def from_data(cls, data: dict, name: str = "") -> ParticleFrame:
        """From a snapshot dict as :func:`tdem.read_snapshot` returns it (or the simulation's
        ``particles()``, where ``particle_id``/``type_id`` may stand for ``id``/``type``)."""
        position = np.asarray(data["position"], dtype=np.float64).reshape(-1, 3)
        n = len(position)
        ids = data.get("id", data.get("particle_id", np.arange(n)))
        types = data.get("type", data.get("type_id", np.zeros(n, dtype=np.int32)))
        velocity = data.get("velocity", np.zeros((n, 3)))
        return cls(position=position, radius=np.asarray(data["radius"], dtype=np.float64).reshape(-1),
                   type=np.asarray(types, dtype=np.int64).reshape(-1), id=np.asarray(ids).reshape(-1),
                   velocity=np.asarray(velocity, dtype=np.float64).reshape(-1, 3),
                   time=float(data.get("time", 0.0)), step=int(data.get("step", 0)), name=name)

    @property
    def count(self) -> int:
        return len(self.position)

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self.count == 0:
            return None
        return (self.position - self.radius[:, None]).min(axis=0), (self.position + self.radius[:, None]).max(axis=0)


@dataclass(frozen=True)
class TypeTable:
    """Particle types by id: names, each type's largest diameter (m; its one diameter when its size
    is fixed, as run.h5's ``/types/diameter``) and its smallest (m; ``smallest_diameters`` empty:
    every type has one size)."""

    names: tuple = ()
    diameters: tuple = ()
    smallest_diameters: tuple = ()

    def name(self, type_id: int) -> str:
        return self.names[type_id] if 0 <= type_id < len(self.names) else f"type {type_id}"

    def sizes(self, type_id: int) -> tuple[float, float]:
        """(smallest, largest) diameter of type ``type_id``, m (the type must be in the table)."""
        largest = self.diameters[type_id]
        return (self.smallest_diameters[type_id] if self.smallest_diameters else largest), largest

    def diameter_range(self) -> tuple[float, float] | None:
        """The smallest and the largest diameter of any type (m); None for a table without diameters."""
        if not self.diameters:
            return None
        sizes = [self.sizes(type_id) for type_id in range(len(self.diameters))]
        return min(low for low, _ in sizes), max(high for _, high in sizes)


@dataclass
class RunScene:
    """A run folder opened for rendering: types, walls, snapshot names, and the periodic sides of
    its domain (``periodic`` None: none)."""

    run_dir: Path
    types: TypeTable
    walls: list = field(default_factory=list)
    snapshot_names: list = field(default_factory=list)
    case_name: str = ""
    periodic: PeriodicBox | None = None

    @classmethod
    def open(cls, run_dir) -> RunScene:
        from tdem.io.packing import periodic_box_from_case, read_case, type_sizes_from_case
        from tdem.io.run_folder import RunFile

        run_dir = Path(run_dir)
        if not (run_dir / "run.h5").is_file():
            raise FileNotFoundError(f"{run_dir}: no run.h5 (not a run folder)")
        case = read_case(run_dir)
        with RunFile(run_dir) as run:
            type_names = run.type_names()
            largest = tuple(float(d) for d in run.type_diameters())
            walls = [DrawnMesh(name, vertices, faces) for name, (vertices, faces) in run.walls().items()]
            names = run.snapshot_names()
            case_name = run.case_name(run_dir.name)
        sizes = type_sizes_from_case(case)
        smallest = tuple(sizes[name].smallest if name in sizes else d for name, d in zip(type_names, largest))
        types = TypeTable(tuple(type_names), largest, smallest) if type_names else TypeTable()
        walls.extend(_plane_walls(case))
        return cls(run_dir=run_dir, types=types, walls=walls, snapshot_names=names, case_name=case_name,
                   periodic=periodic_box_from_case(case))

    def read(self, name: str) -> ParticleFrame:
        """Snapshot ``name`` (a 6-digit index, or ``"final"``)."""
        from tdem.io.run_folder import RunFile

        with RunFile(self.run_dir) as run:
            data = run.read(name, datasets=("id", "type", "radius", "position", "velocity"))
        data["time"] = float(data.get("time", 0.0))
        data["step"] = int(data.get("step", 0))
        return ParticleFrame.from_data(data, name=name)

    def frames(self):
        """The snapshots in order, one at a time (``/final`` when the run has no snapshots)."""
        names = self.snapshot_names or (["final"] if self.has_final() else [])
        for name in names:
            yield self.read(name)

    def has_final(self) -> bool:
        from tdem.io.run_folder import RunFile

        with RunFile(self.run_dir) as run:
            return run.has_final()

    def survey(self) -> tuple[tuple[np.ndarray, np.ndarray] | None, float]:
        """Bounds (m) of every particle as drawn over every snapshot (positions ± radii; along a
        periodic axis that a sphere reaches across, the periodic box: the sphere is cut at the
        face and its image reaches the opposite one) and the largest speed (m/s), read one
        snapshot at a time."""
        from tdem.io.run_folder import RunFile

        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        speed_max = 0.0
        with RunFile(self.run_dir) as run:
            groups = [run.group(name) for name in self.snapshot_names]
            if run.has_final():
                groups.append(run.group("final"))
            for group in groups:
                position, radius = group["position"][()], group["radius"][()]
                if len(position):
                    lo = np.minimum(lo, (position - radius[:, None]).min(axis=0))
                    hi = np.maximum(hi, (position + radius[:, None]).max(axis=0))
                    if "velocity" in group:
                        speed_max = max(speed_max, float(np.linalg.norm(group["velocity"][()], axis=1).max()))
        if not np.all(np.isfinite(lo)):
            return None, speed_max
        if self.periodic is not None:
            box_lo, box_hi = np.asarray(self.periodic.lo, float), np.asarray(self.periodic.hi, float)
            across = np.zeros(3, dtype=bool)
            across[list(self.periodic.axes)] = True
            across &= (lo < box_lo) | (hi > box_hi)
            lo, hi = np.where(across, box_lo, lo), np.where(across, box_hi, hi)
        return (lo, hi), speed_max


def _plane_walls(case: dict) -> list:
    """The plane walls of a run folder's case (as :func:`tdem.io.packing.read_case` reads
    it), cut to its simulation domain."""
    from tdem.io.packing import plane_walls_from_case

    simulation = case.get("simulation", {})
    if "domain_min" not in simulation or "domain_max" not in simulation:
        return []
    walls = []
    for wall in plane_walls_from_case(case):
        polygon = plane_in_box(wall.point, wall.normal, simulation["domain_min"], simulation["domain_max"])
        if polygon is not None:
            walls.append(DrawnMesh(wall.name, polygon.vertices, polygon.faces))
    return walls


def scene_bounds(walls, particle_bounds=None) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (m) of the walls and particles together; a unit box about the origin when empty."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for wall in walls:
        if len(wall.vertices):
            lo = np.minimum(lo, np.min(wall.vertices, axis=0))
            hi = np.maximum(hi, np.max(wall.vertices, axis=0))
    if particle_bounds is not None:
        lo = np.minimum(lo, particle_bounds[0])
        hi = np.maximum(hi, particle_bounds[1])
    if not np.all(np.isfinite(lo)):
        return np.full(3, -0.5), np.full(3, 0.5)
    return lo, hi
