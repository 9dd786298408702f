"""``tdem study timestep|stiffness|sweep``: error against run time, and any case key swept."""
from __future__ import annotations

from pathlib import Path

from tdem.case import case_path_for_model, parse_override
from tdem.cli.common import (case_arguments, cluster_arguments, cluster_spec, load_from_args, seeds_argument,
                             seeds_from_args)


def add_command(commands):
    study = commands.add_parser("study", help="sweep a case key over values (scenes × values × seeds), or "
                                "error against run time: time step or stiffness")
    studies = study.add_subparsers(dest="study_kind", metavar="KIND", required=True)
    timestep = studies.add_parser("timestep", help="sweep dt / T_R over the verification scenes "
                                  "(impacts, incline) and measure each against theory")
    timestep.add_argument("--fractions", type=float, nargs="+", default=None,
                          help="time steps as fractions of the Rayleigh time (default 0.01 ... 0.5)")
    timestep.add_argument("--out", metavar="DIR", default="runs/study-timestep")
    timestep.set_defaults(handler=run)
    stiffness = studies.add_parser("stiffness", help="run a packing scene at several stiffness_scale "
                                   "values and seeds; deviations from the stiffest beside the seed spread")
    case_arguments(stiffness)
    stiffness.add_argument("--scales", type=float, nargs="+", default=None,
                           help="stiffness_scale values (default 1 0.1 0.01 0.001 0.0001)")
    seeds_argument(stiffness, "3")
    stiffness.add_argument("--out", metavar="DIR", default=None, help="default runs/study-<scene>")
    stiffness.add_argument("--collect", action="store_true",
                           help="run nothing: build the study from every finished run of the scene in --out "
                           "(runs started separately, e.g. one scale per machine)")
    stiffness.add_argument("--seeded-study", metavar="DIR", action="append", default=[],
                           help="with --collect: the scene's runs in a seeded study (tdem reproduce --out, or "
                           "its --publish copy) join the study at the stiffness their cases give, e.g. the "
                           "shipped setting's seeds (repeatable)")
    stiffness.add_argument("--arch", choices=("cpu", "gpu"), default="cpu", help="Taichi backend")
    cluster_arguments(stiffness)
    stiffness.set_defaults(handler=run)
    sweep = studies.add_parser("sweep", help="run scenes × values of one case key × seeds (reusing finished "
                               "runs, resuming interrupted ones); each quantity's change along the values with "
                               "tdem compare's verdict, and the thesis' conclusions at each value")
    sweep.add_argument("key", metavar="KEY", help="any key --set takes, e.g. interaction[0].friction, "
                       "simulation.stiffness_scale, insertion[1].rate")
    sweep.add_argument("--values", nargs="+", default=[], metavar="V",
                       help="the values, as --set reads them (numbers, true/false, quoted strings); the first is "
                       "the one changes are measured from (needed unless --collect)")
    scenes = sweep.add_argument_group("the scenes (one or more)")
    scenes.add_argument("--model", nargs="+", action="extend", default=[], metavar="NAME",
                        help="thesis scenes: A..F or zhang2001 (--model A F, or --model A --model F)")
    scenes.add_argument("--case", nargs="+", action="extend", default=[], metavar="PATH", help="case files (TOML)")
    sweep.add_argument("--quick", action="store_true", help="the quick variant of each scene")
    seeds_argument(sweep, "3")
    sweep.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a case key in every run")
    sweep.add_argument("--out", metavar="DIR", default=None, help="default runs/sweep-<KEY>")
    sweep.add_argument("--arch", choices=("cpu", "gpu"), default="cpu", help="Taichi backend")
    sweep.add_argument("--quiet", action="store_true", help="no progress lines")
    sweep.add_argument("--collect", action="store_true", help="run nothing: the summary of every finished run "
                       "in --out (runs started separately, or on other machines); no scene needed")
    sweep.add_argument("--publish", metavar="DIR", help="afterwards, a compact copy in DIR: each run's case, "
                       "analysis, log and final state, and the summary rebuilt from them (what docs/study/ holds)")
    cluster_arguments(sweep)
    sweep.set_defaults(handler=run)


def run(args) -> int:
    from tdem.study import report, stiffness

    if args.study_kind == "timestep":
        from tdem.backend.runtime import ensure_taichi
        from tdem.study.timestep import DEFAULT_FRACTIONS, timestep_study

        ensure_taichi()  # the running Taichi when called from Python, else the CPU with defaults
        result = timestep_study(args.fractions or DEFAULT_FRACTIONS)
        out = Path(args.out)
    elif args.study_kind == "sweep":
        return run_sweep(args)
    else:
        if args.seeded_study and not args.collect:
            raise ValueError("tdem study stiffness: --seeded-study joins finished runs and needs --collect")
        case = load_from_args(args)  # validate before anything runs
        path = Path(args.case) if args.case else case_path_for_model(args.model)
        out = Path(args.out or f"runs/study-{case.name}")
        cluster = cluster_spec(args)
        result = stiffness.stiffness_study((args.model and f"model {args.model}" or path.stem, path), case.name,
                                       args.scales or stiffness.DEFAULT_SCALES, seeds_from_args(args), out, args.quick,
                                       dict(parse_override(text) for text in args.set or []), args.collect,
                                       cluster, seeded_studies=args.seeded_study, arch=args.arch)
    report.write(result, out)
    print(report.markdown(result))
    print(f"study: {out}/study.md, study.json, study.png")
    return 0


def run_sweep(args) -> int:
    from tdem.study.report import markdown, write
    from tdem.study.rows import collect
    from tdem.study.sweep import publish, summarise, sweep

    key = args.key.strip()
    out = Path(args.out or f"runs/sweep-{key}")
    if args.collect:
        values, outcomes = collect(key, out)
        if not outcomes:
            raise ValueError(f"tdem study sweep --collect: no finished run in {out}/{key}=<value>/")
        result = summarise(key, values, outcomes)
        write(result, out)
    else:
        if not args.model and not args.case:
            raise ValueError("tdem study sweep: give the scenes: --model NAME ... and/or --case PATH ...")
        if not args.values:
            raise ValueError(f"tdem study sweep: give the values of {key}: --values V1 V2 ...")
        values = [parse_override(f"{key}={text}")[1] for text in args.values]
        if len(set(map(repr, values))) != len(values):
            raise ValueError(f"tdem study sweep: --values {' '.join(args.values)}: a value is given twice")
        scenes = [(f"model {name}", case_path_for_model(name)) for name in args.model]
        scenes += [(Path(path).stem, Path(path)) for path in args.case]
        result = sweep(key, values, scenes, seeds_from_args(args), args.quick,
                       dict(parse_override(text) for text in args.set or []), out, cluster_spec(args),
                       not args.quiet, args.arch)
    print(markdown(result))
    print(f"study: {out}/study.md, study.json, study.png")
    if args.publish:
        publish(key, out, Path(args.publish))
        print(f"published: {args.publish}")
    return 0 if not result["left_out"] else 1
