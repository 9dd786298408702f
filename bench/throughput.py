"""Throughput of the stepping loop on a settled dense bed (a benchmark, not a test).

Bed: fcc lattice of monosized spheres (d = 10 mm, E = 60 GPa, ν = 0.25, e = 0.3, μ = 0.5,
ρ = 2500 kg/m³) resting under gravity in a box of five plane walls; each sphere presses on 4
below and 4 above (4 contacts per particle, counted once per pair) and has 4 more neighbours
in its layer at zero overlap. After a warm-up (compilation, elastic sag), STEPS steps at 0.2 T_R
are timed. Each (size, threads) runs in its own process, since Taichi starts once per process.

    python bench/throughput.py                 # 10k, 50k and 200k (--sizes also takes 2000, 5000), 1 and 2 threads
    python bench/throughput.py --sizes 10000 --threads 2 --repeats 3 --walls plane mesh
    python bench/throughput.py --arch gpu --sizes 50000 200000 --threads 1   # CUDA
"""
import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/scenes.py: the shared scenes

STEPS = 2000
WARMUP_STEPS = 300
# (particles wanted) -> (columns, layers) of the fcc bed
BEDS = {2000: (10, 20), 5000: (16, 20), 10000: (23, 20), 50000: (40, 32), 200000: (63, 51)}


def bed_case(columns: int, layers: int, walls: str = "plane"):
    """The benchmark's fcc bed of ``columns``² × ``layers`` spheres (the module docstring)."""
    from tdem.study.verification import ElasticMaterial
    from scenes import lattice_bed_case

    return lattice_bed_case("fcc", columns=columns, layers=layers, diameter=0.01,
                            particle=ElasticMaterial(6e10, 0.25, 2500.0), wall=ElasticMaterial(6e10, 0.25, 2500.0),
                            restitution=0.3, friction=0.5, rayleigh_fraction=0.2, walls=walls)


def measure(size: int, threads: int, steps: int, walls: str, arch: str = "cpu") -> dict:
    from tdem.backend.runtime import init_taichi

    init_taichi(arch=arch, threads=threads if arch == "cpu" else None)
    from tdem.run.simulation import Simulation

    case = bed_case(*BEDS[size], walls=walls)
    start = time.perf_counter()
    sim = Simulation(case)
    sim.advance(WARMUP_STEPS)
    setup = time.perf_counter() - start
    rebuilds = sim.neighbors.rebuilds
    start = time.perf_counter()
    sim.advance(steps)
    elapsed = time.perf_counter() - start
    n = sim.n_particles
    return {"particles": n, "threads": threads, "walls": walls, "steps": steps, "seconds": elapsed,
            "ns_per_particle_step": 1e9 * elapsed / (n * steps),
            "contacts_per_particle": sim.contacts_per_particle() / 2.0,  # each pair once
            "neighbours_per_particle": sim.neighbors.total_pairs / (2.0 * n),
            "rebuilds": sim.neighbors.rebuilds - rebuilds, "setup_seconds": setup,
            "serial_path": sim.serial, "arch": arch}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[10000, 50000, 200000], choices=sorted(BEDS))
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--steps", type=int, default=STEPS)
    parser.add_argument("--repeats", type=int, default=1, help="processes per configuration (median)")
    parser.add_argument("--walls", nargs="+", default=["plane"], choices=["plane", "mesh"],
                        help="the box as plane walls or as a triangle mesh")
    parser.add_argument("--arch", default="cpu", choices=["cpu", "gpu"], help="Taichi backend (gpu: threads unused)")
    parser.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        size, threads, steps, walls, arch = args.child
        print(json.dumps(measure(int(size), int(threads), int(steps), walls, arch)))
        return
    print(f"{'walls':>5} {'particles':>9} {'threads':>7} {'ns/particle-step':>17} {'contacts/p':>10} "
          f"{'neighbours/p':>12} {'rebuilds':>8} {'setup s':>8}")
    for walls, size, threads in [(w, n, t) for n in args.sizes for t in args.threads for w in args.walls]:
        runs = []
        for _ in range(args.repeats):
            output = subprocess.run([sys.executable, __file__, "--child", str(size), str(threads),
                                     str(args.steps), walls, args.arch],
                                    capture_output=True, text=True, check=True).stdout
            runs.append(json.loads(output.strip().splitlines()[-1]))
        runs.sort(key=lambda run: run["ns_per_particle_step"])
        median = runs[len(runs) // 2]
        print(f"{walls:>5} {median['particles']:>9} {threads:>7} {median['ns_per_particle_step']:>17.1f} "
              f"{median['contacts_per_particle']:>10.2f} {median['neighbours_per_particle']:>12.2f} "
              f"{median['rebuilds']:>8} {median['setup_seconds']:>8.1f}", flush=True)


if __name__ == "__main__":
    main()
