"""The dynamic state of a scene: particles as structure-of-arrays Taichi fields.

The fields are an engine's (:mod:`tdem.engine.pool`), never at module level. Slots ``[0, n)``
hold the particles in the domain, kept in cell order by the neighbour list's rebuild (see
:meth:`ParticleState.permute`).
"""

from collections import namedtuple

import numpy as np

from tdem.backend.taichi_api import ti
from tdem.engine.views import new_field
from tdem.engine.walls import signed_distance

# Solid sphere moment of inertia I = 2/5 m r².
SPHERE_INERTIA_FACTOR = 0.4

f64 = ti.f64

# Every per-particle array, in the order kernels take them.
ParticleArrays = namedtuple("ParticleArrays", (
    "position", "velocity", "angular_velocity", "force", "torque", "position_at_rebuild",
    "radius", "inverse_mass", "inverse_inertia", "particle_type", "particle_id", "overlap_ratio",
    "wall_history", "mesh_triangle", "mesh_point", "mesh_history"))
# What StateKernels.log_measures returns, in order.
LOG_MEASURE_NAMES = ("kinetic_energy", "max_overlap_ratio", "slow_count", "max_speed", "behind_plane_walls")
LOG_MEASURES = len(LOG_MEASURE_NAMES)
VECTOR_ARRAYS = ("position", "velocity", "angular_velocity", "force", "torque", "position_at_rebuild")
SCALAR_ARRAYS = ("radius", "inverse_mass", "inverse_inertia", "particle_type", "particle_id")


@ti.func
def _copy_particle(target: ti.template(), row, source: ti.template(), source_row, n_planes):
    """Row ``row`` of every field of ``target`` = row ``source_row`` of ``source`` (of the
    plane-wall histories the first ``n_planes``)."""
    for k in ti.static(range(len(source))):
        if ti.static(len(source[k].shape) == 1):
            target[k][row] = source[k][source_row]
        elif ti.static(ParticleArrays._fields[k] == "wall_history"):
            for column in range(n_planes):
                target[k][row, column] = source[k][source_row, column]
        else:
            for column in ti.static(range(source[k].shape[1])):
                target[k][row, column] = source[k][source_row, column]


@ti.data_oriented
class StateKernels:
    """The kernels that fill, reorder and measure an engine's particle fields (``engine.state``,
    with scratch twins ``engine.scratch`` for the permutation)."""

    def __init__(self, engine):
        self.engine = engine
        self.history_size = engine.history_size

    @ti.kernel
    def append(self, start: ti.i32, n_new: ti.i32, new_position: ti.types.ndarray(), new_velocity: ti.types.ndarray(),
               new_angular_velocity: ti.types.ndarray(), new_radius: ti.types.ndarray(),
               new_inverse_mass: ti.types.ndarray(), new_inverse_inertia: ti.types.ndarray(),
               new_type: ti.types.ndarray(), new_id: ti.types.ndarray()):
        """Write rows [start, start + n_new) from host arrays: no force, no contact history."""
        state = ti.static(self.engine.state)
        for k in range(n_new):
            row = start + k
            for axis in ti.static(range(3)):
                state.position[row][axis] = new_position[k, axis]
                state.position_at_rebuild[row][axis] = new_position[k, axis]
                state.velocity[row][axis] = new_velocity[k, axis]
                state.angular_velocity[row][axis] = new_angular_velocity[k, axis]
            state.force[row] = ti.Vector([0.0, 0.0, 0.0], dt=f64)
            state.torque[row] = ti.Vector([0.0, 0.0, 0.0], dt=f64)
            state.radius[row] = new_radius[k]
            state.inverse_mass[row] = new_inverse_mass[k]
            state.inverse_inertia[row] = new_inverse_inertia[k]
            state.particle_type[row] = new_type[k]
            state.particle_id[row] = new_id[k]
            state.overlap_ratio[row] = 0.0
            for wall in ti.static(range(state.wall_history.shape[1])):
                state.wall_history[row, wall] = ti.Vector([0.0] * self.history_size, dt=f64)
            for m in ti.static(range(state.mesh_triangle.shape[1])):
                state.mesh_triangle[row, m] = -1
                state.mesh_point[row, m] = ti.Vector([0.0, 0.0, 0.0], dt=f64)
                state.mesh_history[row, m] = ti.Vector([0.0] * self.history_size, dt=f64)

    @ti.kernel
    def permute(self, n: ti.i32, n_planes: ti.i32, serial: ti.template()):
        self.permute_rows(n, n_planes, serial)

    @ti.func
    def permute_rows(self, n: ti.i32, n_planes: ti.i32, serial: ti.template()):
        """Every per-particle field gathered through the neighbour list's ``order`` into its
        scratch twin, then copied back: two loops in one launch (of the plane-wall histories
        the first ``n_planes``)."""
        arrays, scratch = ti.static(self.engine.state, self.engine.scratch)
        order = ti.static(self.engine.rows.order)
        ti.loop_config(serialize=serial)
        for row in range(n):
            _copy_particle(scratch, row, arrays, order[row], n_planes)
        ti.loop_config(serialize=serial)
        for row in range(n):
            _copy_particle(arrays, row, scratch, row, n_planes)

    @ti.kernel
    def log_measures(self, n: ti.i32, n_planes: ti.i32, slow_speed: f64) -> ti.types.vector(LOG_MEASURES, f64):
        """What a log record reads, in one launch and no copy of the arrays (see
        :data:`LOG_MEASURE_NAMES`): the kinetic energy (J), the largest overlap ratio, the number
        of particles slower than ``slow_speed`` (m/s), the fastest speed (m/s) and the number of
        centres behind one of the first ``n_planes`` plane walls."""
        state = ti.static(self.engine.state)
        planes = ti.static(self.engine.planes)
        energy, deepest, slow, fastest_squared, behind = 0.0, 0.0, 0.0, 0.0, 0.0
        ti.loop_config(serialize=True)  # inline: the thread pool's wake-up costs more than it gains
        for i in range(n):
            speed_squared = state.velocity[i].norm_sqr()
            energy += (0.5 / state.inverse_mass[i] * speed_squared
                       + 0.5 / state.inverse_inertia[i] * state.angular_velocity[i].norm_sqr())
            ti.atomic_max(deepest, state.overlap_ratio[i])
            ti.atomic_max(fastest_squared, speed_squared)
            if speed_squared < slow_speed * slow_speed:
                slow += 1.0
            outside = 0
            for wall in range(n_planes):
                if signed_distance(planes, wall, state.position[i]) < 0.0:
                    outside = 1
            behind += outside
        return ti.Vector([energy, deepest, slow, ti.sqrt(fastest_squared), behind], dt=f64)

    @ti.kernel
    def kinetic_energy(self, n: ti.i32) -> f64:
        """Translational plus rotational kinetic energy of particles [0, n), J."""
        state = ti.static(self.engine.state)
        energy = 0.0
        for i in range(n):
            mass = 1.0 / state.inverse_mass[i]
            inertia = 1.0 / state.inverse_inertia[i]
            energy += (0.5 * mass * state.velocity[i].norm_sqr()
                       + 0.5 * inertia * state.angular_velocity[i].norm_sqr())
        return energy


