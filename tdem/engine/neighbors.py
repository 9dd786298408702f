"""Broad phase: a uniform cell grid and a Verlet neighbour list with a skin.

The list is *full* (each pair appears in both particles' rows, each row sorted by particle id)
and stored compressed (``start[i]``, ``count[i]``, entries ``start[i] + k`` of a :class:`PairList`).
A pair belongs to the particle with the smaller id, its *owner*: the owner's entry holds the
pair's tangential history and, each step, the pair's force; the other particle's entry points to
it (``mirror``). The force pass so evaluates every pair once and then gathers each particle's
force from its row, in row order: no atomics, and the same sums for any thread count. The
histories are handed over from the old list to the new one at every rebuild (matched by
particle, through the reordering permutation), so friction is continuous across rebuilds.

A rebuild also removes the particles that left the domain and sorts the rest into cell order
(the particles of one cell are contiguous in memory). Its kernels (:mod:`tdem.engine.neighbor_kernels`)
are an engine's (:mod:`tdem.engine.pool`) and read the grid from the scene's run-time data.
"""
import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from tdem.backend.taichi_api import ti
from tdem.engine.scene_data import LEVEL_CELL_SIZE, LEVEL_DIMS, LEVEL_FIRST_CELL, LEVEL_RADIUS, MAX_SIZE_LEVELS
from tdem.engine.views import new_field, write_rows
from tdem.scene.build import MIN_PERIODIC_CELLS

f64 = ti.f64
# Upper bound on the number of grid cells; beyond it the cells are made larger (memory bound).
MAX_GRID_CELLS = 1 << 24
CELL_GROWTH_FACTOR = 1.25  # each try at fewer cells makes them this much larger
# Initial room in the pair list, per particle; the list grows by GROWTH_FACTOR when needed.
INITIAL_PAIRS_PER_PARTICLE = 16
GROWTH_FACTOR = 1.5
# force on the owner (3), torque on the other particle (3), overlap (1)
PAIR_RESULT_SIZE = 7
# The plane walls near a particle, as the bits of one i32 (``plane_mask``): bit k for plane k
# below the last bit, the last bit for "some plane from it on" (those are then all visited).
PLANE_MASK_LAST_BIT = 30

# What the force pass reads of the list.
NeighborArrays = namedtuple("NeighborArrays", (
    "start", "count", "lower", "owned_start", "pair_index", "pair_history", "pair_mirror", "pair_result",
    "pair_live", "plane_mask", "triangle_start", "triangle_count", "triangle_index"))


def neighbor_arrays(rows, pairs, triangle_index) -> NeighborArrays:
    """What the force pass reads, from an engine's ``rows``, a :class:`PairList` and the
    candidate triangles' entries (call inside ``ti.static`` in a kernel)."""
    return NeighborArrays(rows.start, rows.count, rows.lower, rows.owned_start, pairs.index, pairs.history,
                          pairs.mirror, pairs.result, pairs.live, rows.plane_mask, rows.triangle_start,
                          rows.triangle_count, triangle_index)


# The list's per-particle rows and the rebuild's own fields (an engine's ``rows``).
RowFields = namedtuple("RowFields", (
    "start", "count", "lower", "owned_count", "owned_start", "old_start", "old_count", "old_lower", "old_owned_start",
    "plane_mask", "triangle_start", "triangle_count", "cell_of", "order", "cell_count", "cell_start", "cell_fill",
    "cell_triangle_start", "cell_triangle_index"))


