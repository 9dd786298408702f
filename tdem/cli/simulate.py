"""``tdem simulate``: run a case (or resume a run) and analyse its final state."""
from __future__ import annotations

import sys
from pathlib import Path

from tdem.case import parse_override
from tdem.cli.common import at_least_one, case_arguments, load_from_args


def add_command(commands):
    simulate = commands.add_parser("simulate", help="run a case and write a run folder")
    source = case_arguments(simulate)
    source.add_argument("--resume", metavar="RUN_DIR",
                        help="continue a run from its last complete state (--set may lengthen it)")
    simulate.add_argument("--start-from", metavar="RUN_DIR",
                          help="start from RUN_DIR's final particles (a tdem run, or a LIGGGHTS bed brought in "
                          "with `tdem import liggghts`) instead of the case's [[particles]] and [[insertion]]")
    simulate.add_argument("--out", metavar="DIR", help="run folder (default runs/<case>-<time>)")
    simulate.add_argument("--threads", type=at_least_one, default=None, metavar="N",
                          help="CPU threads, forced (default: the CPUs this process may use, stepping on one or "
                          "on all of them, whichever measures faster)")
    simulate.add_argument("--arch", choices=("cpu", "gpu"), default="cpu", help="Taichi backend")
    simulate.add_argument("--quiet", action="store_true", help="no progress lines")
    simulate.add_argument("--no-analysis", action="store_true",
                          help="skip analysis.json / report.md at the end (run `tdem analyze` later)")
    simulate.set_defaults(handler=run)


def run(args) -> int:
    from tdem.backend.runtime import init_taichi
    from tdem.run.simulation import Simulation

    if args.resume and args.start_from:
        raise ValueError("--start-from does not combine with --resume: a resumed run goes on from its own state")
    if args.resume:
        from tdem.run.simulation import resume

        if args.quick:
            raise ValueError("--quick does not combine with --resume: a run resumes with the case it "
                             "was started with (its case.toml)")

        init_taichi(arch=args.arch, threads=args.threads)
        overrides = dict(parse_override(text) for text in (args.set or []))
        run_dir = resume(args.resume, overrides, progress=not args.quiet)
        return _after_run(run_dir, args)
    case = load_from_args(args)
    if args.start_from:
        from tdem.io.run_folder import case_from_final

        case = case_from_final(case, args.start_from)
    init_taichi(arch=args.arch, threads=args.threads)
    simulation = Simulation(case)
    for warning in simulation.scene.step.warnings():
        print(f"warning: {warning}", file=sys.stderr)
    run_dir = simulation.run(args.out, progress=not args.quiet)
    return _after_run(run_dir, args)


def _after_run(run_dir: Path, args) -> int:
    """The analysis (unless --no-analysis) and the exit status: 0, or for a run that Ctrl-C or
    SIGTERM ended (its state saved, resumable) 128 + the signal's number, as shells report it
    (130, 143), so that a script or a batch system can tell it from a finished run."""
    import signal

    from tdem.io.run_folder import RunFile

    with RunFile(run_dir) as run:
        stopped_by, time_s = run.stopped_by(), float(run.group("final").attrs["time"])
    if stopped_by:
        print(f"warning: the run was interrupted ({stopped_by}) at t = {time_s:.4g} s, before its end: the bed is "
              f"not settled{', and the analysis describes that state' if not args.no_analysis else ''}; go on "
              f"with `tdem simulate --resume {run_dir}`", file=sys.stderr)
    if not args.no_analysis:
        _analyze_after_run(run_dir, quiet=args.quiet)
    print(run_dir)
    return 128 + signal.Signals[stopped_by].value if stopped_by else 0


def _analyze_after_run(run_dir, quiet: bool):
    """analysis.json, report.md and plots of the final state; a failure here keeps the run."""
    try:
        from tdem.analysis import analyze_run

        analyze_run(run_dir)
    except Exception as error:  # the run folder is complete already; say what to do next
        print(f"warning: analysis of {run_dir} failed ({type(error).__name__}: {error}); "
              f"the run is intact, retry with: tdem analyze {run_dir}", file=sys.stderr)
    else:
        if not quiet:
            print(f"analysis: {Path(run_dir) / 'report.md'}", file=sys.stderr)
