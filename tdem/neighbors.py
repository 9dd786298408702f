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
(the particles of one cell are contiguous in memory).
"""

import math

import numpy as np
import taichi as ti

f64 = ti.f64
# Upper bound on the number of grid cells; beyond it the cells are made larger (memory bound).
MAX_GRID_CELLS = 1 << 24
# Initial room in the pair list, per particle; the list grows by GROWTH_FACTOR when needed.
INITIAL_PAIRS_PER_PARTICLE = 16
GROWTH_FACTOR = 1.5
# force on the owner (3), torque on the other particle (3), overlap (1)
PAIR_RESULT_SIZE = 7


@ti.data_oriented
class PairList:
    """The slots of the neighbour list's rows: the neighbour in each slot and, in the owner's
    slots (smaller particle id), the pair's tangential history (m) and, after pass one of a
    force pass, what the other particle takes from the pair: ``result`` = (force on the owner,
    N; contact torque on the other particle, N·m; overlap, m, 0 when apart), one 7-vector so
    that one memory access brings it. ``mirror`` gives, for each slot, the slot of the same pair
    in the neighbour's row. A new, larger PairList replaces a full one (kernels recompile)."""

    def __init__(self, size: int, force_buffers: bool = True, history_size: int = 3):
        self.size = size
        self.history_size = history_size
        self.index = ti.field(ti.i32, shape=size)
        self.history = ti.Vector.field(history_size, f64, shape=size)
        buffer_size = size if force_buffers else 1
        self.mirror = ti.field(ti.i32, shape=buffer_size)
        self.result = ti.Vector.field(PAIR_RESULT_SIZE, f64, shape=buffer_size)


