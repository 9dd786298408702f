"""``tdem reproduce``: every thesis model and seed, then the comparison with the thesis."""
from __future__ import annotations

from tdem.case import parse_override
from tdem.cli.common import cluster_arguments, cluster_spec, seeds_argument, seeds_from_args


def add_command(commands):
    reproduce = commands.add_parser("reproduce", help="run every thesis model (skipping finished runs, "
                                    "resuming interrupted ones), then compare them with the thesis (chapter 4)")
    reproduce.add_argument("--models", default="A-F", metavar="LIST", help="e.g. A-F (default), A,C,E or A-C,F")
    seeds_argument(reproduce, "1")
    reproduce.add_argument("--quick", action="store_true", help="the quick variant of each model (a real bed in a few minutes; guide: thesis scenes)")
    reproduce.add_argument("--out", default="runs/reproduce", metavar="DIR",
                           help="one run folder per model and seed, and compare.md (default runs/reproduce)")
    reproduce.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a case key in every run")
    reproduce.add_argument("--arch", choices=("cpu", "gpu"), default="cpu", help="Taichi backend")
    reproduce.add_argument("--quiet", action="store_true", help="no progress lines")
    reproduce.add_argument("--publish", metavar="DIR", help="afterwards, a compact copy of the study in DIR: "
                           "each run's case, analysis and final state, and the comparison rebuilt from them "
                           "(what docs/reproduce/ holds); runs published there before join the comparison")
    cluster_arguments(reproduce)
    reproduce.set_defaults(handler=run)


def run(args) -> int:
    from tdem.study.reproduce import parse_models, reproduce

    models, seeds = parse_models(args.models), seeds_from_args(args)
    overrides = dict(parse_override(text) for text in (args.set or []))
    cluster = cluster_spec(args)
    result = reproduce(models, seeds=seeds, quick=args.quick, out_dir=args.out, overrides=overrides,
                       progress=not args.quiet, cluster=cluster, arch=args.arch)
    for outcome in result["runs"]:
        print(f"{outcome.run_dir}: {outcome.action}" + (f" ({outcome.message})" if outcome.message else ""))
    if result["comparison"] is not None:
        print(f"comparison: {result['comparison']}")
    if args.publish:
        from tdem.study.reproduce import publish

        print(f"published: {publish(result, args.publish)}")
    return 0 if all(outcome.usable for outcome in result["runs"]) else 1
