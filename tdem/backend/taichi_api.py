"""The Taichi that tdem's kernels are written in, imported in one place.

Every module of tdem (and its tests and benchmarks) takes ``ti`` (and Taichi's ``impl``, for
the two internals tdem uses) from here, never ``import taichi`` itself. Upstream ``taichi``
(1.7) is the default and the one the project names. ``TDEM_TAICHI`` picks a maintained fork
with the same API instead, for measuring it (``bench/taichi_forks.py``) and for running the
suite on it (``TDEM_TAICHI=quadrants pytest``):

- ``taichi`` (default): upstream, ``pip install taichi``;
- ``quadrants``: Genesis' fork (formerly GsTaichi), ``pip install "tdem[quadrants]"``;
- ``taichi-forge``: ``pip install "tdem[forge]"``, imported as ``taichi_forge``.

What the forks gave on tdem's own work: docs/guide/performance.md ("Taichi's forks").
"""
from __future__ import annotations

import importlib
import os

FLAVOUR_VARIABLE = "TDEM_TAICHI"
# the value of TDEM_TAICHI -> the module it imports, and what installs it
FLAVOURS = {"taichi": ("taichi", "pip install taichi"),
            "quadrants": ("quadrants", 'pip install "tdem[quadrants]"'),
            "taichi-forge": ("taichi_forge", 'pip install "tdem[forge]"')}
DEFAULT_FLAVOUR = "taichi"


def chosen_flavour() -> str:
    """The flavour ``TDEM_TAICHI`` names (the default when it is unset or empty); a name that is
    not one of :data:`FLAVOURS` is refused with the ones there are."""
    flavour = os.environ.get(FLAVOUR_VARIABLE, "").strip() or DEFAULT_FLAVOUR
    if flavour not in FLAVOURS:
        raise ImportError(f"{FLAVOUR_VARIABLE}={flavour!r}: not a Taichi tdem runs on "
                          f"(one of {', '.join(FLAVOURS)})")
    return flavour


FLAVOUR = chosen_flavour()
MODULE_NAME, _INSTALL = FLAVOURS[FLAVOUR]
try:
    ti = importlib.import_module(MODULE_NAME)
except ModuleNotFoundError as error:
    if error.name != MODULE_NAME:
        raise
    raise ImportError(f"{FLAVOUR_VARIABLE}={FLAVOUR}: the module {MODULE_NAME} is not installed "
                      f"({_INSTALL})") from None
impl = importlib.import_module(f"{MODULE_NAME}.lang.impl")


def flavour_module(path: str):
    """A submodule of the chosen Taichi, ``path`` relative to its top (e.g. "lang.ast.ast_transformer_utils")."""
    return importlib.import_module(f"{MODULE_NAME}.{path}")
