"""The scene's scalars as run-time data: one small f64 field and one i32 field of an engine.

Kernels read them through the engine's :class:`SceneScalars` (``scalars.time_step``,
``scalars.dims``), so a new time step, gravity, skin or cell grid needs no new compilation.
"""
from __future__ import annotations

import numpy as np

from tdem.backend.taichi_api import impl, ti
from tdem.engine.views import Columns

# time step s; gravity m/s²; (half the motion skin)² m²; reach of the cohesion beyond contact m;
# the cell grid's lowest corner m, its cell edges along x, y, z m; the domain's highest corner m;
# the whole margin of the neighbour list beyond contact (motion skin + reach) m; per axis 1 where
# the domain is periodic (else 0), its extent m and 1 / extent 1/m (read only by kernels compiled
# for periodic scenes)
SCENE_REAL = Columns(time_step=1, gravity=3, half_skin_squared=1, reach=1, origin=3, cell_size=3,
                     domain_max=3, skin=1, periodic=3, period=3, inverse_period=3)
# cells of the grid along x, y, z; their number; plane walls
SCENE_INT = Columns(dims=3, n_cells=1, n_planes=1)


def scene_values(time_step: float, gravity, motion_skin: float, reach: float, origin, cell_size,
                 domain_max, dims, n_planes: int, periodic_axes=()) -> tuple[np.ndarray, np.ndarray]:
    """The two arrays of one scene (SI units; counts; ``cell_size`` the three cell edges)."""
    extent = np.asarray(domain_max, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    real = SCENE_REAL.pack(time_step=time_step, gravity=gravity, half_skin_squared=(0.5 * motion_skin) ** 2,
                           reach=reach, origin=origin, cell_size=cell_size, domain_max=domain_max,
                           skin=motion_skin + reach, periodic=[float(axis in periodic_axes) for axis in range(3)],
                           period=extent, inverse_period=1.0 / extent)
    integer = SCENE_INT.pack(np.int32, dims=dims, n_cells=int(np.prod(dims)), n_planes=n_planes)
    return real, integer


class SceneScalars(tuple):
    """(real field, integer field) inside a kernel: ``view.name`` reads the named column."""

    def __getattr__(self, name):
        real, integer = self
        for columns, array in ((SCENE_REAL, real), (SCENE_INT, integer)):
            if name in columns.first:
                first, size = columns.first[name]
                if size == 1:
                    return impl.subscript(None, array, first)
                return ti.Vector([impl.subscript(None, array, first + k) for k in range(size)])
        raise AttributeError(f"no scene value {name!r}")
