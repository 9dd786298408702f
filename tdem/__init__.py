"""tdem: discrete element simulation of granular packing (Hertz–Mindlin spheres, Taichi kernels).

A notebook uses the same API as the ``tdem`` command::

    import tdem
    case = tdem.load_case("cases/examples/box_drop.toml", overrides={"simulation.duration": 0.2})
    run_dir = tdem.simulate(case, out_dir="runs/drop")
    final = tdem.read_snapshot(run_dir)          # dict of NumPy arrays, SI units
"""
__version__ = "0.1.0"

from .case import CaseError, load_case, parse_case  # noqa: E402

__all__ = ["__version__", "CaseError", "load_case", "parse_case", "Simulation", "simulate", "read_snapshot"]


def __getattr__(name):
    # Taichi is imported only when a simulation is asked for
    if name in ("Simulation", "simulate", "read_snapshot"):
        from . import simulation
        return getattr(simulation, name)
    raise AttributeError(name)
