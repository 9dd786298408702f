"""Triangle-mesh walls on the host: loading, welding, checks and contact topology.

A wall mesh becomes a :class:`WallMesh`: welded vertices, faces, unit face normals, and for each
triangle which of its three edges and three vertices it *owns* (every shared edge and vertex is
owned by exactly one triangle, the lowest-numbered one), so that a sphere touching a shared edge
or vertex gets one contact, not one per triangle. Walls are two-sided (zero-thickness plates
work); open edges are fine.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# Vertices closer than this (m) are welded into one.
DEFAULT_WELD_TOLERANCE = 1e-9
# Triangles whose normals differ by less than this angle count as coplanar neighbours: their
# contacts with one sphere merge into one, and the contact history passes from one to the other
# when a sphere rolls across their seam (LIGGGHTS' fix mesh/surface "curvature" plays this role).
DEFAULT_CURVATURE_DEG = 5.0
# A triangle whose area is below this fraction of (longest edge)² is degenerate.
DEGENERATE_AREA_FRACTION = 1e-12


class MeshError(ValueError):
    """A mesh that cannot be used as a wall; the message says why."""


@dataclass(frozen=True)
class WallMesh:
    name: str
    material: str
    vertices: np.ndarray  # (V, 3) m
    faces: np.ndarray  # (F, 3) vertex indices
    normals: np.ndarray  # (F, 3) unit face normals (right-hand winding)
    owns_edge: np.ndarray  # (F, 3) bool: edge k = (v[k], v[k+1 mod 3])
    owns_vertex: np.ndarray  # (F, 3) bool
    open_edges: int  # edges with one triangle only (plates, open boxes)
    curvature_deg: float = DEFAULT_CURVATURE_DEG  # coplanar-neighbour tolerance, degrees

    @property
    def n_faces(self) -> int:
        return len(self.faces)


def weld(vertices: np.ndarray, faces: np.ndarray, tolerance: float = DEFAULT_WELD_TOLERANCE):
    """Merge vertices closer than ``tolerance`` (m); returns (vertices, faces) re-indexed."""
    from scipy.spatial import cKDTree

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    tree = cKDTree(vertices)
    representative = np.arange(len(vertices))
    for i, j in sorted(tree.query_pairs(tolerance)):
        root_i, root_j = representative[i], representative[j]
        while representative[root_i] != root_i:
            root_i = representative[root_i]
        while representative[root_j] != root_j:
            root_j = representative[root_j]
        representative[max(root_i, root_j)] = min(root_i, root_j)
    for index in range(len(representative)):
        root = index
        while representative[root] != root:
            root = representative[root]
        representative[index] = root
    used, inverse = np.unique(representative, return_inverse=True)
    return vertices[used], inverse[faces]


def check_triangles(name: str, vertices: np.ndarray, faces: np.ndarray):
    """Raise :class:`MeshError` for an empty mesh, non-finite coordinates or degenerate faces."""
    if len(faces) == 0:
        raise MeshError(f"mesh {name!r} has no triangles")
    if not np.all(np.isfinite(vertices)):
        raise MeshError(f"mesh {name!r} has non-finite vertex coordinates (NaN or inf)")
    corners = vertices[faces]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    longest = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)
    degenerate = np.nonzero(area <= DEGENERATE_AREA_FRACTION * longest ** 2)[0]
    if degenerate.size:
        raise MeshError(f"mesh {name!r} has {degenerate.size} degenerate (zero-area) triangles, "
                        f"e.g. triangle {degenerate[0]} with corners {corners[degenerate[0]].tolist()}")


def wall_mesh(name: str, material: str, vertices, faces,
              weld_tolerance: float = DEFAULT_WELD_TOLERANCE,
              curvature_deg: float = DEFAULT_CURVATURE_DEG) -> WallMesh:
    """Weld, check and build the contact topology of one wall mesh."""
    finite = np.all(np.isfinite(np.asarray(vertices, dtype=np.float64)), axis=1)
    if not np.all(finite):
        raise MeshError(f"mesh {name!r}: vertex {int(np.argmin(finite))} has a non-finite coordinate "
                        f"({int((~finite).sum())} such vertices)")
    vertices, faces = weld(vertices, faces, weld_tolerance)
    check_triangles(name, vertices, faces)
    corners = vertices[faces]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = cross / np.linalg.norm(cross, axis=1, keepdims=True)
    owns_edge = np.zeros(faces.shape, dtype=bool)
    edge_owner = {}
    edge_users = {}
    for face, (a, b, c) in enumerate(faces.tolist()):
        for k, edge in enumerate(((a, b), (b, c), (c, a))):
            key = (min(edge), max(edge))
            edge_users[key] = edge_users.get(key, 0) + 1
            if key not in edge_owner:
                edge_owner[key] = face
                owns_edge[face, k] = True
    owns_vertex = np.zeros(faces.shape, dtype=bool)
    vertex_owner = np.full(len(vertices), -1)
    for face, corner_ids in enumerate(faces.tolist()):
        for k, vertex in enumerate(corner_ids):
            if vertex_owner[vertex] < 0:
                vertex_owner[vertex] = face
                owns_vertex[face, k] = True
    open_edges = sum(1 for users in edge_users.values() if users == 1)
    return WallMesh(name, material, vertices, faces.astype(np.int32), normals, owns_edge, owns_vertex,
                    open_edges, curvature_deg)


def rotation_matrix(rotate_deg) -> np.ndarray:
    """Rotation by angles (degrees) about x, then y, then z (fixed axes)."""
    rx, ry, rz = (math.radians(angle) for angle in rotate_deg)
    about_x = np.array([[1, 0, 0], [0, math.cos(rx), -math.sin(rx)], [0, math.sin(rx), math.cos(rx)]])
    about_y = np.array([[math.cos(ry), 0, math.sin(ry)], [0, 1, 0], [-math.sin(ry), 0, math.cos(ry)]])
    about_z = np.array([[math.cos(rz), -math.sin(rz), 0], [math.sin(rz), math.cos(rz), 0], [0, 0, 1]])
    return about_z @ about_y @ about_x


def read_mesh_file(path: Path):
    """(vertices, faces) of an STL, OBJ or PLY file, read with trimesh."""
    import trimesh

    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as error:  # trimesh raises many kinds; report the file and the reason
        raise MeshError(f"cannot read mesh file {path}: not an STL, OBJ or PLY mesh that trimesh can read "
                        f"({type(error).__name__}: {error})") from None
    if not hasattr(loaded, "faces") or len(loaded.faces) == 0:
        raise MeshError(f"mesh file {path} holds no triangles")
    return np.asarray(loaded.vertices, dtype=np.float64), np.asarray(loaded.faces, dtype=np.int64)


def transformed(vertices, scale=1.0, rotate_deg=(0.0, 0.0, 0.0), translate=(0.0, 0.0, 0.0)):
    """Scale, then rotate (degrees about x, y, z), then translate (m)."""
    return (np.asarray(vertices) * scale) @ rotation_matrix(rotate_deg).T + np.asarray(translate)