def row_fields(particles: int, cells: int, cell_triangle_entries: int) -> RowFields:
    """Zeroed rows for ``particles`` particles and ``cells`` grid cells (two more buckets)."""
    per_particle = lambda extra=0: new_field(ti.i32, particles + extra)  # noqa: E731
    per_cell = lambda: new_field(ti.i32, cells + 2)  # noqa: E731
    return RowFields(start=per_particle(1), count=per_particle(), lower=per_particle(), owned_count=per_particle(),
                     owned_start=per_particle(1), old_start=per_particle(1), old_count=per_particle(),
                     old_lower=per_particle(), old_owned_start=per_particle(1), plane_mask=per_particle(),
                     triangle_start=per_particle(1), triangle_count=per_particle(),
                     cell_of=per_particle(), order=per_particle(), cell_count=per_cell(), cell_start=per_cell(),
                     cell_fill=per_cell(), cell_triangle_start=per_cell(),
                     cell_triangle_index=new_field(ti.i32, cell_triangle_entries))


@ti.data_oriented
class PairList:
    """The entries of the neighbour list's rows (``size`` of them: each pair twice) and what only
    one side of a pair needs, for the pairs alone (half as many): ``index``, the neighbour in
    each entry; for the owned part of each row (the neighbours with larger ids), at its owned
    position ``owned_start[p] + k``, the pair's tangential history (m) and, after pass one of a
    force pass, what the other particle takes from it: ``result`` = (force on the owner, N;
    contact torque on the other particle, N·m; overlap, m), one 7-vector so that one memory
    access brings it, and ``live``: 1 where pass one wrote a result (the pair interacts), 0 where
    the pair was apart at the last force pass, its history cleared then and its result not to be
    read (a settled bed's list holds three or four times more pairs than contacts: those cost a
    one-byte read, no write); a rebuild sets every pair live; for the other part (neighbours with smaller ids), at
    ``start[p] − owned_start[p] + k``, ``mirror``: the owned position of the same pair in the
    owner's row. A new, larger PairList replaces a full one (kernels recompile)."""

    def __init__(self, size: int, force_buffers: bool = True, history_size: int = 3):
        self.size = size
        self.history_size = history_size
        pairs = size // 2 + 1
        self.index = new_field(ti.i32, size)
        self.history = new_field(f64, pairs, history_size)
        buffer_size = pairs if force_buffers else 1
        self.mirror = new_field(ti.i32, buffer_size)
        self.result = new_field(f64, buffer_size, PAIR_RESULT_SIZE)
        self.live = new_field(ti.u8, buffer_size)


def cell_grid(domain_min, domain_max, max_radius: float, skin: float, periodic_axes=()):
    """The cell grid over the domain: (cell edges along x, y, z m, cells along x, y, z), cells
    of edge 2 r_max + skin, larger when there would be more than MAX_GRID_CELLS; along a
    periodic axis a whole number of cells fills the period (each at least that edge)."""
    extent = np.asarray(domain_max, float) - np.asarray(domain_min, float)
    cell_size = 2.0 * max_radius + skin
    # counted in floats: a domain of any size must not overflow an integer cast
    cell_size = max(cell_size, float(np.max(extent)) / MAX_GRID_CELLS)
    while float(np.prod(np.maximum(np.ceil(extent / cell_size), 1.0))) > MAX_GRID_CELLS:
        cell_size *= CELL_GROWTH_FACTOR
    dims = np.maximum(np.ceil(extent / cell_size), 1.0).astype(int)
    edges = [cell_size] * 3
    for axis in periodic_axes:
        # at least MIN_PERIODIC_CELLS: the case's period holds that many of 2 r_max + skin
        # (tdem.scene.build refuses a shorter one), also where the cells grew for MAX_GRID_CELLS
        dims[axis] = max(int(math.floor(extent[axis] / cell_size)), MIN_PERIODIC_CELLS)
        edges[axis] = float(extent[axis] / dims[axis])
    return tuple(float(edge) for edge in edges), tuple(int(d) for d in dims)


