"""Parametric triangle-mesh primitives in SI units (metres).

Every builder returns a ``trimesh.Trimesh`` whose vertices are shared between its triangles
(welded), whose triangles have a consistent winding, and which has no degenerate triangle.
Walls that hold particles have their face normals pointing to the side the particles are on
(into a container, up from a floor); the closed box has outward normals.
Zero-thickness plates are two-sided: just triangles, no volume; their winding is still consistent.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import trimesh

from .mesh_checks import WELD_TOLERANCE_M, degenerate_faces, weld

#: A polygon or quad with a point farther than this off its plane is not flat (m).
PLANARITY_TOLERANCE_M = 1e3 * WELD_TOLERANCE_M
#: A polyline segment this short or shorter has no length to extrude (m).
SHORTEST_SEGMENT_M = 1e3 * WELD_TOLERANCE_M

#: Default bound on (panel height / panel width) for extruded plates and cylinder sides: taller
#: panels are split into bands so the triangles stay far from slivers.
DEFAULT_MAX_ASPECT_RATIO = 4.0

#: The names of the four walls of an open-top box, by the coordinate plane each lies in.
BOX_WALL_NAMES = ("x_min", "x_max", "y_min", "y_max")


def welded_mesh(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """A mesh from vertices and triangles, with coincident vertices merged (:func:`weld`).

    Raises ``ValueError`` if a triangle is degenerate (a repeated vertex or no area).
    """
    merged_vertices, merged_faces = weld(vertices, faces)
    degenerate = degenerate_faces(merged_vertices, merged_faces)
    if degenerate.size:
        raise ValueError(f"{degenerate.size} degenerate triangle(s) (a repeated vertex or no area), e.g. "
                         f"corners {merged_vertices[merged_faces[degenerate[0]]].tolist()}")
    mesh = trimesh.Trimesh(vertices=merged_vertices, faces=merged_faces, process=False)
    mesh.remove_unreferenced_vertices()
    return mesh


def merge_meshes(meshes: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    """One mesh holding all triangles of ``meshes``, welded where their vertices coincide."""
    vertices, faces, offset = [], [], 0
    for mesh in meshes:
        vertices.append(np.asarray(mesh.vertices))
        faces.append(np.asarray(mesh.faces) + offset)
        offset += len(mesh.vertices)
    return welded_mesh(np.vstack(vertices), np.vstack(faces))


def _triangle_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return np.cross(b - a, c - a)


def _orient_faces(vertices: np.ndarray, faces: np.ndarray, facing: np.ndarray) -> np.ndarray:
    """Flip the triangles whose normal points away from the direction ``facing``."""
    faces = np.array(faces, dtype=np.int64)
    flip = _triangle_normals(vertices, faces) @ np.asarray(facing, dtype=np.float64) < 0.0
    faces[flip] = faces[flip][:, ::-1]
    return faces


def _polygon_normal(points: np.ndarray) -> np.ndarray:
    """Unit normal of a planar polygon (Newell's method), right-handed with the point order."""
    nxt = np.roll(points, -1, axis=0)
    normal = np.cross(points, nxt).sum(axis=0)
    length = np.linalg.norm(normal)
    if length == 0.0:
        raise ValueError("polygon has no area")
    return normal / length


def _sound_fan(points: np.ndarray, apex: int, normal: np.ndarray) -> list[tuple[int, int, int]] | None:
    """The fan of triangles from corner ``apex``, or None where one of them is degenerate or
    turns against the polygon's ``normal`` (a corner where the polygon is not convex)."""
    n = len(points)
    faces = [(apex, (apex + k) % n, (apex + k + 1) % n) for k in range(1, n - 1)]
    if degenerate_faces(points, faces).size or np.any(_triangle_normals(points, np.array(faces)) @ normal <= 0.0):
        return None
    return faces


def convex_polygon_plate(points: Sequence[Sequence[float]]) -> trimesh.Trimesh:
    """A flat convex polygon (3-D points in order, collinear points allowed) as triangles.

    The face normals follow the point order by the right-hand rule. The polygon is fanned from
    a corner whose fan has no degenerate triangle, else from an added centre vertex.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 3:
        raise ValueError("a polygon needs at least 3 points")
    normal = _polygon_normal(points)
    off_plane = np.abs((points - points[0]) @ normal)
    if off_plane.max() > PLANARITY_TOLERANCE_M:
        raise ValueError(f"polygon is not planar (a point is {off_plane.max():.3g} m off its plane)")
    n = len(points)
    for apex in range(n):
        faces = _sound_fan(points, apex, normal)
        if faces is not None:
            return welded_mesh(points, faces)
    centre = points.mean(axis=0)
    vertices = np.vstack([points, centre])
    faces = [(n, k, (k + 1) % n) for k in range(n)]
    return welded_mesh(vertices, faces)


def quad_plate(
    corners: Sequence[Sequence[float]], facing: Sequence[float] | None = None
) -> trimesh.Trimesh:
    """A flat convex quadrilateral from its 4 corners (in order around it) as 2 triangles.

    It is split along its shorter diagonal. The normal follows the corner order by the
    right-hand rule, or points toward ``facing`` (a direction) when that is given.
    """
    corners = np.asarray(corners, dtype=np.float64)
    if corners.shape != (4, 3):
        raise ValueError(f"a quad needs 4 corners of 3 coordinates, got shape {corners.shape}")
    normal = _polygon_normal(corners)
    off_plane = np.abs((corners - corners[0]) @ normal)
    if off_plane.max() > PLANARITY_TOLERANCE_M:
        raise ValueError(f"quad is not planar (a corner is {off_plane.max():.3g} m off its plane)")
    for k in range(4):  # convex: every turn the same way as the polygon normal
        a, b, c = corners[k], corners[(k + 1) % 4], corners[(k + 2) % 4]
        if np.cross(b - a, c - b) @ normal <= 0.0:
            raise ValueError("quad corners must be in order around a convex quadrilateral")
    if np.linalg.norm(corners[2] - corners[0]) <= np.linalg.norm(corners[3] - corners[1]):
        faces = np.array([(0, 1, 2), (0, 2, 3)])
    else:
        faces = np.array([(0, 1, 3), (1, 2, 3)])
    if facing is not None:
        faces = _orient_faces(corners, faces, np.asarray(facing, dtype=np.float64))
    return welded_mesh(corners, faces)


def rectangle_plate(
    origin: Sequence[float], edge_u: Sequence[float], edge_v: Sequence[float]
) -> trimesh.Trimesh:
    """The rectangle (parallelogram) origin + a·edge_u + b·edge_v, a, b ∈ [0, 1]; normal u × v."""
    o, u, v = (np.asarray(p, dtype=np.float64) for p in (origin, edge_u, edge_v))
    return quad_plate([o, o + u, o + u + v, o + v])


def open_top_box(
    x_min: float,
    x_max: float,
    y_min: float,
    y_max: float,
    wall_heights: Mapping[str, float] | float,
    floor_z: float = 0.0,
) -> trimesh.Trimesh:
    """An open-top box container: a floor and four vertical walls, normals pointing inside.

    ``wall_heights`` gives each wall's height above the floor (m), by wall name
    ``x_min``, ``x_max``, ``y_min``, ``y_max`` (the plane the wall lies in), or one height for
    all four. Where two walls of different heights meet, the taller wall's corner edge carries a
    vertex at the lower wall's top, so the mesh is conforming (no T-junctions).
    """
    if not (x_max > x_min and y_max > y_min):
        raise ValueError("box needs x_max > x_min and y_max > y_min")
    if isinstance(wall_heights, (int, float)):
        heights = {name: float(wall_heights) for name in BOX_WALL_NAMES}
    else:
        unknown = set(wall_heights) - set(BOX_WALL_NAMES)
        missing = set(BOX_WALL_NAMES) - set(wall_heights)
        if unknown or missing:
            raise ValueError(
                f"wall_heights needs exactly the keys {BOX_WALL_NAMES}; "
                f"unknown {sorted(unknown)}, missing {sorted(missing)}"
            )
        heights = {name: float(h) for name, h in wall_heights.items()}
    if min(heights.values()) <= 0.0:
        raise ValueError("wall heights must be positive")

    # Footprint corners counter-clockwise seen from above, and the wall from each to the next.
    corners = [(x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max)]
    walls = ["y_min", "x_max", "y_max", "x_min"]
    centre = np.array([(x_min + x_max) / 2, (y_min + y_max) / 2, floor_z])

    parts = [
        quad_plate(
            [(x, y, floor_z) for x, y in corners], facing=(0.0, 0.0, 1.0)
        )
    ]
    for k, wall in enumerate(walls):
        a, b = corners[k], corners[(k + 1) % 4]
        h = heights[wall]
        h_before = heights[walls[(k - 1) % 4]]  # the wall meeting this one at corner a
        h_after = heights[walls[(k + 1) % 4]]  # ... and at corner b
        polygon = [(a[0], a[1], floor_z), (b[0], b[1], floor_z)]
        if h_after < h:
            polygon.append((b[0], b[1], floor_z + h_after))
        polygon += [(b[0], b[1], floor_z + h), (a[0], a[1], floor_z + h)]
        if h_before < h:
            polygon.append((a[0], a[1], floor_z + h_before))
        plate = convex_polygon_plate(polygon)
        mid = np.array([(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, floor_z])
        plate.faces = _orient_faces(plate.vertices, plate.faces, centre - mid)
        parts.append(plate)
    return merge_meshes(parts)


def closed_box(bounds_min: Sequence[float], bounds_max: Sequence[float]) -> trimesh.Trimesh:
    """A closed (watertight) axis-aligned box, 12 triangles, outward normals; for tests."""
    lo = np.asarray(bounds_min, dtype=np.float64)
    hi = np.asarray(bounds_max, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi > lo):
        raise ValueError("closed_box needs 3-D bounds with bounds_max > bounds_min")
    box = trimesh.creation.box(bounds=np.array([lo, hi]))
    mesh = welded_mesh(box.vertices, box.faces)
    mesh.fix_normals()  # outward for a closed volume
    return mesh


def _band_count(panel_height: float, panel_width: float, max_aspect_ratio: float | None) -> int:
    if max_aspect_ratio is None:
        return 1
    if max_aspect_ratio <= 0.0:
        raise ValueError("max_aspect_ratio must be positive (or None for one band)")
    return max(1, math.ceil(panel_height / (max_aspect_ratio * panel_width) - 1e-9))


def vertical_extrusion(
    base_points: Sequence[Sequence[float]],
    height: float,
    max_aspect_ratio: float | None = DEFAULT_MAX_ASPECT_RATIO,
) -> trimesh.Trimesh:
    """A zero-thickness, two-sided plate: a 3-D polyline swept straight up by ``height`` (m).

    Each polyline segment becomes a vertical panel; panels taller than ``max_aspect_ratio`` × the
    shortest segment are split into equal horizontal bands (``None``: one band).
    """
    base = np.asarray(base_points, dtype=np.float64).reshape(-1, 3)
    if len(base) < 2:
        raise ValueError("a polyline needs at least 2 points")
    if height <= 0.0:
        raise ValueError("extrusion height must be positive")
    segment_lengths = np.linalg.norm(np.diff(base, axis=0), axis=1)
    if segment_lengths.min() <= SHORTEST_SEGMENT_M:
        raise ValueError("polyline has a zero-length segment")
    bands = _band_count(height, float(segment_lengths.min()), max_aspect_ratio)
    n = len(base)
    lift = np.array([0.0, 0.0, height])
    vertices = np.vstack([base + lift * (k / bands) for k in range(bands + 1)])
    faces = []
    for k in range(bands):
        for i in range(n - 1):
            lo0, lo1 = k * n + i, k * n + i + 1
            hi0, hi1 = lo0 + n, lo1 + n
            faces += [(lo0, lo1, hi1), (lo0, hi1, hi0)]
    return welded_mesh(vertices, faces)


def horizontal_polyline_plate(
    xy_points: Sequence[Sequence[float]],
    base_z: float,
    height: float,
    max_aspect_ratio: float | None = DEFAULT_MAX_ASPECT_RATIO,
) -> trimesh.Trimesh:
    """A vertical plate standing on the plane z = ``base_z`` along a polyline of (x, y) points."""
    xy = np.asarray(xy_points, dtype=np.float64).reshape(-1, 2)
    base = np.column_stack([xy, np.full(len(xy), float(base_z))])
    return vertical_extrusion(base, height, max_aspect_ratio)


def vertical_cylinder(
    radius: float,
    height: float,
    segments: int = 64,
    base_center: Sequence[float] = (0.0, 0.0, 0.0),
    cap_bottom: bool = True,
    cap_top: bool = False,
    normals_inward: bool = True,
    max_aspect_ratio: float | None = DEFAULT_MAX_ASPECT_RATIO,
) -> trimesh.Trimesh:
    """A vertical cylinder (axis z) of ``segments`` flat side panels, capped or open at each end.

    The rim vertices lie on the circle of ``radius`` (the panels' mid-lines are at
    radius·cos(π/segments)). Caps are fans from a centre vertex. Normals point inward (a
    container) unless ``normals_inward`` is False; a cylinder with both caps is watertight.
    """
    if radius <= 0.0 or height <= 0.0:
        raise ValueError("cylinder radius and height must be positive")
    if segments < 3:
        raise ValueError("a cylinder needs at least 3 segments")
    centre = np.asarray(base_center, dtype=np.float64)
    angles = 2.0 * np.pi * np.arange(segments) / segments
    ring = np.column_stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(segments)])
    panel_width = 2.0 * radius * math.sin(math.pi / segments)
    bands = _band_count(height, panel_width, max_aspect_ratio)
    vertices = [centre + ring + (0.0, 0.0, height * k / bands) for k in range(bands + 1)]
    vertices = np.vstack(vertices)
    faces = []
    for k in range(bands):  # counter-clockwise seen from above: these normals point outward
        for i in range(segments):
            lo0, lo1 = k * segments + i, k * segments + (i + 1) % segments
            hi0, hi1 = lo0 + segments, lo1 + segments
            faces += [(lo0, lo1, hi1), (lo0, hi1, hi0)]
    extra = []
    if cap_bottom:
        bottom = len(vertices) + len(extra)
        extra.append(centre)
        faces += [(bottom, (i + 1) % segments, i) for i in range(segments)]  # normal −z
    if cap_top:
        top = len(vertices) + len(extra)
        extra.append(centre + (0.0, 0.0, height))
        first = bands * segments
        faces += [(top, first + i, first + (i + 1) % segments) for i in range(segments)]  # +z
    if extra:
        vertices = np.vstack([vertices, np.array(extra)])
    faces = np.array(faces, dtype=np.int64)
    if normals_inward:
        faces = faces[:, ::-1]
    return welded_mesh(vertices, faces)
