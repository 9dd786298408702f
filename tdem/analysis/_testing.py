"""Helpers for tests: lattices with known answers and a synthetic ``run.h5`` in the run-folder layout.

Lengths in m. The writer follows shared/spec/interfaces.md, so a test run folder reads exactly like a
solver's one.
"""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

FCC_BASIS = np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]])


def cubic_lattice_points(basis: np.ndarray, cell_m: float, n_cells: tuple[int, int, int],
                         origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Points of a cubic lattice with the given fractional ``basis``, n_cells per axis, cell edge in m."""
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in n_cells], indexing="ij"), -1).reshape(-1, 1, 3)
    return (np.asarray(origin) + cell_m * (idx + basis[None, :, :])).reshape(-1, 3)


def simple_cubic(diameter_m: float, n_cells: tuple[int, int, int], origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Touching spheres of one diameter on a simple cubic lattice (cell edge = diameter)."""
    return cubic_lattice_points(np.zeros((1, 3)), diameter_m, n_cells, origin)


def fcc(diameter_m: float, n_cells: tuple[int, int, int], origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Touching spheres on an fcc lattice: nearest-neighbour distance = diameter, cell a = √2 d."""
    return cubic_lattice_points(FCC_BASIS, np.sqrt(2.0) * diameter_m, n_cells, origin)


def cscl(large_diameter_m: float, n_cells: tuple[int, int, int], origin=(0.0, 0.0, 0.0)):
    """CsCl structure: large spheres on a simple cubic lattice touching along the edges (a = D),
    small spheres at the cube centres, touching the 8 large corners: d_small = (√3 − 1) D.

    Returns (large_centres, small_centres, small_diameter_m).
    """
    a = large_diameter_m
    large = cubic_lattice_points(np.zeros((1, 3)), a, n_cells, origin)
    small = cubic_lattice_points(np.full((1, 3), 0.5), a, n_cells, origin)
    return large, small, (np.sqrt(3.0) - 1.0) * a


def write_run(run_dir: str | Path, position, radius, type_id, type_names, type_diameter,
              type_density=None, case_name: str = "synthetic", case_toml: str = "",
              walls: dict | None = None, time_s: float = 0.0) -> Path:
    """Write ``run_dir/run.h5`` with ``/types``, ``/final`` (and one snapshot), ``/case``, ``/walls``.

    ``walls`` maps a wall name to ``(vertices (V,3), faces (F,3))``.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    position = np.asarray(position, dtype=float).reshape(-1, 3)
    n = position.shape[0]
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (n,))
    type_id = np.broadcast_to(np.asarray(type_id, dtype=np.int32), (n,))
    if type_density is None:
        type_density = np.full(len(type_names), 2700.0)
    path = run_dir / "run.h5"
    with h5py.File(path, "w") as f:
        f.attrs["tdem_version"] = "test"
        f.attrs["case_name"] = case_name
        f.attrs["created"] = datetime.now(timezone.utc).isoformat()
        f.create_group("case").attrs["toml"] = case_toml
        types = f.create_group("types")
        types.create_dataset("name", data=np.array(list(type_names), dtype=h5py.string_dtype()))
        types.create_dataset("diameter", data=np.asarray(type_diameter, dtype=float))
        types.create_dataset("density", data=np.asarray(type_density, dtype=float))
        for name, (vertices, faces) in (walls or {}).items():
            g = f.create_group(f"walls/{name}")
            g.create_dataset("vertices", data=np.asarray(vertices, dtype=float))
            g.create_dataset("faces", data=np.asarray(faces, dtype=np.int32))
        for group_name in ("snapshots/000000", "final"):
            g = f.create_group(group_name)
            g.attrs["time"] = float(time_s)
            g.attrs["step"] = 0
            g.create_dataset("id", data=np.arange(n, dtype=np.int64))
            g.create_dataset("type", data=np.asarray(type_id, dtype=np.int32))
            g.create_dataset("radius", data=np.asarray(radius, dtype=float))
            g.create_dataset("position", data=position)
            g.create_dataset("velocity", data=np.zeros((n, 3)))
            g.create_dataset("angular_velocity", data=np.zeros((n, 3)))
    return path


def box_mesh(lo, hi, open_top: bool = True):
    """Triangle mesh (vertices, faces) of an axis-aligned box, without its top face if ``open_top``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])])
    quads = [(0, 1, 3, 2), (0, 4, 5, 1), (1, 5, 7, 3), (3, 7, 6, 2), (2, 6, 4, 0)]  # floor and 4 sides
    if not open_top:
        quads.append((4, 6, 7, 5))
    faces = [f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))]
    return v, np.array(faces, dtype=np.int32)


# The case text of a synthetic Model A run folder: its name (so that reports put the thesis'
# Model A beside it) and a floor plane.
MODEL_A_CASE_TOML = """
name = "model_A"
[[wall]]
name = "floor"
plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0] }
material = "wall"
"""