# Where sizes are drawn per particle, the radii may be split into size levels (Ogarko & Luding
# 2012's hierarchical grid, LAMMPS' `neighbor multi`): a level's cells are sized by its own
# largest sphere, so a small sphere looks through cells of its size instead of the largest
# sphere's. Levels also cost: each sphere walks every level's block of cells. So the levels are
# chosen by the cost they predict for the scene's sizes (size_levels): among one grid and
# geometric levels of these ratios, starting at the smallest radius or one ratio above it.
SIZE_LEVEL_RATIOS = (2.0, 3.0, 4.0, 6.0, 10.0)
# The cost model's bed: its solid fraction (a settled random packing), and what visiting one
# cell costs against testing one candidate pair (measured on bench/polydisperse.py's beds: an
# empty cell's bounds and loop ~ two distance tests).
DENSE_SOLID_FRACTION = 0.6
CELL_VISIT_COST = 2.0
# Radii drawn from each type's distribution for the estimate (seeded: the same choice every run).
SIZE_SAMPLE = 2000
SIZE_SAMPLE_SEED = 0


@dataclass(frozen=True)
class SizeLevel:
    """One grid of a hierarchical cell grid: the spheres of radius up to ``radius`` (m, and
    above the level before's) in cells of edges ``cell_size`` (m) along x, y, z, ``dims`` cells."""

    radius: float
    cell_size: tuple
    dims: tuple

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.dims))


def level_radii_candidates(min_radius: float, max_radius: float) -> list[list[float]]:
    """The level sets size_levels chooses among: the largest radius of each level (m)."""
    candidates = [[max_radius]]
    for ratio in SIZE_LEVEL_RATIOS:
        for first in (min_radius, min_radius * ratio):
            radii, radius = [], first
            while radius < max_radius and len(radii) < MAX_SIZE_LEVELS - 1:
                radii.append(radius)
                radius *= ratio
            candidates.append(radii + [max_radius])
    return candidates


def neighbour_walk_cost(level_radii, radii: np.ndarray, weights: np.ndarray, skin: float) -> float:
    """The cost model of a rebuild's pair walk with levels of largest radii ``level_radii`` (m),
    per sphere of a bed of the sizes ``radii`` (m) drawn with ``weights`` (number shares): for
    each sphere and level, the cells of its block (CELL_VISIT_COST each) and the spheres of
    that level in them (one each) at the bed's number density (DENSE_SOLID_FRACTION)."""
    weights = weights / weights.sum()
    density = DENSE_SOLID_FRACTION / float(np.sum(weights * 4.0 / 3.0 * math.pi * radii ** 3))  # 1/m³
    level = np.searchsorted(np.asarray(level_radii), radii)
    cost = 0.0
    for index, level_radius in enumerate(level_radii):
        edge = 2.0 * level_radius + skin
        cells = (2.0 * np.ceil((radii + level_radius + skin) / edge) + 1.0) ** 3
        share = float(weights[level == index].sum())
        cost += float(np.sum(weights * cells * (CELL_VISIT_COST + density * share * edge ** 3)))
    return cost


def size_levels(domain_min, domain_max, min_radius: float, max_radius: float, radii: np.ndarray,
                weights: np.ndarray, skin: float, periodic_axes=()) -> list[SizeLevel]:
    """The size levels of a bed whose radii lie in [min_radius, max_radius] (m: the bounds of its
    types' sizes, so that the last level holds the largest sphere any draw can give), drawn as
    the sample ``radii`` (m) in number shares ``weights``: of :func:`level_radii_candidates`, the
    one :func:`neighbour_walk_cost` finds cheapest whose grids hold at most MAX_GRID_CELLS cells."""
    radii = np.clip(np.asarray(radii, dtype=float), min_radius, max_radius)
    weights = np.asarray(weights, dtype=float)
    best = None
    for level_radii in level_radii_candidates(float(min_radius), float(max_radius)):
        levels = []
        for radius in level_radii:
            cell_size, dims = cell_grid(domain_min, domain_max, radius, skin, periodic_axes)
            levels.append(SizeLevel(float(radius), cell_size, dims))
        if len(levels) > 1 and sum(level.n_cells for level in levels) > MAX_GRID_CELLS:
            continue
        cost = neighbour_walk_cost(level_radii, radii, weights, skin)
        if best is None or cost < best[0]:
            best = (cost, levels)
    return best[1]


