"""The ``tdem`` command line. It parses arguments and calls the same Python API a notebook
uses; every failure ends with a one-line reason and a non-zero exit status."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from . import __version__
from .case import CaseError, case_path_for_model, load_case, parse_override


def _load(args) -> object:
    overrides = dict(parse_override(text) for text in (getattr(args, "set", None) or []))
    path = Path(args.case) if getattr(args, "case", None) else case_path_for_model(args.model)
    return load_case(path, overrides=overrides, quick=getattr(args, "quick", False))


def _command_check(args) -> int:
    from .model import build_model

    if (args.case is None) == (args.model is None):
        raise ValueError("tdem check: give a case file PATH or --model NAME (one of them)")
    case = _load(args)
    model = build_model(case)
    step = model.step
    print(f"case: {case.name} ({case.source})")
    counts = {name: 0 for name in model.type_names}
    for type_index in model.initial_type:
        counts[model.type_names[type_index]] += 1
    for insertion in case.insertions:
        counts[insertion.particle_type] += insertion.count
    print("particles: " + ", ".join(f"{name} {count}" for name, count in counts.items())
          + f" (total {sum(counts.values())})")
    for name, rayleigh in step.rayleigh_times.items():
        print(f"Rayleigh time T_R[{name}]: {rayleigh:.4g} s")
    law = "Hertz" if model.slots.normal == "hertz" else "Hooke"
    print(f"{law} contact time at {step.max_impact_speed:.3g} m/s: {step.hertz_time_min:.4g} s ({step.hertz_pair})")
    mode = f"auto, {case.simulation['rayleigh_fraction']} T_R" if step.automatic else "given"
    print(f"time step: {step.time_step:.4g} s ({mode}); dt/T_R = {step.rayleigh_fraction:.3f}; "
          f"{step.steps_per_contact:.1f} steps per {law} contact")
    print("contact slots compiled: " + ", ".join(model.slots.compiled)
          + (f"; cohesion reaches {model.slots.reach:.4g} m beyond contact" if model.slots.reach else ""))
    if model.slots.cohesion == "electrostatic":
        print(f"warning: Coulomb's force is cut off {model.slots.reach:.4g} m beyond contact "
              "([contact].cohesion_range): a truncated long-range force is an approximation "
              "(the charges beyond it are not felt); widen the range to check that it does not matter")
    n_steps = math.ceil(case.simulation["duration"] / step.time_step)
    print(f"steps for duration {case.simulation['duration']} s: {n_steps} "
          f"({n_steps * max(sum(counts.values()), 1):.3g} particle-steps)")
    if case.simulation["stiffness_scale"] != 1.0:
        print(f"stiffness_scale: Young's moduli multiplied by {case.simulation['stiffness_scale']}")
    print(f"plane walls: {len(case.plane_walls)}; neighbour skin {model.skin:.4g} m")
    if case.mesh_walls:
        print("mesh walls: " + ", ".join(f"{mesh.name} ({mesh.n_faces} triangles, {mesh.open_edges} open edges)"
                                         for mesh in case.mesh_walls))
    for wall in case.resolved["wall"]:
        builder = wall.get("builder", "")
        if builder.startswith("model_"):
            from .geometry.models import disruptor_complexity_mm

            params = wall.get("builder_params") or {}
            complexity = disruptor_complexity_mm(builder[len("model_"):], **params)
            print(f"disruptor complexity: {complexity:.1f} mm")
    for warning in step.warnings():
        print(f"warning: {warning}")
    return 0


def _command_simulate(args) -> int:
    from .runtime import init_taichi
    from .simulation import Simulation

    if args.resume:
        from .simulation import resume

        if args.quick:
            raise ValueError("--quick does not combine with --resume: a run resumes with the case it "
                             "was started with (its case.toml)")

        init_taichi(arch=args.arch, threads=args.threads)
        overrides = dict(parse_override(text) for text in (args.set or []))
        run_dir = resume(args.resume, overrides, progress=not args.quiet)
        if not args.no_analysis:
            _analyze_after_run(run_dir, quiet=args.quiet)
        print(run_dir)
        return 0
    case = _load(args)
    init_taichi(arch=args.arch, threads=args.threads)
    simulation = Simulation(case)
    for warning in simulation.model.step.warnings():
        print(f"warning: {warning}", file=sys.stderr)
    run_dir = simulation.run(args.out, progress=not args.quiet)
    if not args.no_analysis:
        _analyze_after_run(run_dir, quiet=args.quiet)
    print(run_dir)
    return 0


def _analyze_after_run(run_dir, quiet: bool):
    """analysis.json, report.md and plots of the final state; a failure here keeps the run."""
    try:
        from .analysis import analyze_run

        analyze_run(run_dir)
    except Exception as error:  # the run folder is complete already; say what to do next
        print(f"warning: analysis of {run_dir} failed ({type(error).__name__}: {error}); "
              f"the run is intact, retry with: tdem analyze {run_dir}", file=sys.stderr)
    else:
        if not quiet:
            print(f"analysis: {Path(run_dir) / 'report.md'}", file=sys.stderr)


def _command_analyze(args) -> int:
    from .analysis import analyze_run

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


def _command_compare(args) -> int:
    from .analysis import compare_runs

    print(compare_runs(args.run_dirs, recompute=args.recompute, out_dir=args.out))
    return 0


def _command_reproduce(args) -> int:
    from .reproduce import parse_models, reproduce
    from .runtime import init_taichi

    models = parse_models(args.models)
    overrides = dict(parse_override(text) for text in (args.set or []))
    init_taichi(arch=args.arch, threads=args.threads)
    result = reproduce(models, seeds=args.seeds, quick=args.quick, out_dir=args.out, overrides=overrides,
                       progress=not args.quiet)
    for outcome in result["runs"]:
        print(f"{outcome.run_dir}: {outcome.action}" + (f" ({outcome.message})" if outcome.message else ""))
    if result["comparison"] is not None:
        print(f"comparison: {result['comparison']}")
    return 0 if all(outcome.usable for outcome in result["runs"]) else 1


def _command_study(args) -> int:
    from . import study

    if args.study_kind == "timestep":
        from .runtime import init_taichi

        init_taichi()
        result = study.timestep_study(args.fractions or study.DEFAULT_FRACTIONS)
        out = Path(args.out)
    else:
        case = _load(args)  # validate before anything runs
        case_args = ["--case", args.case] if args.case else ["--model", args.model]
        case_args += ["--quick"] if args.quick else []
        for text in args.set or []:
            case_args += ["--set", text]
        out = Path(args.out or f"runs/study-{case.name}")
        result = study.stiffness_study(case_args, case.name, args.scales or study.DEFAULT_SCALES,
                                       args.seeds, out, args.threads, collect=args.collect)
    study.write(result, out)
    print(study.markdown(result))
    print(f"study: {out}/study.md, study.json, study.png")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tdem", description="Discrete element simulation of granular packing "
        "(Hertz-Mindlin spheres on Taichi kernels).")
    parser.add_argument("--version", action="version", version=f"tdem {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    def case_arguments(sub, allow_model=True):
        source = sub.add_mutually_exclusive_group(required=True)
        source.add_argument("--case", metavar="PATH", help="case file (TOML)")
        if allow_model:
            source.add_argument("--model", metavar="NAME", help="a thesis scene: A..F or zhang2001")
        sub.add_argument("--set", action="append", metavar="KEY=VALUE",
                         help="override one case key, e.g. simulation.duration=0.5 (repeatable)")
        sub.add_argument("--quick", action="store_true",
                         help="a small version of the scene: a tenth of every insertion's particles "
                              "(same rates), about a minute for a thesis scene")
        return source

    simulate = commands.add_parser("simulate", help="run a case and write a run folder")
    source = case_arguments(simulate)
    source.add_argument("--resume", metavar="RUN_DIR",
                        help="continue a run from its last complete state (--set may lengthen it)")
    simulate.add_argument("--out", metavar="DIR", help="run folder (default runs/<case>-<time>)")
    simulate.add_argument("--threads", type=int, default=None, help="CPU threads (default: all cores)")
    simulate.add_argument("--arch", choices=("cpu", "gpu"), default="cpu", help="Taichi backend")
    simulate.add_argument("--quiet", action="store_true", help="no progress lines")
    simulate.add_argument("--no-analysis", action="store_true",
                          help="skip analysis.json / report.md at the end (run `tdem analyze` later)")
    simulate.set_defaults(handler=_command_simulate)

    analyze = commands.add_parser("analyze", help="coordination, RDF, packing density, Voronoi, "
                                  "segregation of a run's final state")
    analyze.add_argument("run_dir", metavar="RUN_DIR")
    analyze.add_argument("--contact-tolerance", type=float, default=0.0,
                         help="contact when distance <= (r_i + r_j)(1 + tol); Zhang 2001 used 0.01")
    analyze.set_defaults(handler=_command_analyze)

    compare = commands.add_parser("compare", help="one table across runs, beside the thesis' tables")
    compare.add_argument("run_dirs", metavar="RUN_DIR", nargs="+")
    compare.add_argument("--recompute", action="store_true", help="re-analyse every run first")
    compare.add_argument("--out", metavar="DIR", help="also write compare.md, compare.json and plots/ there")
    compare.set_defaults(handler=_command_compare)

    reproduce = commands.add_parser("reproduce", help="run every thesis model (skipping finished runs, "
                                    "resuming interrupted ones), then compare them with the thesis (chapter 4)")
    reproduce.add_argument("--models", default="A-F", metavar="LIST", help="e.g. A-F (default), A,C,E or A-C,F")
    reproduce.add_argument("--seeds", type=int, default=1, metavar="N", help="runs per model, seeds 1..N (default 1)")
    reproduce.add_argument("--quick", action="store_true", help="the quick preset of each model (a tenth of the particles)")
    reproduce.add_argument("--out", default="runs/reproduce", metavar="DIR",
                           help="one run folder per model and seed, and compare.md (default runs/reproduce)")
    reproduce.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a case key in every run")
    reproduce.add_argument("--threads", type=int, default=None, help="CPU threads (default: all cores)")
    reproduce.add_argument("--arch", choices=("cpu", "gpu"), default="cpu", help="Taichi backend")
    reproduce.add_argument("--quiet", action="store_true", help="no progress lines")
    reproduce.set_defaults(handler=_command_reproduce)

    check = commands.add_parser("check", help="validate a case and print its time step and cost")
    check.add_argument("case", metavar="PATH", nargs="?", help="case file (TOML)")
    check.add_argument("--model", metavar="NAME", help="a thesis scene: A..F or zhang2001")
    check.add_argument("--set", action="append", metavar="KEY=VALUE")
    check.add_argument("--quick", action="store_true", help="check the quick preset of the case")
    check.set_defaults(handler=_command_check)

    study = commands.add_parser("study", help="error against run time: time step or stiffness sweep")
    studies = study.add_subparsers(dest="study_kind", metavar="KIND", required=True)
    timestep = studies.add_parser("timestep", help="sweep dt / T_R over the verification scenes "
                                  "(impacts, incline) and measure each against theory")
    timestep.add_argument("--fractions", type=float, nargs="+", default=None,
                          help="time steps as fractions of the Rayleigh time (default 0.01 ... 0.5)")
    timestep.add_argument("--out", metavar="DIR", default="runs/study-timestep")
    timestep.set_defaults(handler=_command_study)
    stiffness = studies.add_parser("stiffness", help="run a packing scene at several stiffness_scale "
                                   "values and seeds; deviations from the stiffest beside the seed spread")
    case_arguments(stiffness)
    stiffness.add_argument("--scales", type=float, nargs="+", default=None,
                           help="stiffness_scale values (default 1 0.1 0.01 0.001 0.0001)")
    stiffness.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    stiffness.add_argument("--threads", type=int, default=None)
    stiffness.add_argument("--out", metavar="DIR", default=None, help="default runs/study-<scene>")
    stiffness.add_argument("--collect", action="store_true",
                           help="run nothing: build the study from every finished run of the scene in --out "
                           "(runs started separately, e.g. one scale per machine)")
    stiffness.set_defaults(handler=_command_study)

    from .render.cli import add_export_target as add_vtk_export
    from .render.cli import add_render_command

    from .liggghts_cli import add_export_target as add_liggghts_export
    from .liggghts_cli import add_import_command

    add_render_command(commands)
    export = commands.add_parser("export", help="write a run or a case in another program's format")
    export_targets = export.add_subparsers(dest="export_format", metavar="FORMAT", required=True)
    add_vtk_export(export_targets)
    add_liggghts_export(export_targets)
    add_import_command(commands)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return args.handler(args)
    except CaseError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except (ValueError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except RuntimeError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
