"""``tdem study timestep|stiffness``: error against run time."""
from __future__ import annotations

from pathlib import Path

from .common import case_arguments, cluster_arguments, cluster_spec, load_from_args, seeds_argument, seeds_from_args


def add_command(commands):
    study = commands.add_parser("study", help="error against run time: time step or stiffness sweep")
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
    cluster_arguments(stiffness)
    stiffness.set_defaults(handler=run)


def run(args) -> int:
    from .. import study

    if args.study_kind == "timestep":
        from ..runtime import ensure_taichi

        ensure_taichi()  # the running Taichi when called from Python, else the CPU with defaults
        result = study.timestep_study(args.fractions or study.DEFAULT_FRACTIONS)
        out = Path(args.out)
    else:
        if args.seeded_study and not args.collect:
            raise ValueError("tdem study stiffness: --seeded-study joins finished runs and needs --collect")
        case = load_from_args(args)  # validate before anything runs
        case_args = ["--case", args.case] if args.case else ["--model", args.model]
        case_args += ["--quick"] if args.quick else []
        for text in args.set or []:
            case_args += ["--set", text]
        out = Path(args.out or f"runs/study-{case.name}")
        cluster = cluster_spec(args)
        result = study.stiffness_study(case_args, case.name, args.scales or study.DEFAULT_SCALES,
                                       seeds_from_args(args), out, cluster.run_threads, collect=args.collect, cluster=cluster,
                                       seeded_studies=args.seeded_study)
    study.write(result, out)
    print(study.markdown(result))
    print(f"study: {out}/study.md, study.json, study.png")
    return 0