def particle_fields(capacity: int, n_walls: int, mesh_contacts: int, history_size: int) -> ParticleArrays:
    """Zeroed per-particle fields for ``capacity`` particles."""
    vector = lambda: new_field(f64, capacity, 3)  # noqa: E731
    return ParticleArrays(
        position=vector(), velocity=vector(), angular_velocity=vector(), force=vector(), torque=vector(),
        position_at_rebuild=vector(),
        radius=new_field(f64, capacity), inverse_mass=new_field(f64, capacity),
        inverse_inertia=new_field(f64, capacity), particle_type=new_field(ti.i32, capacity),
        particle_id=new_field(ti.i64, capacity),
        # largest overlap / own diameter over this particle's contacts, refreshed every step
        overlap_ratio=new_field(f64, capacity),
        wall_history=new_field(f64, (capacity, n_walls), history_size),
        # triangle-mesh contacts of each particle: the triangle (−1: free row), the contact
        # point on the surface (m; a contact moving to a neighbouring triangle is recognised by
        # it) and the history
        mesh_triangle=new_field(ti.i32, (capacity, mesh_contacts)),
        mesh_point=new_field(f64, (capacity, mesh_contacts), 3),
        mesh_history=new_field(f64, (capacity, mesh_contacts), history_size))


class ParticleState:
    """Per-particle fields (SI): positions m, velocities m/s, angular velocities rad/s,
    forces N, torques N·m; the tangential history of each particle's plane-wall and mesh
    contacts. The fields are the engine's (``engine.state``, rows beyond ``capacity`` unused)."""

    VECTOR_FIELDS = VECTOR_ARRAYS
    SCALAR_FIELDS = SCALAR_ARRAYS

    def __init__(self, engine, capacity: int, n_plane_walls: int):
        self.engine = engine
        self.capacity = capacity
        self.n_plane_walls = n_plane_walls
        self.history_size = engine.history_size
        self.kernels = engine.state_kernels
        self.arrays = engine.state
        for name, array in zip(ParticleArrays._fields, self.arrays):
            setattr(self, name, array)
        self.mesh_triangle.fill(-1)
        self.count = 0  # particles in [0, count)
        self.next_id = 0

    # ---------------------------------------------------------------- host side
    def add(self, particle_type, position, velocity, angular_velocity, radius, mass):
        """Append particles (NumPy arrays, SI units). Returns their ids."""
        n_new = len(position)
        if self.count + n_new > self.capacity:
            raise ValueError(f"particle capacity {self.capacity} exceeded")
        ids = np.arange(self.next_id, self.next_id + n_new, dtype=np.int64)
        if n_new:
            as_rows = lambda values: np.ascontiguousarray(values, dtype=np.float64).reshape(n_new, -1)  # noqa: E731
            mass = np.broadcast_to(np.asarray(mass, dtype=np.float64), (n_new,))
            radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n_new,))
            inertia = SPHERE_INERTIA_FACTOR * mass * radius ** 2
            self.kernels.append(self.count, n_new, as_rows(position), as_rows(velocity), as_rows(angular_velocity),
                                np.ascontiguousarray(radius), np.ascontiguousarray(1.0 / mass),
                                np.ascontiguousarray(1.0 / inertia),
                                np.ascontiguousarray(particle_type, dtype=np.int32), ids)
        self.count += n_new
        self.next_id += n_new
        return ids

    def to_numpy(self, names=None) -> dict[str, np.ndarray]:
        """Copies of the fields for particles [0, count)."""
        names = names or (VECTOR_ARRAYS + SCALAR_ARRAYS)
        return {name: getattr(self, name).to_numpy()[: self.count] for name in names}

    def set_numpy(self, name: str, values: np.ndarray):
        """Overwrite field ``name`` for particles [0, count)."""
        target = getattr(self, name)
        full = target.to_numpy()
        full[: self.count] = values
        target.from_numpy(full)

    def permute(self, n: int, serial: bool = False):
        """Reorder particles so that new row s holds old particle ``order[s]`` (the neighbour
        list's order); keep n (``serial``: on one thread)."""
        self.kernels.permute(n, self.n_plane_walls, serial)
        self.count = n

    def kinetic_energy(self, n: int) -> float:
        """Translational plus rotational kinetic energy of particles [0, n), J."""
        return self.kernels.kinetic_energy(n)

    def log_measures(self, slow_speed: float) -> dict:
        """:data:`LOG_MEASURE_NAMES` of particles [0, count) in one launch (``slow_speed`` in m/s)."""
        values = self.kernels.log_measures(self.count, self.n_plane_walls, float(slow_speed))
        return dict(zip(LOG_MEASURE_NAMES, (float(value) for value in values)))


