"""Writing a scene's wall meshes as STL files (e.g. for a LIGGGHTS deck)."""

from __future__ import annotations

from pathlib import Path

from .models import model_meshes
from .stl import write_stl


def export_meshes_stl(meshes: dict, out_dir: str | Path, prefix: str = "") -> dict[str, Path]:
    """Write each mesh of ``meshes`` (name → mesh) to ``out_dir/<prefix><name>.stl`` (ASCII)."""
    out_dir = Path(out_dir)
    return {name: write_stl(mesh, out_dir / f"{prefix}{name}.stl") for name, mesh in meshes.items()}


def export_model_stls(model: str, out_dir: str | Path, **params) -> dict[str, Path]:
    """Write every wall of thesis model ``model`` (A–F) to ``out_dir/<name>.stl``; returns the
    paths by wall name (container, ramp_floor, ramp_side_walls, ramp_back_wall, disruptors)."""
    return export_meshes_stl(model_meshes(model, **params), out_dir)
