"""Broad phase: a uniform cell grid and a Verlet neighbour list with a skin.

The list is *full* (each pair appears in both particles' rows, each row sorted by particle id)
and stored compressed (``start[i]``, ``count[i]``, slots ``start[i] + k`` of a :class:`PairList`).
A pair belongs to the particle with the smaller id, its *owner*: the owner's slot holds the
pair's tangential history and, each step, the pair's force; the other particle's slot points to
it (``mirror``). The force pass so evaluates every pair once and then gathers each particle's
force from its row, in row order: no atomics, and the same sums for any thread count. The
histories are handed over from the old list to the new one at every rebuild (matched by
particle, through the reordering permutation), so friction is continuous across rebuilds.

A rebuild also removes the particles that left the domain and sorts the rest into cell order
(the particles of one cell are contiguous in memory). Its kernels are compiled once per history
length (:func:`neighbor_kernels`) and read the grid from the scene's run-time data.
"""


import functools
import math
from collections import namedtuple

import numpy as np
import taichi as ti

from .launch import LaunchCache
from .scene_data import SceneView
from .views import ARRAY, array_from, new_array
from .walls import closest_on

f64 = ti.f64
# Upper bound on the number of grid cells; beyond it the cells are made larger (memory bound).
MAX_GRID_CELLS = 1 << 24
# Initial room in the pair list, per particle; the list grows by GROWTH_FACTOR when needed.
INITIAL_PAIRS_PER_PARTICLE = 16
GROWTH_FACTOR = 1.5
# force on the owner (3), torque on the other particle (3), overlap (1)
PAIR_RESULT_SIZE = 7

# What the force pass reads of the list, in the order kernels take it.
NeighborArrays = namedtuple("NeighborArrays", (
    "start", "count", "lower", "pair_index", "pair_history", "pair_mirror", "pair_result",
    "triangle_start", "triangle_count", "triangle_index"))


class PairList:
    """The slots of the neighbour list's rows: the neighbour in each slot and, in the owner's
    slots (smaller particle id), the pair's tangential history (m) and, after pass one of a
    force pass, what the other particle takes from the pair: ``result`` = (force on the owner,
    N; contact torque on the other particle, N·m; overlap, m, 0 when apart), one 7-vector so
    that one memory access brings it. ``mirror`` gives, for each slot, the slot of the same pair
    in the neighbour's row. A new, larger PairList replaces a full one (no new compilation)."""

    def __init__(self, size: int, force_buffers: bool = True, history_size: int = 3):
        self.size = size
        self.history_size = history_size
        self.index = new_array(ti.i32, size)
        self.history = new_array(f64, size, history_size)
        buffer_size = size if force_buffers else 1
        self.mirror = new_array(ti.i32, buffer_size)
        self.result = new_array(f64, buffer_size, PAIR_RESULT_SIZE)


def cell_grid(domain_min, domain_max, max_radius: float, skin: float):
    """The cell grid over the domain: (cell edge m, cells along x, y, z), cells of edge
    2 r_max + skin, larger when there would be more than MAX_GRID_CELLS."""
    extent = np.asarray(domain_max, float) - np.asarray(domain_min, float)
    cell_size = 2.0 * max_radius + skin
    # counted in floats: a domain of any size must not overflow an integer cast
    cell_size = max(cell_size, float(np.max(extent)) / MAX_GRID_CELLS)
    while float(np.prod(np.maximum(np.ceil(extent / cell_size), 1.0))) > MAX_GRID_CELLS:
        cell_size *= 1.25
    dims = np.maximum(np.ceil(extent / cell_size), 1.0).astype(int)
    return float(cell_size), tuple(int(d) for d in dims)


@ti.func
def cell_coordinates(scene: ti.template(), position):
    relative = (position - scene.origin) / scene.cell_size
    dims = scene.dims
    return ti.Vector([ti.min(ti.max(ti.cast(ti.floor(relative[axis]), ti.i32), 0), dims[axis] - 1)
                      for axis in ti.static(range(3))])


@ti.func
def linear_cell(scene: ti.template(), coordinates):
    dims = scene.dims
    return (coordinates[2] * dims[1] + coordinates[1]) * dims[0] + coordinates[0]


@ti.func
def in_grid(scene: ti.template(), cell):
    inside = True
    dims = scene.dims
    for axis in ti.static(range(3)):
        if cell[axis] < 0 or cell[axis] >= dims[axis]:
            inside = False
    return inside


@ti.func
def inside_domain(scene: ti.template(), position):
    inside = True
    low, high = scene.origin, scene.domain_max
    for axis in ti.static(range(3)):
        if position[axis] < low[axis] or position[axis] > high[axis]:
            inside = False
    return inside