@ti.data_oriented
class FieldTwins:
    """A twin of each of ``fields`` (same type and shape) and one kernel that copies them all
    into their twins in one launch: a state kept on the device (tdem.run.checkpoint.KeptState).
    ``groups[k]`` numbers the fields copied over the same rows (the particles; the neighbour
    list's entries; the pairs' histories): one loop, one launched task, per group. The kernel is
    compiled for these fields once; :func:`twins_of` keeps one per set of fields on the engine,
    so a pooled engine's next scene finds it compiled."""

    def __init__(self, fields: tuple, groups: tuple):
        self.sources = tuple(fields)
        self.groups = tuple(groups)
        self.twins = tuple(new_field(field.dtype, field.shape, field.n if isinstance(field, ti.MatrixField) else 0)
                           for field in self.sources)
        # the copy's counts: each group's most rows, then each field's rows, then its columns; one
        # array kept for the engine's life (a launch with dozens of scalar arguments, or a NumPy
        # array to convert, costs a quarter of a millisecond)
        self.n_groups = max(self.groups) + 1
        self.counts = ti.ndarray(ti.i32, self.n_groups + 2 * len(self.sources))
        self.written = None  # what self.counts holds

    def copy(self, rows, columns):
        """Copy the first ``rows[k]`` rows (entries of the first axis) of field k into its twin, of
        a field of rows its first ``columns[k]`` columns."""
        most = np.zeros(self.n_groups, dtype=np.int32)
        np.maximum.at(most, np.asarray(self.groups), np.asarray(rows, dtype=np.int32))
        counts = np.concatenate([most, np.asarray(rows, dtype=np.int32), np.asarray(columns, dtype=np.int32)])
        if self.written is None or not np.array_equal(counts, self.written):  # a settled bed: the same
            self.counts.from_numpy(counts)
            self.written = counts
        self._copy(self.counts)

    @ti.kernel
    def _copy(self, counts: ti.types.ndarray(dtype=ti.i32, ndim=1)):
        n_groups, n_fields = ti.static(self.n_groups, len(self.sources))
        for group in ti.static(sorted(set(self.groups))):
            ti.loop_config(serialize=True)  # inline, as fast as the thread pool's wake-up here
            for row in range(counts[group]):
                for k in ti.static(range(n_fields)):
                    if ti.static(self.groups[k] == group):
                        source, twin = ti.static(self.sources[k], self.twins[k])
                        if row < counts[n_groups + k]:
                            if ti.static(len(source.shape) == 1):
                                twin[row] = source[row]
                            else:
                                for column in range(counts[n_groups + n_fields + k]):
                                    twin[row, column] = source[row, column]


def twins_of(engine, fields: tuple, groups: tuple) -> FieldTwins:
    """The engine's :class:`FieldTwins` of exactly these fields (made on first use)."""
    cache = engine.__dict__.setdefault("field_twins", {})
    key = (tuple(id(field) for field in fields), tuple(groups))
    if key not in cache:
        cache[key] = FieldTwins(fields, groups)
    return cache[key]
