"""What the commands share: reading the case they are given (a file or a thesis scene by name)."""
from __future__ import annotations

import sys
from pathlib import Path

from tdem.case import case_path_for_model, load_case, parse_override


def at_least_one(text: str) -> int:
    """An argparse type: a whole number of at least 1 (threads, workers), refused in one line."""
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number of at least 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value} (leave the option out for its default)")
    return value


def load_from_args(args):
    """The validated case of ``--case PATH`` (or a positional PATH, where the command takes
    one) or ``--model NAME``, ``--set`` and ``--quick``."""
    positional = getattr(args, "case_path", None)
    given = [source for source in (positional, getattr(args, "case", None), getattr(args, "model", None))
             if source is not None]
    if len(given) != 1:
        raise ValueError("give the case once: a case file PATH, --case PATH or --model NAME" if given else
                         "give a case: a case file PATH, --case PATH or --model NAME (e.g. --model F)")
    if positional is not None:
        args.case = positional
    overrides = dict(parse_override(text) for text in (getattr(args, "set", None) or []))
    path = Path(args.case) if getattr(args, "case", None) else case_path_for_model(args.model)
    return load_case(path, overrides=overrides, quick=getattr(args, "quick", False))


def case_arguments(sub, allow_model=True, positional=False):
    """``--case PATH`` or ``--model NAME`` (one of them), ``--set KEY=VALUE``, ``--quick``; with
    ``positional`` the case file may be given as a plain PATH too (``tdem check case.toml``)."""
    if positional:
        sub.add_argument("case_path", metavar="PATH", nargs="?", help="case file (TOML), as --case PATH")
    source = sub.add_mutually_exclusive_group(required=not positional)
    source.add_argument("--case", metavar="PATH", help="case file (TOML)")
    if allow_model:
        source.add_argument("--model", metavar="NAME", help="a thesis scene: A..F or zhang2001")
    sub.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="override one case key, e.g. simulation.duration=0.5 (repeatable)")
    sub.add_argument("--quick", action="store_true",
                     help="the case's quick variant ([quick]; else a tenth of every insertion's "
                          "particles at the same rates): a thesis scene's forms a real bed in a few minutes")
    return source


def cluster_arguments(sub):
    """Where a study's runs go (tdem.study.cluster): local Dask workers, a running scheduler, or a
    batch cluster."""
    group = sub.add_argument_group("where the runs go (Dask; see docs/guide/beyond-one-machine.md)")
    group.add_argument("--workers", type=at_least_one, default=None, metavar="N",
                       help="local worker processes, one run each at a time (default: as many as fit the "
                       "usable CPUs with --threads-per-run; 1: the runs one after another in this process)")
    group.add_argument("--threads-per-run", "--threads", dest="threads_per_run", type=at_least_one, default=None,
                       metavar="T", help="Taichi threads of each run (default 1; every usable CPU with --workers 1)")
    group.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a running Dask scheduler and its workers")
    group.add_argument("--cluster", choices=("slurm", "pbs"), help="start the workers as batch jobs (dask-jobqueue)")
    group.add_argument("--cluster-config", metavar="FILE",
                       help="TOML file whose [cluster] table sets the jobs (jobs, walltime, memory, queue, ...)")


def cluster_spec(args):
    """The :class:`tdem.study.cluster.ClusterSpec` of :func:`cluster_arguments`' options."""
    from pathlib import Path

    from tdem.study.cluster import ClusterSpec, read_cluster_config

    if args.cluster_config:
        read_cluster_config(args.cluster_config)  # refused before anything starts
    spec = ClusterSpec(workers=args.workers, threads_per_run=args.threads_per_run, scheduler=args.scheduler,
                       cluster=args.cluster, cluster_config=Path(args.cluster_config) if args.cluster_config else None)
    if spec.scheduler is None and spec.cluster is None and not spec.in_process:  # local workers: this machine's CPUs
        from tdem.backend.runtime import oversubscription_note

        note = oversubscription_note(spec.run_threads or 1, spec.local_workers)
        if note:
            print(note, file=sys.stderr, flush=True)
    return spec


SEEDS_HELP = ("seeds: a count N (seeds 1..N), a range (2-4) or a list (1,3,5), the same grammar in every "
              "command")


def seeds_argument(sub, default: str):
    """``--seeds`` as every study command takes it (:func:`tdem.study.runs.parse_seeds`); the old
    form of ``tdem study``, several numbers (``--seeds 1 2 3``), is still taken, with a note."""
    sub.add_argument("--seeds", nargs="+", default=[default], metavar="N|RANGE|LIST",
                     help=f"{SEEDS_HELP} (default {default})")


def seeds_from_args(args) -> list[int]:
    """The seeds of :func:`seeds_argument`."""
    import sys

    from tdem.study.runs import parse_seeds

    given = args.seeds
    if len(given) > 1:
        if not all(text.strip().isdigit() for text in given):
            raise ValueError(f"--seeds: {' '.join(given)!r} is not N, a range (2-4) or a list (1,3,5) of seeds")
        listed = ",".join(str(int(text)) for text in given)
        print(f"note: --seeds {' '.join(given)} is the old form; write --seeds {listed}", file=sys.stderr)
        return parse_seeds(listed)
    return parse_seeds(given[0])
