"""Lattices with known answers and synthetic run folders, for the analysis tests and
``bench/analysis_speed.py`` (not part of the installed package). Lengths in m."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tdem.analysis.regions import THESIS_CONTAINER_MAX_XY_M, THESIS_CONTAINER_MIN_XY_M
from tdem.io.run_folder import RunWriter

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
    """A run folder holding one snapshot and ``/final`` of these particles (at rest), written
    by the solver's own writer (:class:`tdem.io.run_folder.RunWriter`). ``walls`` maps a wall
    name to ``(vertices (V,3), faces (F,3))``. Returns the path of ``run.h5``."""
    position = np.asarray(position, dtype=float).reshape(-1, 3)
    n = position.shape[0]
    if type_density is None:
        type_density = np.full(len(type_names), 2700.0)
    data = {"id": np.arange(n, dtype=np.int64),
            "type": np.array(np.broadcast_to(np.asarray(type_id, dtype=np.int32), (n,))),
            "radius": np.array(np.broadcast_to(np.asarray(radius, dtype=float), (n,))),
            "position": position, "velocity": np.zeros((n, 3)), "angular_velocity": np.zeros((n, 3))}
    writer = RunWriter(Path(run_dir), case_name, case_toml, type_names, type_diameter, type_density, walls)
    try:
        writer.snapshot(time_s, 0, data)
        writer.final(time_s, 0, data)
    finally:
        writer.close()
    return Path(run_dir) / "run.h5"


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


# A large two-size packing in the Model A container (bench/analysis_speed.py times its analysis).
OCTAHEDRAL_HOLE = np.array([0.5, 0.0, 0.0])  # fractional offset of fcc's octahedral holes
DEFAULT_PARTICLES = 60_000
DEFAULT_LARGE_DIAMETER_M = 0.008
JITTER_DIAMETERS = 0.01  # standard deviation of the random displacement, in large diameters
CONTAINER_HEIGHT_M = 0.4


def rock_salt_bed(n_particles: int, large_diameter_m: float = DEFAULT_LARGE_DIAMETER_M,
                  jitter_diameters: float = JITTER_DIAMETERS, seed: int = 0):
    """``n_particles`` spheres (about half large, half small) filling the Model A container's
    cross-section from the floor up. Returns (position (N,3) m, radius (N,) m, type id (N,),
    (large, small) diameters m)."""
    d_large = large_diameter_m
    d_small = (np.sqrt(2.0) - 1.0) * d_large
    cell = np.sqrt(2.0) * d_large
    lo = np.array([*THESIS_CONTAINER_MIN_XY_M, 0.0])
    width = np.array(THESIS_CONTAINER_MAX_XY_M) - np.array(THESIS_CONTAINER_MIN_XY_M)
    cells_xy = np.floor((width - d_large) / cell).astype(int)  # whole cells, a large sphere inside the walls
    per_layer = 2 * len(FCC_BASIS) * int(np.prod(cells_xy))
    layers = int(np.ceil(n_particles / per_layer))
    origin = lo + d_large / 2
    large = cubic_lattice_points(FCC_BASIS, cell, (*cells_xy, layers), origin)
    small = cubic_lattice_points(FCC_BASIS + OCTAHEDRAL_HOLE, cell, (*cells_xy, layers), origin)
    position = np.concatenate([large, small])
    position += np.random.default_rng(seed).normal(0.0, jitter_diameters * d_large, position.shape)
    type_id = np.r_[np.zeros(len(large), int), np.ones(len(small), int)]
    lowest = np.argsort(position[:, 2], kind="stable")[:n_particles]  # a partly filled top layer
    position, type_id = position[lowest], type_id[lowest]
    radius = np.where(type_id == 0, d_large / 2, d_small / 2)
    return position, radius, type_id, (d_large, d_small)


def write_bed_run(run_dir: Path, n_particles: int = DEFAULT_PARTICLES) -> Path:
    """A run folder (case ``model_A``, plane floor and the open container mesh) with the bed."""
    position, radius, type_id, diameters = rock_salt_bed(n_particles)
    lo = (*THESIS_CONTAINER_MIN_XY_M, 0.0)
    hi = (*THESIS_CONTAINER_MAX_XY_M, CONTAINER_HEIGHT_M)
    write_run(run_dir, position, radius, type_id, ["large", "small"], list(diameters), case_name="model_A",
              case_toml=MODEL_A_CASE_TOML, walls={"container": box_mesh(lo, hi)})
    return run_dir
