"""The ``tdem`` command line: one module per command, each adding its parser and its handler.
It parses arguments and calls the same Python API a notebook uses; every failure ends with a
one-line reason and a non-zero exit status.

Modules: :mod:`~tdem.cli.simulate`, :mod:`~tdem.cli.check`, :mod:`~tdem.cli.analyze` (``analyze``,
``compare``), :mod:`~tdem.cli.reproduce`, :mod:`~tdem.cli.study` (``timestep``, ``stiffness``,
``sweep``), :mod:`~tdem.cli.render` (``render``, ``export vtk``), :mod:`~tdem.cli.liggghts`
(``export liggghts``, ``import liggghts``); :mod:`~tdem.cli.common` the arguments they share. A
handler imports its layer when it runs, so that building the parser loads none of them."""
from __future__ import annotations

import argparse
import sys

from tdem.case import CaseError
from tdem.cli import analyze, check, liggghts, render, reproduce, simulate, study
from tdem.version import __version__


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tdem", description="Discrete element simulation of granular packing "
        "(Hertz-Mindlin spheres on Taichi kernels).")
    parser.add_argument("--version", action="version", version=f"tdem {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    for command in (simulate, analyze, reproduce, check, study):
        command.add_command(commands)

    render.add_render_command(commands)
    export = commands.add_parser("export", help="write a run or a case in another program's format")
    export_targets = export.add_subparsers(dest="export_format", metavar="FORMAT", required=True)
    render.add_export_target(export_targets)
    liggghts.add_export_target(export_targets)
    liggghts.add_import_command(commands)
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
    except KeyboardInterrupt:  # a study on Dask (a single run stops cleanly by itself)
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
