"""Time the whole analysis of a large two-size packing in the Model A container.

    python -m tdem.analysis.benchmark [--particles 60000] [--out DIR] [--stages]

The packing: large spheres on an fcc lattice with small ones in its octahedral holes (rock-salt
structure, small diameter (√2 − 1) D so that they touch), every centre displaced by a small random
amount so that the tessellation is as non-degenerate as a poured bed; it fills the Model A
container's cross-section (0.3 × 0.2 m) layer by layer. The run folder is written the way the tests
write theirs (:func:`._testing.write_run`) and ``analyze_run`` is timed on it (and, with
``--stages``, its costly stages one by one).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from ._testing import FCC_BASIS, MODEL_A_CASE_TOML, box_mesh, cubic_lattice_points, write_run
from .regions import THESIS_CONTAINER_MAX_XY_M, THESIS_CONTAINER_MIN_XY_M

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


def time_stages(run_dir: Path) -> dict[str, float]:
    """Wall-clock seconds of the costly stages, each run on its own."""
    from . import contacts as cn
    from .analyze import default_tessellation_domain
    from .rdf import type_rdfs
    from .regions import default_control_region
    from .runfile import read_run
    from .voronoi import local_packing_density

    seconds = {}
    start = time.perf_counter()
    run = read_run(run_dir)
    packing = run.packing
    seconds["read run.h5"] = time.perf_counter() - start
    start = time.perf_counter()
    cn.contact_pairs(packing.position, packing.radius)
    cn.wall_contacts(packing.position, packing.radius, run.plane_walls, run.mesh_walls)
    seconds["contacts (spheres, walls)"] = time.perf_counter() - start
    start = time.perf_counter()
    local_packing_density(packing, default_tessellation_domain(run.case_name, run))
    seconds["radical tessellation"] = time.perf_counter() - start
    start = time.perf_counter()
    type_rdfs(packing, default_control_region(run.case_name, packing)[0])
    seconds["RDFs (2 types, 2 pairs)"] = time.perf_counter() - start
    return seconds


def time_analysis(run_dir: Path) -> tuple[float, float]:
    """(wall-clock s, CPU s of this process) of the whole ``analyze_run``, files and plots included.
    The analysis runs on one core, so on an idle machine the two agree; under load the CPU time is
    the steadier measure."""
    from .analyze import analyze_run

    wall, cpu = time.perf_counter(), time.process_time()
    analyze_run(run_dir)
    return time.perf_counter() - wall, time.process_time() - cpu


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tdem.analysis.benchmark", description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=DEFAULT_PARTICLES)
    parser.add_argument("--out", metavar="DIR", help="run folder to write (default: a temporary one)")
    parser.add_argument("--stages", action="store_true", help="also time the costly stages one by one")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        run_dir = write_bed_run(Path(args.out or scratch) / "bed", args.particles)
        from .runfile import read_run
        print(f"{read_run(run_dir).packing.n} spheres in {run_dir}")
        if args.stages:
            for stage, value in time_stages(run_dir).items():
                print(f"{stage:28s} {value:7.2f} s")
        wall, cpu = time_analysis(run_dir)
        print(f"{'whole analyze_run':28s} {wall:7.2f} s wall, {cpu:.2f} s CPU")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