@ti.func
def particle_level(scalars: ti.template(), radius):
    """The size level of a sphere of ``radius`` (m): the number of levels whose largest radius it exceeds."""
    level = 0
    for k in ti.static(range(MAX_SIZE_LEVELS - 1)):
        if k < scalars.n_levels - 1 and radius > scalars.real[LEVEL_RADIUS + k]:
            level = k + 1
    return level


@ti.func
def level_cell_coordinates(scalars: ti.template(), position, level):
    """The cell of ``position`` (m) in size level ``level``'s grid (clamped into it)."""
    relative = position - scalars.origin
    coordinates = ti.Vector([0, 0, 0])
    for axis in ti.static(range(3)):
        edge = scalars.real[LEVEL_CELL_SIZE + 3 * level + axis]
        dims = scalars.integer[LEVEL_DIMS + 3 * level + axis]
        coordinates[axis] = ti.min(ti.max(ti.cast(ti.floor(relative[axis] / edge), ti.i32), 0), dims - 1)
    return coordinates


@ti.func
def level_linear_cell(scalars: ti.template(), coordinates, level):
    """The cell number (over every level's grid) of ``coordinates`` in level ``level``."""
    nx = scalars.integer[LEVEL_DIMS + 3 * level]
    ny = scalars.integer[LEVEL_DIMS + 3 * level + 1]
    return scalars.integer[LEVEL_FIRST_CELL + level] + (coordinates[2] * ny + coordinates[1]) * nx + coordinates[0]


@ti.func
def home_cell(scalars: ti.template(), position, radius, levels: ti.template()):
    """The cell number a sphere at ``position`` of ``radius`` (m) is binned into: of the one
    grid, or (``levels``) of its size level's grid."""
    cell = 0
    if ti.static(levels):
        level = particle_level(scalars, radius)
        cell = level_linear_cell(scalars, level_cell_coordinates(scalars, position, level), level)
    else:
        cell = linear_cell(scalars, cell_coordinates(scalars, position))
    return cell


@ti.func
def cell_coordinates(scalars: ti.template(), position):
    relative = (position - scalars.origin) / scalars.cell_size
    dims = scalars.dims
    return ti.Vector([ti.min(ti.max(ti.cast(ti.floor(relative[axis]), ti.i32), 0), dims[axis] - 1)
                      for axis in ti.static(range(3))])


@ti.func
def minimum_image(scalars: ti.template(), separation):
    """``separation`` (m) made the shortest of its periodic images (periodic axes only)."""
    return separation - scalars.periodic * scalars.period * ti.round(separation * scalars.inverse_period)


@ti.func
def wrapped_position(scalars: ti.template(), position):
    """``position`` (m) brought back into the domain along its periodic axes, one period at a
    time (a particle moves far less than a period in a step); unchanged where it is inside."""
    result = position
    low, high, period = scalars.origin, scalars.domain_max, scalars.period
    for axis in ti.static(range(3)):
        if scalars.periodic[axis] > 0.0:
            if result[axis] < low[axis]:
                result[axis] += period[axis]
            elif result[axis] >= high[axis]:
                result[axis] -= period[axis]
    return result


@ti.func
def wrapped_cell(scalars: ti.template(), cell):
    """Cell coordinates one step beyond the grid along a periodic axis, wrapped to its other end."""
    dims = scalars.dims
    result = cell
    for axis in ti.static(range(3)):
        if scalars.periodic[axis] > 0.0:
            if result[axis] < 0:
                result[axis] += dims[axis]
            elif result[axis] >= dims[axis]:
                result[axis] -= dims[axis]
    return result


@ti.func
def linear_cell(scalars: ti.template(), coordinates):
    dims = scalars.dims
    return (coordinates[2] * dims[1] + coordinates[1]) * dims[0] + coordinates[0]


@ti.func
def in_grid(scalars: ti.template(), cell):
    inside = True
    dims = scalars.dims
    for axis in ti.static(range(3)):
        if cell[axis] < 0 or cell[axis] >= dims[axis]:
            inside = False
    return inside