@ti.data_oriented
class NeighborList:
    """Cell grid over the domain, cell size 2 r_max + skin; pairs within r_i + r_j + skin.
    ``skin`` (m) here is the whole margin beyond contact: the motion skin plus the reach of
    any cohesion; ``history_size``: numbers per contact history."""

    def __init__(self, capacity: int, domain_min, domain_max, max_radius: float, skin: float,
                 history_size: int = 3):
        self.capacity = capacity
        self.skin = float(skin)
        self.history_size = history_size
        extent = np.asarray(domain_max, float) - np.asarray(domain_min, float)
        cell_size = 2.0 * max_radius + self.skin
        # counted in floats: a domain of any size must not overflow an integer cast
        cell_size = max(cell_size, float(np.max(extent)) / MAX_GRID_CELLS)
        while float(np.prod(np.maximum(np.ceil(extent / cell_size), 1.0))) > MAX_GRID_CELLS:
            cell_size *= 1.25
        dims = np.maximum(np.ceil(extent / cell_size), 1.0).astype(int)
        self.cell_size = float(cell_size)
        self.dims = tuple(int(d) for d in dims)
        self.n_cells = int(np.prod(dims))
        self.origin = tuple(float(v) for v in domain_min)
        self.domain_max = tuple(float(v) for v in domain_max)

        self.cell_of = ti.field(ti.i32, shape=capacity)
        self.cell_count = ti.field(ti.i32, shape=self.n_cells + 1)  # last bucket: out of domain
        self.cell_start = ti.field(ti.i32, shape=self.n_cells + 2)
        self.cell_fill = ti.field(ti.i32, shape=self.n_cells + 1)
        self.order = ti.field(ti.i32, shape=capacity)  # new slot → old slot
        self.start = ti.field(ti.i32, shape=capacity + 1)
        self.count = ti.field(ti.i32, shape=capacity)
        # slots start[i] .. start[i] + lower[i] − 1 hold neighbours with smaller ids
        self.lower = ti.field(ti.i32, shape=capacity)
        self.old_start = ti.field(ti.i32, shape=capacity + 1)
        self.old_count = ti.field(ti.i32, shape=capacity)
        self.pairs = PairList(max(INITIAL_PAIRS_PER_PARTICLE * capacity, 64), history_size=history_size)
        self.old_pairs = PairList(self.pairs.size, force_buffers=False, history_size=self.history_size)
        self.total_pairs = 0  # row entries in use (each pair twice)
        self.listed = 0  # particles whose rows the list holds (the in-domain count at the last rebuild)
        # triangle candidates per particle (CSR), from triangles binned into the cells
        self.n_triangles = 0
        self.triangle_start = ti.field(ti.i32, shape=capacity + 1)
        self.triangle_count = ti.field(ti.i32, shape=capacity)
        self.triangle_index = ti.field(ti.i32, shape=max(4 * capacity, 64))
        self.cell_triangle_start = None
        self.cell_triangle_index = None
        self.total_triangle_entries = 0
        self.rebuilds = 0
        self.grown = 0  # how often the pair buffers grew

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
        self.cell_triangle_start = ti.field(ti.i32, shape=self.n_cells + 1)
        self.cell_triangle_index = ti.field(ti.i32, shape=len(index))
        self.cell_triangle_start.from_numpy(start)
        self.cell_triangle_index.from_numpy(index)

    # ------------------------------------------------------------------ grid helpers
    @ti.func
    def cell_coordinates(self, position):
        origin = ti.Vector([self.origin[0], self.origin[1], self.origin[2]], dt=f64)
        relative = (position - origin) / self.cell_size
        return ti.Vector([ti.min(ti.max(ti.cast(ti.floor(relative[axis]), ti.i32), 0), self.dims[axis] - 1)
                          for axis in ti.static(range(3))])

    @ti.func
    def linear_cell(self, coordinates):
        return (coordinates[2] * self.dims[1] + coordinates[1]) * self.dims[0] + coordinates[0]

    @ti.func
    def in_grid(self, cell):
        inside = True
        for axis in ti.static(range(3)):
            if cell[axis] < 0 or cell[axis] >= self.dims[axis]:
                inside = False
        return inside

    @ti.func
    def inside_domain(self, position):
        inside = True
        for axis in ti.static(range(3)):
            if position[axis] < self.origin[axis] or position[axis] > self.domain_max[axis]:
                inside = False
        return inside

    # ------------------------------------------------------------------ kernels
    @ti.kernel
    def _bin(self, position: ti.template(), n: ti.i32, serial: ti.template()):
        ti.loop_config(serialize=serial)
        for c in range(self.n_cells + 1):
            self.cell_count[c] = 0
        ti.loop_config(serialize=serial)
        for i in range(n):
            cell = self.n_cells
            if self.inside_domain(position[i]):
                cell = self.linear_cell(self.cell_coordinates(position[i]))
            self.cell_of[i] = cell
            ti.atomic_add(self.cell_count[cell], 1)

    @ti.kernel
    def _place(self, n: ti.i32) -> ti.i32:
        """Counting sort by cell, serial so that the order is the same for any thread count."""
        running = 0
        ti.loop_config(serialize=True)
        for c in range(self.n_cells + 1):
            self.cell_start[c] = running
            running += self.cell_count[c]
            self.cell_fill[c] = 0
        self.cell_start[self.n_cells + 1] = running
        ti.loop_config(serialize=True)
        for i in range(n):
            cell = self.cell_of[i]
            self.order[self.cell_start[cell] + self.cell_fill[cell]] = i
            self.cell_fill[cell] += 1
        return self.cell_start[self.n_cells]

    @ti.kernel
    def _walk_pairs(self, position: ti.template(), radius: ti.template(), particle_id: ti.template(),
                    n: ti.i32, pairs: ti.template(), old_pairs: ti.template(), write: ti.template(),
                    serial: ti.template()):
        """Visit every pair within r_i + r_j + skin: count them per particle, or (``write``)
        store them from ``start[s]`` on, each with its history carried over from the old list
        (found through the reordering ``order``; only the owner's slot holds one), and sort
        each row by particle id, so that a
        particle sums its contact forces in the same order whatever the memory order and
        whenever the list was rebuilt (a resumed run repeats the original bit for bit)."""
        index, history = ti.static(pairs.index, pairs.history)
        old_index, old_history = ti.static(old_pairs.index, old_pairs.history)
        ti.loop_config(serialize=serial)
        for s in range(n):
            home = self.cell_coordinates(position[s])
            found = 0
            slot = self.start[s]
            old_first = self.old_start[self.order[s]]
            old_last = old_first + self.old_count[self.order[s]]
            for offset in ti.grouped(ti.ndrange((-1, 2), (-1, 2), (-1, 2))):
                cell = home + offset
                if self.in_grid(cell):
                    c = self.linear_cell(cell)
                    for t in range(self.cell_start[c], self.cell_start[c + 1]):
                        cutoff = radius[s] + radius[t] + self.skin
                        if t != s and (position[t] - position[s]).norm_sqr() < cutoff * cutoff:
                            found += 1
                            if ti.static(write):
                                index[slot] = t
                                carried = ti.Vector([0.0] * self.history_size, dt=f64)
                                if particle_id[t] > particle_id[s]:  # s owns the pair's history
                                    for m in range(old_first, old_last):
                                        if old_index[m] == self.order[t]:
                                            carried = old_history[m]
                                            break
                                history[slot] = carried
                                slot += 1
            if ti.static(write):
                first = self.start[s]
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
                lower = 0
                for k in range(first, slot):
                    if particle_id[index[k]] < own_id:
                        lower += 1
                self.lower[s] = lower
            if ti.static(not write):
                self.count[s] = found

    @ti.kernel
    def _link_mirrors(self, n: ti.i32, pairs: ti.template(), serial: ti.template()):
        """mirror[slot of q in row p] = slot of p in row q, for the neighbours q that own the
        pair (the first ``lower[p]`` slots; p sits in the owned part of q's row; rows are
        short: a linear search)."""
        ti.loop_config(serialize=serial)
        for p in range(n):
            for slot in range(self.start[p], self.start[p] + self.lower[p]):
                q = pairs.index[slot]
                for other in range(self.start[q] + self.lower[q], self.start[q] + self.count[q]):
                    if pairs.index[other] == p:
                        pairs.mirror[slot] = other
                        break

    @ti.kernel
    def _walk_triangles(self, position: ti.template(), radius: ti.template(), n: ti.i32,
                        triangles: ti.template(), index: ti.template(), write: ti.template(),
                        serial: ti.template()):
        """Visit the triangles within r + skin of each particle (among those binned into its
        cell): count them, or (``write``) store them from ``triangle_start[s]`` on."""
        ti.loop_config(serialize=serial)
        for s in range(n):
            c = self.linear_cell(self.cell_coordinates(position[s]))
            found = 0
            for entry in range(self.cell_triangle_start[c], self.cell_triangle_start[c + 1]):
                t = self.cell_triangle_index[entry]
                point, _ = triangles.closest(t, position[s])
                cutoff = radius[s] + self.skin
                if (position[s] - point).norm_sqr() < cutoff * cutoff:
                    if ti.static(write):
                        index[self.triangle_start[s] + found] = t
                    found += 1
            if ti.static(not write):
                self.triangle_count[s] = found

    @ti.kernel
    def _prefix_sum(self, count: ti.template(), start: ti.template(), n: ti.i32) -> ti.i32:
        """start[s] = count[0] + … + count[s − 1], serially (deterministic); returns the total."""
        running = 0
        ti.loop_config(serialize=True)
        for s in range(n):
            start[s] = running
            running += count[s]
        start[n] = running
        return running

    @ti.kernel
    def _save_old(self, n: ti.i32, listed: ti.i32, total: ti.i32, pairs: ti.template(), old_pairs: ti.template(),
                  serial: ti.template()):
        """Keep the list for the next rebuild's history carry-over: the rows of the ``listed``
        particles of the last rebuild, and empty rows for particles inserted since (their slots
        hold stale rows of particles that have left)."""
        ti.loop_config(serialize=serial)
        for s in range(n):
            if s < listed:
                self.old_start[s] = self.start[s]
                self.old_count[s] = self.count[s]
            else:
                self.old_start[s] = 0
                self.old_count[s] = 0
        ti.loop_config(serialize=serial)
        for k in range(total):
            old_pairs.index[k] = pairs.index[k]
            old_pairs.history[k] = pairs.history[k]

    @ti.kernel
    def _remember_positions(self, position: ti.template(), position_at_rebuild: ti.template(), n: ti.i32,
                            serial: ti.template()):
        ti.loop_config(serialize=serial)
        for s in range(n):
            position_at_rebuild[s] = position[s]

    @ti.kernel
    def _clear_old(self, n: ti.i32, serial: ti.template()):
        ti.loop_config(serialize=serial)
        for s in range(n):
            self.old_start[s] = 0
            self.old_count[s] = 0

    # ------------------------------------------------------------------ host side
    def rebuild(self, state, first: bool = False, triangles=None, serial: bool = False) -> np.ndarray:
        """Remove particles outside the domain, sort the rest into cell order, rebuild the
        list and carry the tangential histories over. Returns the old slots of the removed
        particles' data as a dict of NumPy arrays (id, position, velocity), possibly empty.
        ``serial`` runs every loop on one thread (small scenes: cheaper than a parallel launch)."""
        n = state.count
        if first:
            self._clear_old(n, serial)
        else:
            if self.old_pairs.size < self.total_pairs:
                self.old_pairs = PairList(self.pairs.size, force_buffers=False, history_size=self.history_size)
            self._save_old(n, self.listed, self.total_pairs, self.pairs, self.old_pairs, serial)
        self._bin(state.position, n, serial)
        n_inside = self._place(n)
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
        walk = (state.position, state.radius, n_inside)
        self._walk_pairs(state.position, state.radius, state.particle_id, n_inside, self.pairs,
                         self.old_pairs, False, serial)
        total = self._prefix_sum(self.count, self.start, n_inside)
        if total > self.pairs.size:
            self.pairs = PairList(int(max(total, self.pairs.size) * GROWTH_FACTOR), history_size=self.history_size)
            self.grown += 1
        self._walk_pairs(state.position, state.radius, state.particle_id, n_inside, self.pairs,
                         self.old_pairs, True, serial)
        self._link_mirrors(n_inside, self.pairs, serial)
        self.total_pairs = total
        self.listed = n_inside  # particles whose rows the list holds
        if triangles is not None and self.n_triangles:
            self._walk_triangles(*walk, triangles, self.triangle_index, False, serial)
            entries = self._prefix_sum(self.triangle_count, self.triangle_start, n_inside)
            if entries > self.triangle_index.shape[0]:
                self.triangle_index = ti.field(ti.i32, shape=int(entries * GROWTH_FACTOR))
                self.grown += 1
            self._walk_triangles(*walk, triangles, self.triangle_index, True, serial)
            self.total_triangle_entries = entries
        self.rebuilds += 1
        self._remember_positions(state.position, state.position_at_rebuild, n_inside, serial)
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

