"""Time the whole analysis of a large two-size packing in the Model A container.

    python bench/analysis_speed.py [--particles 60000] [--out DIR] [--stages]

The packing: large spheres on an fcc lattice with small ones in its octahedral holes (rock-salt
structure, small diameter (√2 − 1) D so that they touch), every centre displaced by a small random
amount so that the tessellation is as non-degenerate as a poured bed; it fills the Model A
container's cross-section (0.3 × 0.2 m) layer by layer. The run folder is written the way the tests
write theirs (``tests/lattices.py``: ``write_run``) and ``analyze_run`` is timed on it (and, with
``--stages``, its costly stages one by one).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/lattices.py

from lattices import DEFAULT_PARTICLES, write_bed_run  # noqa: E402

def time_stages(run_dir: Path) -> dict[str, float]:
    """Wall-clock seconds of the costly stages, each run on its own."""
    from tdem.analysis import contacts as cn
    from tdem.analysis.analyze import default_tessellation_domain
    from tdem.analysis.rdf import type_rdfs
    from tdem.analysis.regions import default_control_region
    from tdem.io.packing import read_run
    from tdem.analysis.voronoi import local_packing_density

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
    from tdem.analysis.analyze import analyze_run

    wall, cpu = time.perf_counter(), time.process_time()
    analyze_run(run_dir)
    return time.perf_counter() - wall, time.process_time() - cpu


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python bench/analysis_speed.py", description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=DEFAULT_PARTICLES)
    parser.add_argument("--out", metavar="DIR", help="run folder to write (default: a temporary one)")
    parser.add_argument("--stages", action="store_true", help="also time the costly stages one by one")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        run_dir = write_bed_run(Path(args.out or scratch) / "bed", args.particles)
        from tdem.io.packing import read_run
        print(f"{read_run(run_dir).packing.n} spheres in {run_dir}")
        if args.stages:
            for stage, value in time_stages(run_dir).items():
                print(f"{stage:28s} {value:7.2f} s")
        wall, cpu = time_analysis(run_dir)
        print(f"{'whole analyze_run':28s} {wall:7.2f} s wall, {cpu:.2f} s CPU")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
