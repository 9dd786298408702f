"""What makes a triangle mesh fit to be a wall, in one place: welding (vertices closer than
:data:`WELD_TOLERANCE_M` are one vertex), degenerate triangles, and the list of a built mesh's
problems. The builders here and the simulator's wall loader (``tdem.case.wall_mesh.wall_mesh``) both use
it, so a mesh the builders call sound is one the simulator takes."""

from __future__ import annotations

import numpy as np
import trimesh

#: Vertices closer than this are the same vertex when a mesh is welded (m). Far below any
#: feature of the scenes (the smallest is a 2 mm semicircle segment) and far above round-off.
WELD_TOLERANCE_M = 1e-9

#: A triangle whose area is at most this fraction of its longest edge squared is degenerate
#: (a repeated vertex or three points on a line, to rounding); scale-free, so millimetre and
#: metre meshes are judged alike.
DEGENERATE_AREA_FRACTION = 1e-12


def weld(vertices, faces, tolerance: float = WELD_TOLERANCE_M) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than ``tolerance`` (m), chains of them included (a KD-tree's pairs
    joined by union-find, so no grid boundary splits two close vertices); each group keeps its
    first vertex, in their order. Returns (vertices m, faces) re-indexed."""
    from scipy.spatial import cKDTree

    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    representative = np.arange(len(vertices))

    def root(index):
        while representative[index] != index:
            index = representative[index]
        return index

    for i, j in sorted(cKDTree(vertices).query_pairs(tolerance)):
        root_i, root_j = root(i), root(j)
        representative[max(root_i, root_j)] = min(root_i, root_j)
    representative = np.array([root(index) for index in range(len(vertices))], dtype=np.int64)
    used, inverse = np.unique(representative, return_inverse=True)
    return vertices[used], inverse.reshape(-1)[faces]


def degenerate_faces(vertices, faces) -> np.ndarray:
    """Indices of the triangles with no area to speak of (:data:`DEGENERATE_AREA_FRACTION`)."""
    corners = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    longest = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)
    return np.nonzero(area <= DEGENERATE_AREA_FRACTION * longest ** 2)[0]


def mesh_problems(mesh: trimesh.Trimesh, *, require_watertight: bool = False) -> list[str]:
    """Everything wrong with ``mesh`` as a wall, one sentence each; empty when it is sound."""
    problems = []
    faces = np.asarray(mesh.faces)
    vertices = np.asarray(mesh.vertices)
    if len(faces) == 0:
        return ["mesh has no triangles"]
    if not np.isfinite(vertices).all():
        return ["mesh has non-finite vertex coordinates"]
    degenerate = degenerate_faces(vertices, faces)
    if degenerate.size:
        problems.append(f"{degenerate.size} degenerate (zero-area) triangle(s)")
    duplicates = len(vertices) - len(weld(vertices, faces)[0])
    if duplicates:
        problems.append(f"{duplicates} duplicate vertex/vertices (mesh not welded)")
    unreferenced = len(vertices) - len(np.unique(faces))
    if unreferenced:
        problems.append(f"{unreferenced} unreferenced vertex/vertices")
    if len(np.unique(np.sort(faces, axis=1), axis=0)) < len(faces):
        problems.append("duplicate triangles")
    if not mesh.is_winding_consistent:
        problems.append("inconsistent winding (or an edge shared by more than two triangles)")
    if require_watertight and not mesh.is_watertight:
        problems.append("mesh is not watertight")
    return problems
