"""Speed per particle-step of a settled polydisperse bed against a monodisperse one (a benchmark,
not a test): issue 42's targets are ≥ 70 % of the monodisperse speed at a size ratio of 4 and
≥ 50 % at 10.

Each bed: PARTICLES spheres (ρ = 2500 kg/m³, E = 5 MPa, ν = 0.3, e = 0.3, μ = 0.5) poured by one
insertion stream into a box periodic along x and y with a floor, settled under gravity for
SETTLE_TIME, then STEPS steps timed. The polydisperse beds are lognormal by number with median
MEDIAN_DIAMETER, truncated to [median / √ratio, median · √ratio] (sigma = ln(ratio) / 4: the
bounds at ±2 sigma), so the largest sphere is ``ratio`` times the smallest; the monodisperse bed
has the median diameter. ``--shape binary``: two sizes instead, the median diameter and
``ratio`` times it, half the mass each (by number the large ones are 1 in 1 + ratio³): the case
where a neighbour grid sized by the large spheres costs the small ones most. ``--shape thesis``:
the thesis' mixture, the median diameter and ``ratio`` times it, three small to one large by
number (4200 and 1400 in Models A–F, where the ratio is 4). Each bed runs in its own process
(Taichi starts once per process).

    python bench/polydisperse.py                      # ratios 1 (monodisperse), 4 and 10, 1 thread
    python bench/polydisperse.py --ratios 1 4 --threads 2 --particles 8000
    python bench/polydisperse.py --shape binary --ratios 1 10
    python bench/polydisperse.py --shape thesis --ratios 1 4
"""
import argparse
import json
import math
import subprocess
import sys
import time

PARTICLES = 4000
MEDIAN_DIAMETER = 0.002  # m
SETTLE_TIME = 0.5  # s
STEPS = 2000
BOX_SIDE_DIAMETERS = 16  # the periodic box's side, in median diameters
SEED = 1


def bed_case(ratio: float, particles: int, shape: str = "lognormal"):
    """The bed of the module docstring, as a case."""
    from tdem.case import parse_case

    largest = MEDIAN_DIAMETER * (math.sqrt(ratio) if shape == "lognormal" else ratio)
    if shape == "binary":
        mean_volume = math.pi / 6.0 * MEDIAN_DIAMETER ** 3 * 2.0 / (1.0 + ratio ** -3)  # half the mass large
    elif shape == "thesis":
        mean_volume = math.pi / 6.0 * MEDIAN_DIAMETER ** 3 * (0.75 + 0.25 * ratio ** 3)
    else:
        mean_volume = math.pi / 6.0 * MEDIAN_DIAMETER ** 3 * math.exp(4.5 * (math.log(ratio) / 4.0) ** 2)
    # the box's side in median diameters (the thesis' mixture: in diameters of its mean volume, whose
    # spheres are mostly the large ones), and at least three cells of the largest (a period's minimum)
    typical = (6.0 * mean_volume / math.pi) ** (1.0 / 3.0) if shape == "thesis" else MEDIAN_DIAMETER
    side = max(BOX_SIDE_DIAMETERS * typical, 3.5 * largest)
    # the loose region the stream fills at once: about a fifth solid, spheres wholly inside
    height = particles * mean_volume / (0.2 * side * side) + 2.0 * largest
    if ratio == 1.0:
        diameter = MEDIAN_DIAMETER
    elif shape == "binary":
        diameter = {"distribution": "discrete", "diameters": [MEDIAN_DIAMETER, largest], "fractions": [0.5, 0.5],
                    "by": "mass"}
    elif shape == "thesis":
        diameter = {"distribution": "discrete", "diameters": [MEDIAN_DIAMETER, largest], "fractions": [0.75, 0.25]}
    else:
        diameter = {"distribution": "lognormal", "median": MEDIAN_DIAMETER, "sigma": math.log(ratio) / 4.0,
                    "min": MEDIAN_DIAMETER / math.sqrt(ratio), "max": largest}
    raw = {
        "simulation": {"name": f"polydisperse_{ratio:g}", "duration": SETTLE_TIME + 1.0, "seed": SEED,
                       "domain_min": [0.0, 0.0, 0.0], "domain_max": [side, side, height + 2.0 * largest],
                       "periodic": ["x", "y"]},
        "material": [{"name": "grain", "youngs_modulus": 5e6, "poisson_ratio": 0.3, "density": 2500.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.3, "friction": 0.5}],
        "particle_type": [{"name": "grain", "diameter": diameter, "material": "grain"}],
        "wall": [{"name": "floor", "material": "grain", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}],
        "insertion": [{"particle_type": "grain", "rate": 1e9, "count": particles,
                       "region": {"box_min": [0.0, 0.0, largest], "box_max": [side, side, height]}}],
    }
    return parse_case(raw, source=f"<polydisperse bed, ratio {ratio:g}>")