@ti.func
def inside_domain(scalars: ti.template(), position, periodic: ti.template()):
    """Whether ``position`` lies in the domain (along a periodic axis, always: it wraps)."""
    inside = True
    low, high = scalars.origin, scalars.domain_max
    for axis in ti.static(range(3)):
        if position[axis] < low[axis] or position[axis] > high[axis]:
            if ti.static(not periodic):
                inside = False
            elif scalars.periodic[axis] == 0.0:
                inside = False
    return inside


@ti.func
def plane_bit(wall):
    """The bit of ``plane_mask`` that stands for plane ``wall``."""
    return 1 << ti.min(wall, PLANE_MASK_LAST_BIT)


def bin_triangles(corners: np.ndarray, origin, dims, cell_size, margin: float):
    """The triangles (T, 3, 3) binned into every cell whose particles may come within
    ``margin`` (r_max + skin, m) of them: cells (edges ``cell_size``, m) overlapping the expanded
    bounding box and near the plane. Returns the CSR rows (start per cell, then one past the last;
    triangle indices)."""
    origin = np.asarray(origin, dtype=float)
    dims = np.asarray(dims)
    n_cells = int(np.prod(dims))
    half_diagonal = 0.5 * math.sqrt(3.0) * float(np.max(cell_size))  # at least the cell's
    cell_size = np.asarray(cell_size, dtype=float)
    cell_lists = [[] for _ in range(n_cells)]
    for t, triangle in enumerate(corners):
        low = np.floor((triangle.min(axis=0) - margin - origin) / cell_size).astype(int)
        high = np.floor((triangle.max(axis=0) + margin - origin) / cell_size).astype(int)
        low, high = np.clip(low, 0, dims - 1), np.clip(high, 0, dims - 1)
        normal = np.cross(triangle[1] - triangle[0], triangle[2] - triangle[0])
        normal /= np.linalg.norm(normal)
        ix, iy, iz = np.meshgrid(*(np.arange(low[a], high[a] + 1) for a in range(3)), indexing="ij")
        cells = np.stack([ix.ravel(), iy.ravel(), iz.ravel()], axis=1)
        centres = origin + (cells + 0.5) * cell_size
        near = np.abs((centres - triangle[0]) @ normal) <= half_diagonal + margin
        for cx, cy, cz in cells[near]:
            cell_lists[(cz * dims[1] + cy) * dims[0] + cx].append(t)
    counts = np.array([len(cell) for cell in cell_lists], dtype=np.int32)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    index = np.array([t for cell in cell_lists for t in cell] or [0], dtype=np.int32)
    return start, index


def bin_triangles_by_level(corners: np.ndarray, origin, levels: list[SizeLevel], skin: float):
    """:func:`bin_triangles` into every size level's grid (margin: the level's largest radius +
    ``skin``, m), the levels' cells one after another (as the kernels number them)."""
    starts, indices, entries = [np.zeros(1, dtype=np.int32)], [], 0
    for level in levels:
        start, index = bin_triangles(corners, origin, level.dims, level.cell_size, level.radius + skin)
        indices.append(index[: start[-1]])
        starts.append(start[1:] + entries)
        entries += int(start[-1])
    return np.concatenate(starts).astype(np.int32), np.concatenate(indices + [np.zeros(1, np.int32)]).astype(np.int32)


