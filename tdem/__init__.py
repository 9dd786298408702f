"""tdem: discrete element simulation of granular packing (Hertz–Mindlin spheres, Taichi kernels).

A notebook uses the same API as the ``tdem`` command::

    import tdem
    case = tdem.load_case("cases/examples/box_drop.toml", overrides={"simulation.duration": 0.2})
    run_dir = tdem.simulate(case, out_dir="runs/drop")
    final = tdem.read_snapshot(run_dir)          # dict of NumPy arrays, SI units
"""
from pathlib import Path as _Path

# An installed tdem has geometry/ and render/ inside it (tdem.geometry, tdem.render: see
# pyproject's package-dir). In a source checkout they sit beside tdem/; let the checkout's
# ``import tdem.geometry`` find them too (e.g. under ``python -m pytest`` from the repo root).
_checkout = _Path(__file__).resolve().parent.parent
if (_checkout / "pyproject.toml").is_file() and (_checkout / "geometry" / "__init__.py").is_file():
    __path__.append(str(_checkout))  # noqa: F821 (a package's __path__)

from tdem.case import CaseError, load_case, parse_case  # noqa: E402
from tdem.version import __version__  # noqa: E402

__all__ = ["__version__", "CaseError", "load_case", "parse_case", "Simulation", "simulate", "read_snapshot"]


def __getattr__(name):
    # Taichi is imported only when a simulation is asked for
    if name in ("Simulation", "simulate", "read_snapshot"):
        from tdem.run import simulation
        return getattr(simulation, name)
    raise AttributeError(name)
