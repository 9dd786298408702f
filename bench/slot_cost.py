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

It prints the median ns per particle-step of each and, since the machine's speed drifts between
repeats, the median of the ratios taken within each repeat (variant / ``baseline`` and variant /
``default``, run next to each other) with their range.

    python bench/slot_cost.py                    # 3 repeats, 1 thread
    python bench/slot_cost.py --repeats 5 --threads 2 --baseline-rev 5e727d7
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BED = (23, 20)  # columns, layers: 10 580 spheres
STEPS = 2000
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

# Taichi started with the same options in both trees (the baseline's init_taichi predates
# fast_math = False), so only the kernels' code differs.
CHILD = """
import json, sys, time
sys.path.insert(0, {tree!r})
sys.path.insert(0, {tree!r} + '/tests')
from tdem.backend.taichi_api import ti
ti.init(arch=ti.cpu, default_fp=ti.f64, default_ip=ti.i32, cpu_max_num_threads={threads}, offline_cache=True,
        advanced_optimization=False, fast_math=False, log_level=ti.WARN, kernel_profiler=True)
import tdem.backend.runtime
tdem.backend.runtime._started = {{"arch": "cpu", "threads": {threads}, "debug": False, "kernel_profiler": True}}
from tdem.case import parse_case
from tdem.run.simulation import Simulation
from tdem.study.verification import ElasticMaterial
try:
    from scenes import lattice_bed_case
except ImportError:  # a tree from before tests/scenes.py
    from tdem.study.verification import lattice_bed_case
case = lattice_bed_case("fcc", columns={columns}, layers={layers}, diameter=0.01,
                        particle=ElasticMaterial(6e10, 0.25, 2500.0), wall=ElasticMaterial(6e10, 0.25, 2500.0),
                        restitution=0.3, friction=0.5, rayleigh_fraction=0.2)
contact, interaction = {contact!r}, {interaction!r}
if contact or interaction:
    raw = dict(case.resolved)
    raw["contact"] = {{**raw["contact"], **contact}}
    raw["interaction"] = [{{**entry, **interaction}} for entry in raw["interaction"]]
    case = parse_case(raw, source="<bed>")
sim = Simulation(case)
sim.advance({warmup})
ti.profiler.clear_kernel_profiler_info()
start = time.perf_counter()
sim.advance({steps})
elapsed = time.perf_counter() - start
profiler = ti.profiler.kernel_profiler.get_default_kernel_profiler()
profiler._update_records()
profiler._count_statistics()
# every kernel at its fastest call: what a step costs when nothing else takes the core
fastest_ms = sum(record.min_time * record.counter for record in profiler._statistical_results.values())
print(json.dumps({{"ns": 1e9 * elapsed / (sim.n_particles * {steps}),
                  "fastest_ns": 1e6 * fastest_ms / (sim.n_particles * {steps}),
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
            fastest = {name: [] for name in args.variants}
            compiled = {}
            for repeat in range(args.repeats):  # interleaved, so drifts hit every variant alike
                for name in args.variants:
                    result = run(baseline_tree if name == "baseline" else REPO, name, args.threads)
                    times[name].append(result["ns"])
                    fastest[name].append(result["fastest_ns"])
                    compiled[name] = result["compiled"]
                    print(f"  repeat {repeat + 1}: {name}: {result['ns']:.1f} ns/particle-step "
                          f"(kernels at their fastest: {result['fastest_ns']:.1f})", flush=True)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(baseline_tree)],
                           capture_output=True)
    def median(values):
        return sorted(values)[len(values) // 2]

    def paired(figures, name, reference):
        if reference not in figures:
            return "—"
        ratios = [a / b for a, b in zip(figures[name], figures[reference])]
        return f"{median(ratios):.3f} ({min(ratios):.2f}-{max(ratios):.2f})"

    print(f"\nfcc bed, {BED[0]}x{BED[0]}x{BED[1]} spheres, {STEPS} steps, {args.threads} thread(s), "
          f"{args.repeats} repeats; baseline = {args.baseline_rev}")
    for title, figures in (("wall time of the steps", times),
                           ("every kernel at its fastest call (Taichi's kernel profiler; robust to a "
                            "shared machine's drift)", fastest)):
        print(f"\n{title}")
        print(f"{'variant':<16} {'median ns/p-step':>17} {'/ baseline, paired':>20} {'/ default, paired':>20}  "
              "compiled slots")
        for name in args.variants:
            print(f"{name:<16} {median(figures[name]):>17.1f} {paired(figures, name, 'baseline'):>20} "
                  f"{paired(figures, name, 'default'):>20}  {', '.join(compiled[name]) or '(before slots)'}")


if __name__ == "__main__":
    main()
