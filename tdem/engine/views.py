"""How kernels see the scene's data: groups of arrays by name, and named columns of small arrays.

A kernel takes its arrays as separate ndarray arguments (Taichi compiles it once per element
type, for any size) and gathers them into a named tuple (``ti.static``), so that the Taichi
functions it calls read ``state.position[i]`` as they would read a field.
:class:`Columns` names the entries of a short array — the scene's scalars (time step, gravity,
grid), a contact parameter table's row — so that a kernel reads ``scene.time_step`` or
``pair.friction`` from run-time data instead of a constant compiled in.
"""
from __future__ import annotations

import numpy as np
import taichi as ti
from taichi.lang import impl

# The annotation of every array argument: Taichi specialises on the element type and the
# number of dimensions of what is passed, never on its size.
ARRAY = ti.types.ndarray()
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

    def view(self, array, *index):
        """Inside a kernel: ``view.name`` reads ``array[*index, first]`` (a vector for entries of
        more than one number). Pass it on with ``ti.static``."""
        return ColumnsView((self, array, index))


class ColumnsView(tuple):
    """(columns, array, leading index); attribute reads become array reads (Taichi scope)."""

    def __getattr__(self, name):
        columns, array, index = self
        try:
            first, size = columns.first[name]
        except KeyError:
            raise AttributeError(f"no column {name!r} (columns: {columns.names})") from None
        if size == 1:
            return impl.subscript(None, array, *index, first)
        return ti.Vector([impl.subscript(None, array, *index, first + k) for k in range(size)])


def new_array(dtype, shape, vector: int = 0):
    """A zeroed Taichi ndarray of ``shape``, of ``vector``-component vectors when ``vector`` > 0."""
    shape = tuple(int(max(extent, 1)) for extent in np.atleast_1d(shape))
    if vector:
        return ti.Vector.ndarray(vector, dtype, shape=shape)
    return ti.ndarray(dtype, shape=shape)


def array_from(values: np.ndarray, dtype, vector: int = 0):
    """A Taichi ndarray holding ``values`` (its last axis the vector's components when
    ``vector`` > 0)."""
    values = np.ascontiguousarray(values, dtype=NUMPY_TYPES[dtype])
    shape = values.shape[:-1] if vector else values.shape
    array = new_array(dtype, shape, vector)
    if values.size:
        array.from_numpy(values)
    return array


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