@ti.data_oriented
class NeighborKernels:
    """The rebuild's kernels, for contact histories of ``history_size`` numbers."""

    def __init__(self, history_size: int):
        self.history_size = history_size

    @ti.kernel
    def bin(self, position: ARRAY, cell_of: ARRAY, cell_count: ARRAY, scene_real: ARRAY, scene_int: ARRAY,
            n: ti.i32, serial: ti.template()):
        scene = ti.static(SceneView((scene_real, scene_int)))
        n_cells = scene.n_cells
        ti.loop_config(serialize=serial)
        for c in range(n_cells + 1):
            cell_count[c] = 0
        ti.loop_config(serialize=serial)
        for i in range(n):
            cell = n_cells
            if inside_domain(scene, position[i]):
                cell = linear_cell(scene, cell_coordinates(scene, position[i]))
            cell_of[i] = cell
            ti.atomic_add(cell_count[cell], 1)

    @ti.kernel
    def place(self, cell_of: ARRAY, cell_count: ARRAY, cell_start: ARRAY, cell_fill: ARRAY, order: ARRAY,
              scene_real: ARRAY, scene_int: ARRAY, n: ti.i32) -> ti.i32:
        """Counting sort by cell, serial so that the order is the same for any thread count."""
        n_cells = ti.static(SceneView((scene_real, scene_int))).n_cells
        running = 0
        ti.loop_config(serialize=True)
        for c in range(n_cells + 1):
            cell_start[c] = running
            running += cell_count[c]
            cell_fill[c] = 0
        cell_start[n_cells + 1] = running
        ti.loop_config(serialize=True)
        for i in range(n):
            cell = cell_of[i]
            order[cell_start[cell] + cell_fill[cell]] = i
            cell_fill[cell] += 1
        return cell_start[n_cells]

    @ti.kernel
    def walk_pairs(self, position: ARRAY, radius: ARRAY, particle_id: ARRAY, start: ARRAY, count: ARRAY,
                   lower: ARRAY, old_start: ARRAY, old_count: ARRAY, order: ARRAY, cell_start: ARRAY,
                   index: ARRAY, history: ARRAY, old_index: ARRAY, old_history: ARRAY, scene_real: ARRAY,
                   scene_int: ARRAY, n: ti.i32, write: ti.template(), serial: ti.template()):
        """Visit every pair within r_i + r_j + skin: count them per particle, or (``write``)
        store them from ``start[s]`` on, each with its history carried over from the old list
        (found through the reordering ``order``; only the owner's slot holds one), and sort
        each row by particle id, so that a particle sums its contact forces in the same order
        whatever the memory order and whenever the list was rebuilt (a resumed run repeats the
        original bit for bit)."""
        scene = ti.static(SceneView((scene_real, scene_int)))
        skin = scene.skin
        ti.loop_config(serialize=serial)
        for s in range(n):
            home = cell_coordinates(scene, position[s])
            found = 0
            slot = start[s]
            old_first = old_start[order[s]]
            old_last = old_first + old_count[order[s]]
            for offset in ti.grouped(ti.ndrange((-1, 2), (-1, 2), (-1, 2))):
                cell = home + offset
                if in_grid(scene, cell):
                    c = linear_cell(scene, cell)
                    for t in range(cell_start[c], cell_start[c + 1]):
                        cutoff = radius[s] + radius[t] + skin
                        if t != s and (position[t] - position[s]).norm_sqr() < cutoff * cutoff:
                            found += 1
                            if ti.static(write):
                                index[slot] = t
                                carried = ti.Vector([0.0] * self.history_size, dt=f64)
                                if particle_id[t] > particle_id[s]:  # s owns the pair's history
                                    for m in range(old_first, old_last):
                                        if old_index[m] == order[t]:
                                            carried = old_history[m]
                                            break
                                history[slot] = carried
                                slot += 1
            if ti.static(write):
                first = start[s]
                for k in range(first + 1, slot):  # insertion sort: rows are short
                    moving_index, moving_history = index[k], history[k]
                    moving_id = particle_id[moving_index]
                    m = k - 1
                    while m >= first:  # (Taichi's `and` does not short-circuit: no index[first − 1])
                        if particle_id[index[m]] <= moving_id:
                            break
                        index[m + 1] = index[m]
                        history[m + 1] = history[m]
                        m -= 1
                    index[m + 1] = moving_index
                    history[m + 1] = moving_history
                own_id = particle_id[s]
                below = 0
                for k in range(first, slot):
                    if particle_id[index[k]] < own_id:
                        below += 1
                lower[s] = below
            if ti.static(not write):
                count[s] = found

    @ti.kernel
    def link_mirrors(self, start: ARRAY, count: ARRAY, lower: ARRAY, index: ARRAY, mirror: ARRAY, n: ti.i32,
                     serial: ti.template()):
        """mirror[slot of q in row p] = slot of p in row q, for the neighbours q that own the
        pair (the first ``lower[p]`` slots; p sits in the owned part of q's row; rows are
        short: a linear search)."""
        ti.loop_config(serialize=serial)
        for p in range(n):
            for slot in range(start[p], start[p] + lower[p]):
                q = index[slot]
                for other in range(start[q] + lower[q], start[q] + count[q]):
                    if index[other] == p:
                        mirror[slot] = other
                        break

    @ti.kernel
    def walk_triangles(self, position: ARRAY, radius: ARRAY, cell_triangle_start: ARRAY,
                       cell_triangle_index: ARRAY, triangle_start: ARRAY, triangle_count: ARRAY,
                       triangle_index: ARRAY, corner_a: ARRAY, corner_b: ARRAY, corner_c: ARRAY,
                       scene_real: ARRAY, scene_int: ARRAY, n: ti.i32, write: ti.template(),
                       serial: ti.template()):
        """Visit the triangles within r + skin of each particle (among those binned into its
        cell): count them, or (``write``) store them from ``triangle_start[s]`` on."""
        scene = ti.static(SceneView((scene_real, scene_int)))
        corners = ti.static(_Corners(corner_a, corner_b, corner_c))
        skin = scene.skin
        ti.loop_config(serialize=serial)
        for s in range(n):
            c = linear_cell(scene, cell_coordinates(scene, position[s]))
            found = 0
            for entry in range(cell_triangle_start[c], cell_triangle_start[c + 1]):
                t = cell_triangle_index[entry]
                point, _ = closest_on(corners, t, position[s])
                cutoff = radius[s] + skin
                if (position[s] - point).norm_sqr() < cutoff * cutoff:
                    if ti.static(write):
                        triangle_index[triangle_start[s] + found] = t
                    found += 1
            if ti.static(not write):
                triangle_count[s] = found

    @ti.kernel
    def prefix_sum(self, count: ARRAY, start: ARRAY, n: ti.i32) -> ti.i32:
        """start[s] = count[0] + … + count[s − 1], serially (deterministic); returns the total."""
        running = 0
        ti.loop_config(serialize=True)
        for s in range(n):
            start[s] = running
            running += count[s]
        start[n] = running
        return running

    @ti.kernel
    def save_old(self, start: ARRAY, count: ARRAY, old_start: ARRAY, old_count: ARRAY, index: ARRAY,
                 history: ARRAY, old_index: ARRAY, old_history: ARRAY, n: ti.i32, listed: ti.i32, total: ti.i32,
                 serial: ti.template()):
        """Keep the list for the next rebuild's history carry-over: the rows of the ``listed``
        particles of the last rebuild, and empty rows for particles inserted since (their slots
        hold stale rows of particles that have left)."""
        ti.loop_config(serialize=serial)
        for s in range(n):
            if s < listed:
                old_start[s] = start[s]
                old_count[s] = count[s]
            else:
                old_start[s] = 0
                old_count[s] = 0
        ti.loop_config(serialize=serial)
        for k in range(total):
            old_index[k] = index[k]
            old_history[k] = history[k]

    @ti.kernel
    def remember_positions(self, position: ARRAY, position_at_rebuild: ARRAY, n: ti.i32, serial: ti.template()):
        ti.loop_config(serialize=serial)
        for s in range(n):
            position_at_rebuild[s] = position[s]

    @ti.kernel
    def clear_old(self, old_start: ARRAY, old_count: ARRAY, n: ti.i32, serial: ti.template()):
        ti.loop_config(serialize=serial)
        for s in range(n):
            old_start[s] = 0
            old_count[s] = 0


