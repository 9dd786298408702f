"""Checks that a wall mesh is fit for contact: welded, consistently wound, no degenerate triangles."""

from __future__ import annotations

import numpy as np
import trimesh

from .primitives import DEGENERATE_AREA_M2, WELD_TOLERANCE_M


def mesh_problems(mesh: trimesh.Trimesh, *, require_watertight: bool = False) -> list[str]:
    """Everything wrong with ``mesh`` as a wall, one sentence each; empty when it is sound."""
    problems = []
    faces = np.asarray(mesh.faces)
    vertices = np.asarray(mesh.vertices)
    if len(faces) == 0:
        return ["mesh has no triangles"]
    if not np.isfinite(vertices).all():
        problems.append("mesh has non-finite vertex coordinates")
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    if repeated.any():
        problems.append(f"{int(repeated.sum())} triangle(s) repeat a vertex")
    small = mesh.area_faces < DEGENERATE_AREA_M2
    if small.any():
        problems.append(f"{int(small.sum())} triangle(s) with area below {DEGENERATE_AREA_M2} m²")
    keys = np.round(vertices / WELD_TOLERANCE_M).astype(np.int64)
    n_distinct = len(np.unique(keys, axis=0))
    if n_distinct < len(vertices):
        problems.append(f"{len(vertices) - n_distinct} duplicate vertex/vertices (mesh not welded)")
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
