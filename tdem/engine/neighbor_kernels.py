"""The neighbour list's rebuild kernels (:class:`NeighborKernels`): bin the particles into the
cell grid, sort them into cell order, walk each cell's neighbourhood for pairs, plane walls and
triangle candidates, and carry the tangential histories over to the new list. The list they
fill and its host side are :mod:`tdem.engine.neighbors`."""
from tdem.backend.taichi_api import ti
from tdem.engine.neighbors import (cell_coordinates, f64, home_cell, in_grid, inside_domain, level_cell_coordinates,
                                   level_linear_cell, linear_cell, minimum_image, plane_bit, wrapped_cell)
from tdem.engine.scene_data import LEVEL_CELL_SIZE, LEVEL_DIMS, LEVEL_RADIUS
from tdem.engine.walls import closest_on, signed_distance


@ti.func
def _forget_old_row(rows: ti.template(), s):
    """Particle s had no row in the previous list (nothing to carry over)."""
    rows.old_start[s] = 0
    rows.old_count[s] = 0
    rows.old_lower[s] = 0
    rows.old_owned_start[s] = 0


@ti.data_oriented
class NeighborKernels:
    """The rebuild's kernels for an engine's rows (``engine.rows``) and scene scalars; the pair
    buffers and the triangle candidates come as arguments (they grow)."""

    def __init__(self, engine):
        self.engine = engine
        self.history_size = engine.history_size
        self.periodic = engine.forces.periodic  # compile the periodic images in
        self.levels = engine.forces.sized  # sizes drawn per particle: a grid per size level

    # A rebuild on one thread in three launches (a dozen launches' Python cost, ~1 ms, was most
    # of a small scene's rebuild): sort; permute and count; write. The host reads the particles
    # that left between the first two and grows the buffers between the last two.
    @ti.kernel
    def sort_on_one_thread(self, n: ti.i32, listed: ti.i32, total: ti.i32, pairs: ti.template(),
                           old_pairs: ti.template()) -> ti.i32:
        """Keep the old list (``listed`` rows, ``total`` entries; 0 and 0 forgets it), bin
        particles [0, n) into cells and sort them by cell; returns those inside the domain."""
        self._save_old(n, listed, total, pairs, old_pairs, True)
        self._bin(n, True)
        return self._place(n)

    @ti.kernel
    def count_on_one_thread(self, n: ti.i32, n_inside: ti.i32, n_planes: ti.i32, pairs: ti.template(),
                            old_pairs: ti.template(), with_triangles: ti.template()) -> ti.types.vector(2, ti.i32):
        """Reorder the particles into cell order, count every row (and the triangle
        candidates) and place the rows; returns (list entries, triangle entries)."""
        rows = ti.static(self.engine.rows)
        self.engine.state_kernels.permute_rows(n, n_planes, True)
        self._walk_pairs(n_inside, pairs, old_pairs, False, True)
        total = self._prefix_sum(rows.count, rows.start, n_inside)
        self._prefix_sum(rows.owned_count, rows.owned_start, n_inside)
        entries = 0
        if ti.static(with_triangles):
            self._walk_triangles(n_inside, self.engine.triangle_index, False, True)
            entries = self._prefix_sum(rows.triangle_count, rows.triangle_start, n_inside)
        return ti.Vector([total, entries])

    @ti.kernel
    def write_on_one_thread(self, n_inside: ti.i32, pairs: ti.template(), old_pairs: ti.template(),
                            triangle_index: ti.template(), with_triangles: ti.template()):
        """Fill the rows (histories carried over), link the mirrors, list the triangle
        candidates, remember where the particles were."""
        self._walk_pairs(n_inside, pairs, old_pairs, True, True)
        self._link_mirrors(n_inside, pairs, True)
        if ti.static(with_triangles):
            self._walk_triangles(n_inside, triangle_index, True, True)
        self._remember_positions(n_inside, True)

    @ti.kernel
    def bin(self, n: ti.i32, serial: ti.template()):
        self._bin(n, serial)

    @ti.func
    def _bin(self, n: ti.i32, serial: ti.template()):
        rows, scalars, state = ti.static(self.engine.rows, self.engine.scalars, self.engine.state)
        n_cells = scalars.n_cells
        ti.loop_config(serialize=serial)
        for c in range(n_cells + 1):
            rows.cell_count[c] = 0
        ti.loop_config(serialize=serial)
        for i in range(n):
            cell = n_cells
            if inside_domain(scalars, state.position[i], self.periodic):
                cell = home_cell(scalars, state.position[i], state.radius[i], self.levels)
            rows.cell_of[i] = cell
            ti.atomic_add(rows.cell_count[cell], 1)

    @ti.kernel
    def place(self, n: ti.i32) -> ti.i32:
        return self._place(n)

    @ti.func
    def _place(self, n: ti.i32):
        """Counting sort by cell, serial so that the order is the same for any thread count."""
        rows, scalars = ti.static(self.engine.rows, self.engine.scalars)
        n_cells = scalars.n_cells
        running = 0
        ti.loop_config(serialize=True)
        for c in range(n_cells + 1):
            rows.cell_start[c] = running
            running += rows.cell_count[c]
            rows.cell_fill[c] = 0
        rows.cell_start[n_cells + 1] = running
        ti.loop_config(serialize=True)
        for i in range(n):
            cell = rows.cell_of[i]
            rows.order[rows.cell_start[cell] + rows.cell_fill[cell]] = i
            rows.cell_fill[cell] += 1
        return rows.cell_start[n_cells]

    @ti.kernel
    def walk_pairs(self, n: ti.i32, pairs: ti.template(), old_pairs: ti.template(), write: ti.template(),
                   serial: ti.template()):
        self._walk_pairs(n, pairs, old_pairs, write, serial)

    @ti.func
    def _walk_pairs(self, n: ti.i32, pairs: ti.template(), old_pairs: ti.template(), write: ti.template(),
                   serial: ti.template()):
        """Visit every pair within r_i + r_j + skin: count them per particle (all, and those
        with smaller ids), or (``write``) store them from ``start[s]`` on, sort each row by
        particle id, so that a particle sums its contact forces in the same order whatever the
        memory order and whenever the list was rebuilt (a resumed run repeats the original bit
        for bit), and carry each owned pair's history over from the old list (found through the
        reordering ``order``, in the old row's owned part)."""
        rows, scalars, state = ti.static(self.engine.rows, self.engine.scalars, self.engine.state)
        position, particle_id = ti.static(state.position, state.particle_id)
        index, history = ti.static(pairs.index, pairs.history)
        old_index, old_history = ti.static(old_pairs.index, old_pairs.history)
        start, order = ti.static(rows.start, rows.order)
        ti.loop_config(serialize=serial)
        for s in range(n):
            found = 0
            below = 0
            entry = start[s]
            own_id = particle_id[s]
            position_s, radius_s, skin = position[s], state.radius[s], scalars.skin  # read once for every candidate
            if ti.static(self.levels):
                for level in range(scalars.n_levels):
                    first_cell, cell_span = self._level_cells(s, level)
                    for cz in range(cell_span[2]):
                        for cy in range(cell_span[1]):
                            for cx in range(cell_span[0]):
                                c = self._level_cell_number(first_cell + ti.Vector([cx, cy, cz]), level)
                                for t in range(rows.cell_start[c], rows.cell_start[c + 1]):
                                    found, below, entry = self._visit(s, t, position_s, radius_s, skin, own_id,
                                                                      found, below, entry, index, write)
            else:
                home = cell_coordinates(scalars, position[s])
                for offset in ti.grouped(ti.ndrange((-1, 2), (-1, 2), (-1, 2))):
                    cell = home + offset
                    if ti.static(self.periodic):
                        cell = wrapped_cell(scalars, cell)
                    if in_grid(scalars, cell):
                        c = linear_cell(scalars, cell)
                        for t in range(rows.cell_start[c], rows.cell_start[c + 1]):
                            found, below, entry = self._visit(s, t, position_s, radius_s, skin, own_id, found, below,
                                                              entry, index, write)
            if ti.static(write):
                first = start[s]
                for k in range(first + 1, entry):  # insertion sort: rows are short
                    moving_index = index[k]
                    moving_id = particle_id[moving_index]
                    m = k - 1
                    while m >= first:  # (Taichi's `and` does not short-circuit: no index[first − 1])
                        if particle_id[index[m]] <= moving_id:
                            break
                        index[m + 1] = index[m]
                        m -= 1
                    index[m + 1] = moving_index
                # the owned part (ids above s's): each pair's history from the old list
                old_row = order[s]
                old_first = rows.old_start[old_row] + rows.old_lower[old_row]
                old_last = rows.old_start[old_row] + rows.old_count[old_row]
                old_owned = rows.old_owned_start[old_row] - old_first
                owned = rows.owned_start[s] - (first + below)
                for k in range(first + below, entry):
                    carried = ti.Vector([0.0] * self.history_size, dt=f64)
                    for m in range(old_first, old_last):
                        if old_index[m] == order[index[k]]:
                            carried = old_history[old_owned + m]
                            break
                    history[owned + k] = carried
                    pairs.live[owned + k] = ti.u8(1)  # the next force pass clears what is apart
            else:
                rows.count[s] = found
                rows.lower[s] = below
                rows.owned_count[s] = found - below
                self.near_planes(s)

    @ti.func
    def _visit(self, s, t, position_s, radius_s, skin, own_id, found, below, entry, index: ti.template(),
               write: ti.template()):
        """Count (and ``write``: list) particle t as s's neighbour (at ``position_s`` with
        ``radius_s``, m) if it is within r_s + r_t + skin (m; by the minimum image in a periodic
        scene)."""
        scalars, state = ti.static(self.engine.scalars, self.engine.state)
        cutoff = radius_s + state.radius[t] + skin
        separation = state.position[t] - position_s
        if ti.static(self.periodic):
            separation = minimum_image(scalars, separation)
        if t != s and separation.norm_sqr() < cutoff * cutoff:
            found += 1
            if state.particle_id[t] < own_id:
                below += 1
            if ti.static(write):
                index[entry] = t
                entry += 1
        return found, below, entry

    @ti.func
    def _level_cells(self, s, level):
        """The block of size level ``level``'s cells that can hold a neighbour of particle s:
        its first cell's coordinates (possibly off the grid along a periodic axis, where
        :meth:`_level_cell_number` wraps them) and its extent along x, y, z, in cells. The
        block reaches r_s + the level's largest radius + skin from s's cell (one cell in a level
        of spheres as large as s or larger; more in a level of smaller ones)."""
        scalars, state = ti.static(self.engine.scalars, self.engine.state)
        home = level_cell_coordinates(scalars, state.position[s], level)
        reach = state.radius[s] + scalars.real[LEVEL_RADIUS + level] + scalars.skin
        first_cell = ti.Vector([0, 0, 0])
        cell_span = ti.Vector([0, 0, 0])
        for axis in ti.static(range(3)):
            dims = scalars.integer[LEVEL_DIMS + 3 * level + axis]
            cells = ti.cast(ti.ceil(reach / scalars.real[LEVEL_CELL_SIZE + 3 * level + axis]), ti.i32)
            low, high = home[axis] - cells, home[axis] + cells
            wraps = 0
            if ti.static(self.periodic):
                if scalars.periodic[axis] > 0.0:
                    wraps = 1
            if wraps:
                if high - low + 1 >= dims:  # the block wraps onto itself: every cell once
                    low, high = 0, dims - 1
            else:
                low, high = ti.max(low, 0), ti.min(high, dims - 1)
            first_cell[axis] = low
            cell_span[axis] = high - low + 1
        return first_cell, cell_span

    @ti.func
    def _level_cell_number(self, cell, level):
        """The cell number of coordinates ``cell`` of level ``level``, wrapped along periodic axes."""
        scalars = ti.static(self.engine.scalars)
        wrapped = cell
        if ti.static(self.periodic):
            for axis in ti.static(range(3)):
                dims = scalars.integer[LEVEL_DIMS + 3 * level + axis]
                if scalars.periodic[axis] > 0.0:
                    wrapped[axis] = (wrapped[axis] % dims + dims) % dims
        return level_linear_cell(scalars, wrapped, level)

    @ti.func
    def near_planes(self, s):
        """Mark in ``plane_mask[s]`` the plane walls within r + skin of particle s: until the
        next rebuild it moves less than half the skin, so the others cannot touch it (their
        contact histories are zero; zeroed here too, so that a far wall never keeps one)."""
        rows, scalars, state = ti.static(self.engine.rows, self.engine.scalars, self.engine.state)
        planes = ti.static(self.engine.planes)
        mask = 0
        for wall in range(scalars.n_planes):
            if signed_distance(planes, wall, state.position[s]) < state.radius[s] + scalars.skin:
                mask |= plane_bit(wall)
        for wall in range(scalars.n_planes):
            if mask & plane_bit(wall) == 0:
                state.wall_history[s, wall] = ti.Vector([0.0] * self.history_size, dt=f64)
        rows.plane_mask[s] = mask

    @ti.kernel
    def link_mirrors(self, n: ti.i32, pairs: ti.template(), serial: ti.template()):
        self._link_mirrors(n, pairs, serial)

    @ti.func
    def _link_mirrors(self, n: ti.i32, pairs: ti.template(), serial: ti.template()):
        """For the neighbours q of p that own the pair (the first ``lower[p]`` entries of p's
        row), the owned position of the pair in q's row (p sits in the owned part of q's row;
        rows are short: a linear search)."""
        rows = ti.static(self.engine.rows)
        start, count, lower, owned_start = ti.static(rows.start, rows.count, rows.lower, rows.owned_start)
        ti.loop_config(serialize=serial)
        for p in range(n):
            for entry in range(start[p], start[p] + lower[p]):
                q = pairs.index[entry]
                first_owned = start[q] + lower[q]
                for other in range(first_owned, start[q] + count[q]):
                    if pairs.index[other] == p:
                        # p's lower entries are mirrors start[p] − owned_start[p] + k = entry − owned_start[p]
                        pairs.mirror[entry - owned_start[p]] = owned_start[q] + (other - first_owned)
                        break

    @ti.kernel
    def walk_triangles(self, n: ti.i32, triangle_index: ti.template(), write: ti.template(), serial: ti.template()):
        self._walk_triangles(n, triangle_index, write, serial)

    @ti.func
    def _walk_triangles(self, n: ti.i32, triangle_index: ti.template(), write: ti.template(), serial: ti.template()):
        """Visit the triangles within r + skin of each particle (among those binned into its
        cell): count them, or (``write``) store them from ``triangle_start[s]`` on."""
        rows, scalars, state = ti.static(self.engine.rows, self.engine.scalars, self.engine.state)
        triangles = ti.static(self.engine.triangles)
        position, radius = ti.static(state.position, state.radius)
        skin = scalars.skin
        ti.loop_config(serialize=serial)
        for s in range(n):
            c = home_cell(scalars, position[s], radius[s], self.levels)
            found = 0
            for entry in range(rows.cell_triangle_start[c], rows.cell_triangle_start[c + 1]):
                t = rows.cell_triangle_index[entry]
                point, _ = closest_on(triangles, t, position[s])
                cutoff = radius[s] + skin
                if (position[s] - point).norm_sqr() < cutoff * cutoff:
                    if ti.static(write):
                        triangle_index[rows.triangle_start[s] + found] = t
                    found += 1
            if ti.static(not write):
                rows.triangle_count[s] = found

    @ti.kernel
    def prefix_sum(self, count: ti.template(), start: ti.template(), n: ti.i32) -> ti.i32:
        return self._prefix_sum(count, start, n)

    @ti.func
    def _prefix_sum(self, count: ti.template(), start: ti.template(), n: ti.i32):
        """start[s] = count[0] + … + count[s − 1], serially (deterministic); returns the total."""
        running = 0
        ti.loop_config(serialize=True)
        for s in range(n):
            start[s] = running
            running += count[s]
        start[n] = running
        return running

    @ti.kernel
    def save_old(self, n: ti.i32, listed: ti.i32, total: ti.i32, pairs: ti.template(), old_pairs: ti.template(),
                 serial: ti.template()):
        self._save_old(n, listed, total, pairs, old_pairs, serial)

    @ti.func
    def _save_old(self, n: ti.i32, listed: ti.i32, total: ti.i32, pairs: ti.template(), old_pairs: ti.template(),
                 serial: ti.template()):
        """Keep the list for the next rebuild's history carry-over: the rows of the ``listed``
        particles of the last rebuild (``total`` entries, half as many pairs), and empty rows for
        particles inserted since (their entries hold stale rows of particles that have left)."""
        rows = ti.static(self.engine.rows)
        ti.loop_config(serialize=serial)
        for s in range(n):
            if s < listed:
                rows.old_start[s] = rows.start[s]
                rows.old_count[s] = rows.count[s]
                rows.old_lower[s] = rows.lower[s]
                rows.old_owned_start[s] = rows.owned_start[s]
            else:
                _forget_old_row(rows, s)
        ti.loop_config(serialize=serial)
        for k in range(total):
            old_pairs.index[k] = pairs.index[k]
        ti.loop_config(serialize=serial)
        for k in range(total // 2):
            old_pairs.history[k] = pairs.history[k]

    @ti.kernel
    def remember_positions(self, n: ti.i32, serial: ti.template()):
        self._remember_positions(n, serial)

    @ti.func
    def _remember_positions(self, n: ti.i32, serial: ti.template()):
        state = ti.static(self.engine.state)
        ti.loop_config(serialize=serial)
        for s in range(n):
            state.position_at_rebuild[s] = state.position[s]
