"""The scene's scalars as run-time data: one small f64 field and one i32 field of an engine.

Kernels read them through the engine's :class:`SceneScalars` (``scalars.time_step``,
``scalars.dims``), so a new time step, gravity, skin or cell grid needs no new compilation.
"""
from __future__ import annotations

import numpy as np

from tdem.backend.taichi_api import impl, ti
from tdem.engine.views import Columns

# Grids of a scene whose sizes are drawn per particle, one per size level (read only by kernels
# compiled for such scenes): at most this many.
MAX_SIZE_LEVELS = 4
# time step s; gravity m/s²; (half the motion skin)² m²; reach of the cohesion beyond contact m;
# the cell grid's lowest corner m, its cell edges along x, y, z m; the domain's highest corner m;
# the whole margin of the neighbour list beyond contact (motion skin + reach) m; per axis 1 where
# the domain is periodic (else 0), its extent m and 1 / extent 1/m (read only by kernels compiled
# for periodic scenes)
SCENE_REAL = Columns(time_step=1, gravity=3, half_skin_squared=1, reach=1, origin=3, cell_size=3,
                     domain_max=3, skin=1, periodic=3, period=3, inverse_period=3,
                     # per size level: the largest radius it holds m, its cell edges along x, y, z m
                     level_radius=MAX_SIZE_LEVELS, level_cell_size=3 * MAX_SIZE_LEVELS)
# cells of the grid along x, y, z; their number (of every level's grid); plane walls; size levels,
# each level's cells along x, y, z and its first cell
SCENE_INT = Columns(dims=3, n_cells=1, n_planes=1, n_levels=1, level_dims=3 * MAX_SIZE_LEVELS,
                    level_first_cell=MAX_SIZE_LEVELS)


def scene_values(time_step: float, gravity, motion_skin: float, reach: float, origin, cell_size,
                 domain_max, dims, n_planes: int, periodic_axes=(), levels=None) -> tuple[np.ndarray, np.ndarray]:
    """The two arrays of one scene (SI units; counts; ``cell_size`` the three cell edges of the
    one grid; ``levels``: the size levels' :class:`tdem.engine.neighbors.SizeLevel` list, where
    sizes are drawn per particle)."""
    extent = np.asarray(domain_max, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    levels = list(levels or [])
    if len(levels) > MAX_SIZE_LEVELS:
        raise ValueError(f"{len(levels)} size levels: at most {MAX_SIZE_LEVELS}")
    padding = MAX_SIZE_LEVELS - len(levels)
    level_cells = [int(np.prod(level.dims)) for level in levels]
    real = SCENE_REAL.pack(time_step=time_step, gravity=gravity, half_skin_squared=(0.5 * motion_skin) ** 2,
                           reach=reach, origin=origin, cell_size=cell_size, domain_max=domain_max,
                           skin=motion_skin + reach, periodic=[float(axis in periodic_axes) for axis in range(3)],
                           period=extent, inverse_period=1.0 / extent,
                           level_radius=[level.radius for level in levels] + [0.0] * padding,
                           level_cell_size=[list(level.cell_size) for level in levels] + [[1.0] * 3] * padding)
    n_cells = sum(level_cells) if levels else int(np.prod(dims))
    integer = SCENE_INT.pack(np.int32, dims=dims, n_cells=n_cells, n_planes=n_planes, n_levels=len(levels),
                             level_dims=[list(level.dims) for level in levels] + [[1] * 3] * padding,
                             level_first_cell=list(np.cumsum([0] + level_cells[:-1])) + [0] * padding
                             if levels else [0] * MAX_SIZE_LEVELS)
    return real, integer


# Where each per-level column starts: a kernel reads entry k of one as
# ``scalars.real[LEVEL_RADIUS + k]`` (a run-time index into the field).
LEVEL_RADIUS = SCENE_REAL.first["level_radius"][0]
LEVEL_CELL_SIZE = SCENE_REAL.first["level_cell_size"][0]
LEVEL_DIMS = SCENE_INT.first["level_dims"][0]
LEVEL_FIRST_CELL = SCENE_INT.first["level_first_cell"][0]


class SceneScalars(tuple):
    """(real field, integer field) inside a kernel: ``view.name`` reads the named column;
    ``view.real`` and ``view.integer`` are the two fields (for a run-time index)."""

    @property
    def real(self):
        return tuple.__getitem__(self, 0)

    @property
    def integer(self):
        return tuple.__getitem__(self, 1)

    def __getattr__(self, name):
        real, integer = self
        for columns, array in ((SCENE_REAL, real), (SCENE_INT, integer)):
            if name in columns.first:
                first, size = columns.first[name]
                if size == 1:
                    return impl.subscript(None, array, first)
                return ti.Vector([impl.subscript(None, array, first + k) for k in range(size)])
        raise AttributeError(f"no scene value {name!r}")
