"""Engines: the fields of a scene and the kernels compiled for them, kept for the next scene.

Taichi compiles a kernel for the fields it reads, and fields cannot be resized, so an
:class:`Engine` holds fields large enough for a whole class of scenes (its :class:`Capacity`,
each size a power of two) and the kernels compiled for them; everything scene-dependent that
is not a size — time step, gravity, skin, cell grid, walls, contact parameters — is run-time
data in its fields. A Simulation takes a free engine of its physics (:func:`acquire`) that is
large enough, or makes one, and hands it back when it is garbage (:func:`release`): a process
compiles each kernel once per physics and size class, and Taichi's offline cache keeps the
compiled kernels for later processes, which make the same fields in the same order.
(Taichi ndarrays would spare the size classes; that engine, commit fc06555, gave the same
results bit for bit but took 1.3-1.5x the time per step on the 10k-sphere bed of
bench/throughput.py, run beside the field engine in one process.)

The neighbour list's pair buffers and the triangle candidate list are the exceptions: their
need grows during a run, so they are kernel arguments, and a grown buffer (a new field in the
same engine) compiles the kernels that read it once more.
"""
from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass, fields

# Smallest size of each capacity: small scenes all share one engine.
MINIMUM_CAPACITY = 1024
# Free engines kept per physics; beyond, the smallest is dropped (Taichi does not free fields
# while it runs, so few engines are made: each new one is large enough for every scene before).
FREE_ENGINES_KEPT = 4


def _power_of_two(value: int) -> int:
    return 1 << max(int(value) - 1, 0).bit_length()


@dataclass(frozen=True)
class Capacity:
    """The sizes an engine's fields are made for: counts, rounded up to powers of two (the large
    ones at least MINIMUM_CAPACITY), so that scenes of similar size share an engine."""

    particles: int
    cells: int
    triangles: int
    cell_triangle_entries: int
    planes: int
    wall_kinds: int
    particle_kinds: int

    def rounded(self) -> "Capacity":
        big = {"particles", "cells", "triangles", "cell_triangle_entries"}
        return Capacity(**{item.name: _power_of_two(max(getattr(self, item.name),
                                                           MINIMUM_CAPACITY if item.name in big else 1))
                           for item in fields(self)})

    def holds(self, need: "Capacity") -> bool:
        return all(getattr(self, item.name) >= getattr(need, item.name) for item in fields(self))

    def covering(self, other: "Capacity") -> "Capacity":
        """The larger of the two in every size."""
        return Capacity(**{item.name: max(getattr(self, item.name), getattr(other, item.name)) for item in fields(self)})


_free: dict[tuple, list] = {}
# per physics, every size an engine was made for: a new engine is made large enough for all
# scenes seen, so that later scenes find it big enough (few engines, few compilations)
_largest: dict[tuple, Capacity] = {}
# re-entrant: a Simulation collected while the lock is held (garbage collection runs anywhere,
# e.g. while an engine's fields are made) hands its engine back from inside
_lock = threading.RLock()
_made = weakref.WeakSet()  # every engine of this process still alive (in use or free)


def acquire(key: tuple, need: Capacity):
    """A free :class:`tdem.engine.engine.Engine` for physics ``key`` that holds ``need``, or a new
    one (compiling its kernels at their first launch)."""
    from tdem.engine.engine import Engine

    with _lock:
        candidates = [engine for engine in _free.get(key, []) if engine.capacity.holds(need)]
        if candidates:
            engine = min(candidates, key=lambda engine: engine.capacity.particles)
            _free[key].remove(engine)
            return engine
        capacity = need.rounded()
        if key in _largest:
            capacity = capacity.covering(_largest[key])
        _largest[key] = capacity
    engine = Engine(key, capacity)
    _made.add(engine)
    return engine


def engines() -> list:
    """Every engine of this process still alive, in use or free (for diagnostics and tests)."""
    return list(_made)


def release(engine):
    """Hand ``engine`` back for the next scene of its physics."""
    with _lock:
        free = _free.setdefault(engine.key, [])
        free.append(engine)
        if len(free) > FREE_ENGINES_KEPT:
            free.remove(min(free, key=lambda item: item.capacity.particles))
