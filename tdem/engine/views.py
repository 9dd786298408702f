"""How kernels see the scene's data: groups of fields by name, and named columns of small fields.

The engine's fields live in an :class:`tdem.engine.engine.Engine` and reach the Taichi functions
as named tuples (``state.position[i]``), built inside each kernel with ``ti.static``.
:class:`Columns` names the entries of a short field (the scene's scalars: time step, gravity,
grid) and :class:`TableRow` those of a contact parameter table's row, so that a kernel reads
``scalars.time_step`` or ``pair.friction`` from run-time data instead of a constant compiled in.
"""
from __future__ import annotations

import numpy as np

from tdem.backend.taichi_api import impl, ti

NUMPY_TYPES = {ti.f64: np.float64, ti.i32: np.int32, ti.i64: np.int64}


class Columns:
    """Named entries of the last axis of an f64 (or i32) array: ``Columns(time_step=1, gravity=3)``
    puts ``time_step`` at 0 and ``gravity`` at 1..3."""

    def __init__(self, **sizes: int):
        self.first = {}
        position = 0
        for name, size in sizes.items():
            self.first[name] = (position, size)
            position += size
        self.size = position

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.first)

    def pack(self, dtype=np.float64, **values) -> np.ndarray:
        """The array holding ``values`` (every name), host side."""
        missing = set(self.first) - set(values)
        if missing:
            raise ValueError(f"no value for {sorted(missing)}")
        packed = np.zeros(self.size, dtype=dtype)
        for name, (first, size) in self.first.items():
            packed[first:first + size] = np.ravel(values[name])
        return packed


def new_field(dtype, shape, vector: int = 0):
    """A zeroed Taichi field of ``shape`` (every extent at least 1), of ``vector``-component
    vectors when ``vector`` > 0."""
    shape = tuple(int(max(extent, 1)) for extent in np.atleast_1d(shape))
    if vector:
        return ti.Vector.field(vector, dtype, shape=shape)
    return ti.field(dtype, shape=shape)


def write_rows(field, values: np.ndarray):
    """Write ``values`` into the first rows of ``field`` (the rest keeps what it holds)."""
    values = np.asarray(values, dtype=NUMPY_TYPES[field.dtype])
    if not values.size:
        return
    full = field.to_numpy()
    full[tuple(slice(0, extent) for extent in values.shape)] = values
    field.from_numpy(full)


class TableRow(tuple):
    """(names, values) inside a kernel: ``row.name`` reads ``values[k]``, k the name's place in
    ``names`` (a contact parameter table's entry for one pair of kinds, loaded into a local
    vector)."""

    def __getattr__(self, name):
        names, values = self
        try:
            column = names.index(name)
        except ValueError:
            raise AttributeError(f"the compiled contact law reads no parameter {name!r} ({names})") from None
        return impl.subscript(None, values, column)
