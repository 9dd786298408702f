"""Command-line entries for LIGGGHTS: ``tdem export liggghts`` and ``tdem import liggghts``.

:func:`add_export_target` adds ``liggghts`` to the sub-commands of an existing ``tdem export``
parser; :func:`add_import_command` adds ``tdem import liggghts`` (creating ``import`` unless it
exists). Each leaf parser sets ``handler=function`` with ``function(args) -> int`` (the exit
status), as :mod:`tdem.cli` does; failures raise the errors :func:`tdem.cli.main` reports
(``CaseError`` and ``ValueError`` → one line, exit status 1).
"""
from __future__ import annotations

import argparse
import sys

from tdem.cli.common import case_arguments, load_from_args

__all__ = ["add_export_target", "add_import_command", "command_export_liggghts", "command_import_liggghts"]


def command_export_liggghts(args) -> int:
    """``tdem export liggghts CASE|--model NAME --out DIR``: the LIGGGHTS deck and its meshes."""
    from tdem.io.liggghts_export import write_deck

    case = load_from_args(args)
    deck_path, deck = write_deck(case, args.out)
    for text in deck.warnings:
        print(f"warning: {text}", file=sys.stderr)
    print(f"{deck_path} ({deck.n_steps} steps of {deck.time_step:.6g} s, dump every {deck.dump_every} steps, "
          f"{len(deck.meshes)} mesh files)")
    print(f"run it: cd {deck_path.parent} && liggghts -in {deck_path.name}   "
          f"(or mpirun -np N liggghts -in {deck_path.name})")
    return 0


def command_import_liggghts(args) -> int:
    """``tdem import liggghts DUMP_FILES... --case CASE --out RUN_DIR``: a run folder."""
    from tdem.io.liggghts_import import import_liggghts

    case = load_from_args(args)
    run_dir = import_liggghts(args.dump_files, case, args.out, progress=None if args.quiet else sys.stderr)
    print(f"{run_dir} (analyse it with: tdem analyze {run_dir})")
    return 0


def add_export_target(export_subparsers) -> argparse.ArgumentParser:
    """Add ``liggghts`` under ``tdem export`` (``export_subparsers``: what that parser's
    ``add_subparsers`` returned); returns the new parser."""
    parser = export_subparsers.add_parser(
        "liggghts", help="the case as a LIGGGHTS input deck (in.tdem) with STL meshes, for a cluster")
    case_arguments(parser, positional=True)
    parser.add_argument("--out", metavar="DIR", required=True, help="folder for in.tdem and meshes/")
    parser.set_defaults(handler=command_export_liggghts)
    return parser


def _import_subparsers(subparsers):
    existing = subparsers.choices.get("import")
    if existing is not None:
        for action in existing._actions:
            if isinstance(action, argparse._SubParsersAction):
                return action
        raise RuntimeError("'tdem import' is registered without sub-commands; cannot add 'liggghts'")
    parser = subparsers.add_parser("import", help="another program's results as a tdem run folder")
    return parser.add_subparsers(dest="import_format", metavar="FORMAT", required=True)


def add_import_command(subparsers) -> argparse.ArgumentParser:
    """Add ``tdem import liggghts`` to ``subparsers`` (what the ``tdem`` parser's
    ``add_subparsers`` returned); returns the ``liggghts`` parser."""
    parser = _import_subparsers(subparsers).add_parser(
        "liggghts", help="LIGGGHTS dump custom files as a run folder (run.h5) for analyze/render/compare")
    parser.add_argument("dump_files", metavar="DUMP_FILES", nargs="+",
                        help="dump custom files (one per step or many steps each; patterns allowed)")
    case_arguments(parser)  # the case the dumps were made from
    parser.add_argument("--out", metavar="RUN_DIR", required=True, help="the run folder to write")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.set_defaults(handler=command_import_liggghts)
    return parser