class NeighborList:
    """Cell grid over the domain, cell size 2 r_max + skin; pairs within r_i + r_j + skin.
    ``skin`` (m) here is the whole margin beyond contact: the motion skin plus the reach of
    any cohesion. The grid (``cell_size`` m, ``dims`` cells) reaches the kernels through the
    engine's scene scalars; the fields are the engine's (``engine.rows``, ``engine.pairs``, …).
    ``triangle_bins``: :func:`bin_triangles`' rows for a scene with mesh walls."""

    def __init__(self, engine, capacity: int, domain_min, domain_max, cell_size, dims, skin: float,
                 triangle_bins=None, n_triangles: int = 0):
        self.engine = engine
        self.kernels = engine.neighbor_kernels
        self.capacity = capacity
        self.skin = float(skin)
        self.history_size = engine.history_size
        self.cell_size, self.dims = tuple(float(edge) for edge in cell_size), tuple(int(d) for d in dims)
        self.n_cells = int(np.prod(self.dims))
        self.origin = tuple(float(v) for v in domain_min)
        self.domain_max = tuple(float(v) for v in domain_max)
        rows = self.rows = engine.rows
        self.order, self.start, self.count, self.lower = rows.order, rows.start, rows.count, rows.lower
        self.triangle_start, self.triangle_count = rows.triangle_start, rows.triangle_count
        self.total_pairs = 0  # row entries in use (each pair twice)
        self.listed = 0  # particles whose rows the list holds (the in-domain count at the last rebuild)
        self.n_triangles = n_triangles
        if triangle_bins is not None:
            start, index = triangle_bins
            write_rows(rows.cell_triangle_start, start)
            write_rows(rows.cell_triangle_index, index)
        self.total_triangle_entries = 0
        self.rebuilds = 0
        self.grown = 0  # how often the pair buffers grew

    # the growable buffers live in the engine, which keeps them for its next scene
    @property
    def pairs(self) -> "PairList":
        return self.engine.pairs

    @property
    def old_pairs(self) -> "PairList":
        return self.engine.old_pairs

    @property
    def triangle_index(self):
        return self.engine.triangle_index

    # ------------------------------------------------------------------ host side
    def rebuild(self, state, first: bool = False, triangles=None, serial: bool = False) -> dict | None:
        """Remove particles outside the domain, sort the rest into cell order, rebuild the
        list and carry the tangential histories over. Returns the removed particles' last id,
        position and velocity as a dict of NumPy arrays, or None when none left.
        ``serial`` runs every loop on one thread (small scenes: cheaper than a parallel launch)."""
        if serial:
            return self._rebuild_on_one_thread(state, first, triangles is not None and self.n_triangles > 0)
        kernels, engine = self.kernels, self.engine
        n = state.count
        if first:  # nothing listed yet: every particle's old row is empty
            kernels.save_old(n, 0, 0, engine.pairs, engine.old_pairs, serial)
        else:
            if engine.old_pairs.size < self.total_pairs:
                engine.old_pairs = PairList(engine.pairs.size, force_buffers=False, history_size=self.history_size)
            kernels.save_old(n, self.listed, self.total_pairs, engine.pairs, engine.old_pairs, serial)
        kernels.bin(n, serial)
        n_inside = kernels.place(n)
        removed = self._leaving(state, n, n_inside)
        state.permute(n, serial)
        state.count = n_inside
        kernels.walk_pairs(n_inside, engine.pairs, engine.old_pairs, False, serial)
        total = kernels.prefix_sum(self.count, self.start, n_inside)
        kernels.prefix_sum(self.rows.owned_count, self.rows.owned_start, n_inside)
        self._grow(total, 0)
        kernels.walk_pairs(n_inside, engine.pairs, engine.old_pairs, True, serial)
        kernels.link_mirrors(n_inside, engine.pairs, serial)
        self.total_pairs = total
        self.listed = n_inside  # particles whose rows the list holds
        if triangles is not None and self.n_triangles:
            kernels.walk_triangles(n_inside, engine.triangle_index, False, serial)
            entries = kernels.prefix_sum(self.triangle_count, self.triangle_start, n_inside)
            self._grow(total, entries)
            kernels.walk_triangles(n_inside, engine.triangle_index, True, serial)
            self.total_triangle_entries = entries
        self.rebuilds += 1
        kernels.remember_positions(n_inside, serial)
        return removed

    def _rebuild_on_one_thread(self, state, first: bool, with_triangles: bool):
        """:meth:`rebuild` on one thread in three launches (the same steps in the same order)."""
        kernels, engine = self.kernels, self.engine
        n = state.count
        if not first and engine.old_pairs.size < self.total_pairs:
            engine.old_pairs = PairList(engine.pairs.size, force_buffers=False, history_size=self.history_size)
        listed, total = (0, 0) if first else (self.listed, self.total_pairs)
        n_inside = kernels.sort_on_one_thread(n, listed, total, engine.pairs, engine.old_pairs)
        removed = self._leaving(state, n, n_inside)
        total, entries = (int(value) for value in kernels.count_on_one_thread(
            n, n_inside, state.n_plane_walls, engine.pairs, engine.old_pairs, with_triangles))
        state.count = n_inside
        self._grow(total, entries)
        kernels.write_on_one_thread(n_inside, engine.pairs, engine.old_pairs, engine.triangle_index, with_triangles)
        self.total_pairs = total
        self.listed = n_inside
        if with_triangles:
            self.total_triangle_entries = entries
        self.rebuilds += 1
        return removed

    def _leaving(self, state, n: int, n_inside: int):
        """The particles beyond the first ``n_inside`` of the cell order (outside the domain):
        their ids, positions and velocities before the reordering, or None."""
        if n_inside == n:
            return None
        leaving = self.order.to_numpy()[n_inside:n]
        return {"id": state.particle_id.to_numpy()[leaving], "position": state.position.to_numpy()[leaving],
                "velocity": state.velocity.to_numpy()[leaving]}

    def _grow(self, total: int, triangle_entries: int):
        """Larger pair and triangle buffers when the new list needs them (kernels compile once
        more for them; the engine keeps them for its next scene)."""
        engine = self.engine
        if total > engine.pairs.size:
            engine.pairs = PairList(int(max(total, engine.pairs.size) * GROWTH_FACTOR), history_size=self.history_size)
            self.grown += 1
        if triangle_entries > engine.triangle_index.shape[0]:
            engine.triangle_index = new_field(ti.i32, int(triangle_entries * GROWTH_FACTOR))
            self.grown += 1

    def _entries(self, n: int):
        """For every entry of the current list (memory order): the row's particle, its place in
        the row, the row's owned start, whether it is in the row's lower part, and (for the
        owned part) the pair's owned position, as NumPy arrays."""
        start = self.start.to_numpy()[: n + 1]
        total = int(start[-1])
        row = np.repeat(np.arange(n), np.diff(start))
        within = np.arange(total) - start[row]  # the entry's place in its row
        lower = self.lower.to_numpy()[:n][row]
        owned_start = self.rows.owned_start.to_numpy()[:n][row]
        return row, within, owned_start, within < lower, owned_start + within - lower

    def owned_positions(self, n: int):
        """For every entry of the current list (memory order): the row's particle, and the
        position of the pair's history (the owned part's own, the other part's through its
        mirror), as NumPy arrays."""
        row, within, owned_start, in_lower_part, position = self._entries(n)
        start = self.start.to_numpy()[row]
        mirror = self.pairs.mirror.to_numpy()
        position[in_lower_part] = mirror[(start - owned_start + within)[in_lower_part]]
        return row, position, ~in_lower_part

    def owned_pairs_numpy(self, n: int):
        """(owner, neighbour, the pair's tangential history) of every pair once, from its
        owner's row (the neighbours with larger ids), in memory order; reads no mirror."""
        row, _, _, in_lower_part, position = self._entries(n)
        owned = ~in_lower_part
        return (row[owned], self.pairs.index.to_numpy()[: len(row)][owned],
                self.pairs.history.to_numpy()[position[owned]])

    def pairs_numpy(self, n: int):
        """(row's particle, neighbour, the pair's tangential history) for every entry of the
        current list, in memory entries; a entry whose neighbour owns the pair shows the owner's
        history (through its mirror)."""
        row, position, _ = self.owned_positions(n)
        total = len(row)
        return row, self.pairs.index.to_numpy()[:total], self.pairs.history.to_numpy()[position]
