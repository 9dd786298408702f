"""The ``tdem`` command line: one module per command, each adding its parser and its handler.
It parses arguments and calls the same Python API a notebook uses; every failure ends with a
one-line reason and a non-zero exit status."""
from __future__ import annotations

import argparse
import sys

from .. import __version__
from ..case import CaseError
from . import analyze, check, reproduce, simulate, study


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tdem", description="Discrete element simulation of granular packing "
        "(Hertz-Mindlin spheres on Taichi kernels).")
    parser.add_argument("--version", action="version", version=f"tdem {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    for command in (simulate, analyze, reproduce, check, study):
        command.add_command(commands)

    from ..render.cli import add_export_target as add_vtk_export
    from ..render.cli import add_render_command

    from .liggghts import add_export_target as add_liggghts_export
    from .liggghts import add_import_command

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
    except KeyboardInterrupt:  # a study on Dask (a single run stops cleanly by itself)
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
