"""What the commands share: reading the case they are given (a file or a thesis scene by name)."""
from __future__ import annotations

from pathlib import Path

from ..case import case_path_for_model, load_case, parse_override


def load_from_args(args):
    """The validated case of ``--case PATH`` or ``--model NAME``, ``--set`` and ``--quick``."""
    overrides = dict(parse_override(text) for text in (getattr(args, "set", None) or []))
    path = Path(args.case) if getattr(args, "case", None) else case_path_for_model(args.model)
    return load_case(path, overrides=overrides, quick=getattr(args, "quick", False))


def case_arguments(sub, allow_model=True):
    """``--case PATH`` or ``--model NAME`` (one of them), ``--set KEY=VALUE``, ``--quick``."""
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
