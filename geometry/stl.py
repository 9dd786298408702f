"""Writing and reading wall meshes as STL.

ASCII STL by default: LIGGGHTS reads only ASCII STL, and trimesh writes each coordinate with
Python's shortest round-trip repr, so a round trip keeps float64 vertices exactly. Binary STL
stores float32 (about 3e-8 m of rounding at 0.5 m).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from .primitives import welded_mesh


def stl_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    """ASCII STL of the triangles ``faces`` (T, 3 vertex indices) of ``vertices`` (V, 3; m),
    every coordinate as it reads back exactly."""
    return trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces), process=False).export(
        file_type="stl_ascii")


def write_stl(mesh: trimesh.Trimesh, path: str | Path, ascii: bool = True) -> Path:
    """Write ``mesh`` to ``path`` as STL (ASCII unless ``ascii`` is False); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if ascii:
        path.write_text(stl_text(mesh.vertices, mesh.faces))
    else:
        path.write_bytes(mesh.export(file_type="stl"))
    return path


def read_stl(path: str | Path) -> trimesh.Trimesh:
    """Read an STL file (ASCII or binary) as a welded mesh (STL repeats each vertex per facet)."""
    raw = trimesh.load(Path(path), file_type="stl", force="mesh", process=False)
    return welded_mesh(raw.vertices, raw.faces)
