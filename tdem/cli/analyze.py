"""``tdem analyze`` (one run) and ``tdem compare`` (runs beside the thesis' tables)."""
from __future__ import annotations

from pathlib import Path


def add_command(commands):
    analyze = commands.add_parser("analyze", help="coordination, RDF, packing density, Voronoi, "
                                  "segregation of a run's final state")
    analyze.add_argument("run_dir", metavar="RUN_DIR")
    analyze.add_argument("--contact-tolerance", type=float, default=0.0,
                         help="contact when distance <= (r_i + r_j)(1 + tol); Zhang 2001 used 0.01")
    analyze.set_defaults(handler=run_analyze)

    compare = commands.add_parser("compare", help="one table across runs, beside the thesis' tables")
    compare.add_argument("run_dirs", metavar="RUN_DIR", nargs="+")
    compare.add_argument("--recompute", action="store_true", help="re-analyse every run first")
    compare.add_argument("--out", metavar="DIR", help="also write compare.md, compare.json and plots/ there")
    compare.set_defaults(handler=run_compare)


def run_analyze(args) -> int:
    from tdem.analysis import analyze_run

    result = analyze_run(args.run_dir, contact_tolerance=args.contact_tolerance)
    coordination = result["coordination"]
    density = result["packing_density"]
    global_density = density["global"]
    density_text = (f"packing density {global_density:.4f}" if global_density is not None
                    else f"no packing density ({density.get('control_region_choice', 'no control region')})")
    print(f"{args.run_dir}: {result['n_particles']['all']} particles, mean CN {coordination['all']:.3f} "
          f"(contact tolerance {coordination['contact_tolerance']}), {density_text}")
    print(f"wrote {Path(args.run_dir) / 'analysis.json'}, report.md, plots/")
    return 0


def run_compare(args) -> int:
    from tdem.analysis import compare_runs

    print(compare_runs(args.run_dirs, recompute=args.recompute, out_dir=args.out))
    return 0