# the corners alone, for the closest point during the rebuild
_Corners = namedtuple("_Corners", "corner_a corner_b corner_c")


@functools.lru_cache(maxsize=None)
def neighbor_kernels(history_size: int) -> NeighborKernels:
    """The one :class:`NeighborKernels` of this process for ``history_size``."""
    return NeighborKernels(history_size)


class NeighborList:
    """Cell grid over the domain, cell size 2 r_max + skin; pairs within r_i + r_j + skin.
    ``skin`` (m) here is the whole margin beyond contact: the motion skin plus the reach of
    any cohesion; ``history_size``: numbers per contact history. The grid's origin, cell edge
    and dimensions reach the kernels through ``scene`` (:class:`tdem.engine.scene_data.SceneData`)."""

    def __init__(self, capacity: int, domain_min, domain_max, max_radius: float, skin: float,
                 history_size: int = 3):
        self.capacity = capacity
        self.skin = float(skin)
        self.history_size = history_size
        self.kernels = neighbor_kernels(history_size)
        self.launch = LaunchCache()
        self.cell_size, self.dims = cell_grid(domain_min, domain_max, max_radius, self.skin)
        self.n_cells = int(np.prod(self.dims))
        self.origin = tuple(float(v) for v in domain_min)
        self.domain_max = tuple(float(v) for v in domain_max)
        self.scene = None  # the scene's run-time data, handed in by the Simulation (attach)

        self.cell_of = new_array(ti.i32, capacity)
        self.cell_count = new_array(ti.i32, self.n_cells + 1)  # last bucket: out of domain
        self.cell_start = new_array(ti.i32, self.n_cells + 2)
        self.cell_fill = new_array(ti.i32, self.n_cells + 1)
        self.order = new_array(ti.i32, capacity)  # new slot → old slot
        self.start = new_array(ti.i32, capacity + 1)
        self.count = new_array(ti.i32, capacity)
        # slots start[i] .. start[i] + lower[i] − 1 hold neighbours with smaller ids
        self.lower = new_array(ti.i32, capacity)
        self.old_start = new_array(ti.i32, capacity + 1)
        self.old_count = new_array(ti.i32, capacity)
        self.pairs = PairList(max(INITIAL_PAIRS_PER_PARTICLE * capacity, 64), history_size=history_size)
        self.old_pairs = PairList(self.pairs.size, force_buffers=False, history_size=self.history_size)
        self.total_pairs = 0  # row entries in use (each pair twice)
        self.listed = 0  # particles whose rows the list holds (the in-domain count at the last rebuild)
        # triangle candidates per particle (CSR), from triangles binned into the cells
        self.n_triangles = 0
        self.triangle_start = new_array(ti.i32, capacity + 1)
        self.triangle_count = new_array(ti.i32, capacity)
        self.triangle_index = new_array(ti.i32, max(4 * capacity, 64))
        self.cell_triangle_start = new_array(ti.i32, self.n_cells + 1)
        self.cell_triangle_index = new_array(ti.i32, 1)
        self.total_triangle_entries = 0
        self.rebuilds = 0
        self.grown = 0  # how often the pair buffers grew
        self.generation = 0  # counts replaced buffers: kernels prepared with the old ones are stale

    @property
    def arrays(self) -> NeighborArrays:
        """What the force pass reads, current buffers."""
        pairs = self.pairs
        return NeighborArrays(self.start, self.count, self.lower, pairs.index, pairs.history, pairs.mirror,
                              pairs.result, self.triangle_start, self.triangle_count, self.triangle_index)

    def attach(self, scene):
        """Hand in the scene's run-time data (grid, skin) before the first rebuild."""
        self.scene = scene

    def bin_triangles(self, corners: np.ndarray, max_radius: float):
        """Bin triangles (T, 3, 3) into every cell whose particles may come within
        r_max + skin of them: cells overlapping the expanded bounding box and near the plane."""
        self.n_triangles = len(corners)
        margin = max_radius + self.skin
        origin = np.asarray(self.origin)
        dims = np.asarray(self.dims)
        half_diagonal = 0.5 * math.sqrt(3.0) * self.cell_size
        cell_lists = [[] for _ in range(self.n_cells)]
        for t, triangle in enumerate(corners):
            low = np.floor((triangle.min(axis=0) - margin - origin) / self.cell_size).astype(int)
            high = np.floor((triangle.max(axis=0) + margin - origin) / self.cell_size).astype(int)
            low, high = np.clip(low, 0, dims - 1), np.clip(high, 0, dims - 1)
            normal = np.cross(triangle[1] - triangle[0], triangle[2] - triangle[0])
            normal /= np.linalg.norm(normal)
            ix, iy, iz = np.meshgrid(*(np.arange(low[a], high[a] + 1) for a in range(3)), indexing="ij")
            cells = np.stack([ix.ravel(), iy.ravel(), iz.ravel()], axis=1)
            centres = origin + (cells + 0.5) * self.cell_size
            near = np.abs((centres - triangle[0]) @ normal) <= half_diagonal + margin
            for cx, cy, cz in cells[near]:
                cell_lists[(cz * self.dims[1] + cy) * self.dims[0] + cx].append(t)
        counts = np.array([len(cell) for cell in cell_lists], dtype=np.int32)
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        index = np.array([t for cell in cell_lists for t in cell] or [0], dtype=np.int32)
        self.cell_triangle_start = array_from(start, ti.i32)
        self.cell_triangle_index = array_from(index, ti.i32)

    def _replaced_buffers(self):
        self.launch.clear()
        self.generation += 1

    # ------------------------------------------------------------------ host side
    def rebuild(self, state, first: bool = False, triangles=None, serial: bool = False) -> np.ndarray:
        """Remove particles outside the domain, sort the rest into cell order, rebuild the
        list and carry the tangential histories over. Returns the old slots of the removed
        particles' data as a dict of NumPy arrays (id, position, velocity), possibly empty.
        ``serial`` runs every loop on one thread (small scenes: cheaper than a parallel launch)."""
        kernels, launch, scene = self.kernels, self.launch, self.scene.arrays
        n = state.count
        if first:
            launch(kernels.clear_old, self.old_start, self.old_count, n, serial)
        else:
            if self.old_pairs.size < self.total_pairs:
                self.old_pairs = PairList(self.pairs.size, force_buffers=False, history_size=self.history_size)
                self._replaced_buffers()
            pairs, old = self.pairs, self.old_pairs
            launch(kernels.save_old, self.start, self.count, self.old_start, self.old_count, pairs.index,
                   pairs.history, old.index, old.history, n, self.listed, self.total_pairs, serial)
        launch(kernels.bin, state.position, self.cell_of, self.cell_count, *scene, n, serial)
        n_inside = launch(kernels.place, self.cell_of, self.cell_count, self.cell_start, self.cell_fill, self.order,
                          *scene, n)
        removed = None
        if n_inside < n:
            leaving = self.order.to_numpy()[n_inside:n]
            removed = {
                "id": state.particle_id.to_numpy()[leaving],
                "position": state.position.to_numpy()[leaving],
                "velocity": state.velocity.to_numpy()[leaving],
            }
        state.permute(self.order, n, serial)
        state.count = n_inside
        for write in (False, True):
            if write:
                total = launch(kernels.prefix_sum, self.count, self.start, n_inside)
                if total > self.pairs.size:
                    self.pairs = PairList(int(max(total, self.pairs.size) * GROWTH_FACTOR),
                                          history_size=self.history_size)
                    self.grown += 1
                    self._replaced_buffers()
            pairs, old = self.pairs, self.old_pairs
            launch(kernels.walk_pairs, state.position, state.radius, state.particle_id, self.start, self.count,
                   self.lower, self.old_start, self.old_count, self.order, self.cell_start, pairs.index,
                   pairs.history, old.index, old.history, *scene, n_inside, write, serial)
        launch(kernels.link_mirrors, self.start, self.count, self.lower, self.pairs.index, self.pairs.mirror,
               n_inside, serial)
        self.total_pairs = total
        self.listed = n_inside  # particles whose rows the list holds
        if triangles is not None and self.n_triangles:
            corners = triangles.arrays[:3]
            for write in (False, True):
                if write:
                    entries = launch(kernels.prefix_sum, self.triangle_count, self.triangle_start, n_inside)
                    if entries > self.triangle_index.shape[0]:
                        self.triangle_index = new_array(ti.i32, int(entries * GROWTH_FACTOR))
                        self.grown += 1
                        self._replaced_buffers()
                launch(kernels.walk_triangles, state.position, state.radius, self.cell_triangle_start,
                       self.cell_triangle_index, self.triangle_start, self.triangle_count, self.triangle_index,
                       *corners, *scene, n_inside, write, serial)
            self.total_triangle_entries = entries
        self.rebuilds += 1
        launch(kernels.remember_positions, state.position, state.position_at_rebuild, n_inside, serial)
        return removed

    def pairs_numpy(self, n: int):
        """(row's particle, neighbour, the pair's tangential history) for every slot of the
        current list, in memory slots; a slot whose neighbour owns the pair shows the owner's
        history (through its mirror)."""
        start = self.start.to_numpy()[: n + 1]
        total = int(start[-1])
        row = np.repeat(np.arange(n), np.diff(start))
        all_history = self.pairs.history.to_numpy()
        history = all_history[:total].copy()
        in_lower_part = np.arange(total) - start[row] < self.lower.to_numpy()[row]
        history[in_lower_part] = all_history[self.pairs.mirror.to_numpy()[:total][in_lower_part]]
        return row, self.pairs.index.to_numpy()[:total], history
