"""What the optional contact slots cost, and proof that an unused one costs nothing (a benchmark).

The settled fcc bed of ``bench/throughput.py`` (10 000 spheres, plane walls) is stepped in
separate processes, interleaved, with these contact settings:

- ``baseline``: the same bed in a tree checked out at ``--baseline-rev`` (default: the commit
  before the rolling and cohesion slots existed), i.e. a build without those slots at all;
- ``default``: this tree, [contact] as shipped (rolling none, cohesion none);
- ``cdt, mu_r = 0``: rolling = "cdt" asked for, every μ_r 0: the slot is left out;
- ``cdt``, ``epsd``: rolling resistance μ_r = 0.1 (EPSD with viscous damping 0.3);
- ``van der Waals``: A = 1e-20 J (reach 12.6 nm: the neighbour cut-off barely grows);
- ``hooke``: the linear normal law.

It prints the median ns per particle-step of each and its ratio to ``baseline`` and ``default``.

    python bench/slot_cost.py                    # 3 repeats, 1 thread
    python bench/slot_cost.py --repeats 5 --threads 2 --baseline-rev 5e727d7
"""
import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BED = (23, 20)  # columns, layers: 10 580 spheres
STEPS = 1000
WARMUP_STEPS = 300
# the commit before the rolling / cohesion / Hooke slots (issue 11)
DEFAULT_BASELINE_REV = "5e727d7"
VARIANTS = {
    "baseline": ({}, {}),
    "default": ({}, {}),
    "cdt, mu_r = 0": ({"rolling": "cdt"}, {}),
    "cdt": ({"rolling": "cdt"}, {"rolling_friction": 0.1}),
    "epsd": ({"rolling": "epsd"}, {"rolling_friction": 0.1, "rolling_viscous_damping": 0.3}),
    "van der Waals": ({"cohesion": "van_der_waals"}, {"hamaker_constant": 1e-20}),
    "hooke": ({"model": "hooke"}, {}),
}

CHILD = """
import json, sys, time
sys.path.insert(0, {tree!r})
from tdem.runtime import init_taichi
init_taichi(threads={threads})
from tdem.case import parse_case
from tdem.simulation import Simulation
from tdem.verification import Material, lattice_bed_case
case = lattice_bed_case("fcc", columns={columns}, layers={layers}, diameter=0.01,
                        particle=Material(6e10, 0.25, 2500.0), wall=Material(6e10, 0.25, 2500.0),
                        restitution=0.3, friction=0.5, rayleigh_fraction=0.2)
contact, interaction = {contact!r}, {interaction!r}
if contact or interaction:
    raw = dict(case.resolved)
    raw["contact"] = {{**raw["contact"], **contact}}
    raw["interaction"] = [{{**entry, **interaction}} for entry in raw["interaction"]]
    case = parse_case(raw, source="<bed>")
sim = Simulation(case)
sim.advance({warmup})
start = time.perf_counter()
sim.advance({steps})
elapsed = time.perf_counter() - start
print(json.dumps({{"ns": 1e9 * elapsed / (sim.n_particles * {steps}),
                  "compiled": list(getattr(sim, "slots", None).compiled) if hasattr(sim, "slots") else []}}))
"""


def run(tree: Path, name: str, threads: int) -> dict:
    contact, interaction = VARIANTS[name]
    code = CHILD.format(tree=str(tree), threads=threads, columns=BED[0], layers=BED[1], contact=contact,
                        interaction=interaction, warmup=WARMUP_STEPS, steps=STEPS)
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                            cwd=tree).stdout
    return json.loads(output.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--baseline-rev", default=DEFAULT_BASELINE_REV)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        baseline_tree = Path(scratch) / "baseline"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(baseline_tree),
                        args.baseline_rev], check=True, capture_output=True)
        try:
            times = {name: [] for name in args.variants}
            compiled = {}
            for repeat in range(args.repeats):  # interleaved, so drifts hit every variant alike
                for name in args.variants:
                    result = run(baseline_tree if name == "baseline" else REPO, name, args.threads)
                    times[name].append(result["ns"])
                    compiled[name] = result["compiled"]
                    print(f"  repeat {repeat + 1}: {name}: {result['ns']:.1f} ns/particle-step", flush=True)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(baseline_tree)],
                           capture_output=True)
    median = {name: sorted(values)[len(values) // 2] for name, values in times.items()}
    print(f"\nfcc bed, {BED[0]}x{BED[0]}x{BED[1]} spheres, {STEPS} steps, {args.threads} thread(s), "
          f"median of {args.repeats}; baseline = {args.baseline_rev}")
    print(f"{'variant':<16} {'ns/particle-step':>17} {'spread':>8} {'/ baseline':>10} {'/ default':>10}  compiled slots")
    for name in args.variants:
        spread = (max(times[name]) - min(times[name])) / median[name]
        versus_baseline = median[name] / median["baseline"] if "baseline" in median else float("nan")
        versus_default = median[name] / median["default"] if "default" in median else float("nan")
        print(f"{name:<16} {median[name]:>17.1f} {100 * spread:>7.1f}% {versus_baseline:>10.3f} "
              f"{versus_default:>10.3f}  {', '.join(compiled[name]) or '(before slots)'}")


if __name__ == "__main__":
    main()