def measure(ratio: float, particles: int, threads: int, steps: int, shape: str) -> dict:
    from tdem.backend.runtime import init_taichi

    init_taichi(threads=threads)
    from tdem.run.simulation import Simulation

    sim = Simulation(bed_case(ratio, particles, shape))
    start = time.perf_counter()
    sim.advance(int(SETTLE_TIME / sim.time_step))
    settle = time.perf_counter() - start
    rebuilds = sim.neighbors.rebuilds
    kinetic = sim.kinetic_energy()
    start = time.perf_counter()
    sim.advance(steps)
    elapsed = time.perf_counter() - start
    n = sim.n_particles
    return {"ratio": ratio, "particles": n, "threads": threads, "steps": steps,
            "ns_per_particle_step": 1e9 * elapsed / (n * steps),
            "contacts_per_particle": sim.contacts_per_particle() / 2.0,
            "neighbours_per_particle": sim.neighbors.total_pairs / (2.0 * n),
            "rebuilds": sim.neighbors.rebuilds - rebuilds, "settle_seconds": settle,
            "settle_ns_per_particle_step": 1e9 * settle / (n * int(SETTLE_TIME / sim.time_step)),
            "kinetic_energy_J": kinetic, "time_step_s": sim.time_step}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ratios", type=float, nargs="+", default=[1.0, 4.0, 10.0])
    parser.add_argument("--particles", type=int, default=PARTICLES)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--steps", type=int, default=STEPS)
    parser.add_argument("--shape", default="lognormal", choices=["lognormal", "binary", "thesis"])
    parser.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        ratio, particles, threads, steps, shape = args.child
        print(json.dumps(measure(float(ratio), int(particles), int(threads), int(steps), shape)))
        return
    print(f"{'ratio':>5} {'particles':>9} {'ns/particle-step':>16} {'of ratio 1':>10} {'contacts/p':>10} "
          f"{'neighbours/p':>12} {'rebuilds':>8} {'pour ns/p-step':>14} {'pour s':>7} {'E_kin J':>9}")
    first = None
    for ratio in args.ratios:
        output = subprocess.run([sys.executable, __file__, "--child", str(ratio), str(args.particles),
                                 str(args.threads), str(args.steps), args.shape], capture_output=True, text=True,
                                check=True).stdout
        run = json.loads(output.strip().splitlines()[-1])
        first = first or run
        speed = first["ns_per_particle_step"] / run["ns_per_particle_step"]
        print(f"{ratio:>5g} {run['particles']:>9} {run['ns_per_particle_step']:>16.1f} {speed:>10.2f} "
              f"{run['contacts_per_particle']:>10.2f} {run['neighbours_per_particle']:>12.2f} {run['rebuilds']:>8} "
              f"{run['settle_ns_per_particle_step']:>14.1f} {run['settle_seconds']:>7.1f} "
              f"{run['kinetic_energy_J']:>9.2e}", flush=True)


if __name__ == "__main__":
    main()
