"""The dynamic state of a scene: particles as structure-of-arrays Taichi fields.

Fields are sized from the case (``capacity`` particles) and live in this object, never at
module level. Slots ``[0, n)`` hold the particles in the domain, kept in cell order by the
neighbour list's rebuild (see :meth:`ParticleState.permute`).
"""

import numpy as np
import taichi as ti

# Solid sphere moment of inertia I = 2/5 m r².
SPHERE_INERTIA_FACTOR = 0.4

f64 = ti.f64


def _twin(field):
    """A new field of the same kind, element type and shape as ``field``."""
    if isinstance(field, ti.MatrixField):
        return ti.Vector.field(field.n, field.dtype, shape=field.shape)
    return ti.field(field.dtype, shape=field.shape)


@ti.func
def _gather_row(target: ti.template(), slot, source: ti.template(), source_slot):
    """target[slot] = source[source_slot], for a field indexed by particle or by (particle, k)."""
    if ti.static(len(source.shape) == 1):
        target[slot] = source[source_slot]
    else:
        for k in ti.static(range(source.shape[1])):
            target[slot, k] = source[source_slot, k]


@ti.data_oriented
class ParticleState:
    """Per-particle fields (SI): positions m, velocities m/s, angular velocities rad/s,
    forces N, torques N·m; the tangential history of each particle's plane-wall contacts."""

    # every per-particle field, so that a permutation moves all of them together
    VECTOR_FIELDS = ("position", "velocity", "angular_velocity", "force", "torque",
                     "position_at_rebuild")
    SCALAR_FIELDS = ("radius", "inverse_mass", "inverse_inertia", "particle_type", "particle_id")

    def __init__(self, capacity: int, n_plane_walls: int, mesh_contact_slots: int = 0, history_size: int = 3):
        self.capacity = capacity
        self.n_plane_walls = n_plane_walls
        self.mesh_contact_slots = mesh_contact_slots
        vector = lambda: ti.Vector.field(3, f64, shape=capacity)  # noqa: E731
        self.position = vector()
        self.velocity = vector()
        self.angular_velocity = vector()
        self.force = vector()
        self.torque = vector()
        self.position_at_rebuild = vector()
        self.radius = ti.field(f64, shape=capacity)
        self.inverse_mass = ti.field(f64, shape=capacity)
        self.inverse_inertia = ti.field(f64, shape=capacity)
        self.particle_type = ti.field(ti.i32, shape=capacity)
        self.particle_id = ti.field(ti.i64, shape=capacity)
        # largest overlap / own diameter over this particle's contacts, refreshed every step
        self.overlap_ratio = ti.field(f64, shape=capacity)
        wall_slots = max(n_plane_walls, 1)
        self.wall_history = ti.Vector.field(history_size, f64, shape=(capacity, wall_slots))
        # triangle-mesh contacts of each particle: the triangle (−1: free slot), the contact
        # point on the surface (m; a contact moving to a neighbouring triangle is recognised by
        # it) and the history
        mesh_slots = max(mesh_contact_slots, 1)
        self.mesh_triangle = ti.field(ti.i32, shape=(capacity, mesh_slots))
        self.mesh_point = ti.Vector.field(3, f64, shape=(capacity, mesh_slots))
        self.mesh_history = ti.Vector.field(history_size, f64, shape=(capacity, mesh_slots))
        self.history_size = history_size
        # every field a permutation moves, each with a scratch twin (one gather, one copy back)
        permuted = [getattr(self, name) for name in self.VECTOR_FIELDS + self.SCALAR_FIELDS]
        permuted.append(self.wall_history)
        if mesh_contact_slots:
            permuted += [self.mesh_triangle, self.mesh_point, self.mesh_history]
        self._permuted = tuple((field, _twin(field)) for field in permuted)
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
            as_rows = lambda values: np.ascontiguousarray(values, dtype=np.float64).reshape(n_new, -1)
            mass = np.broadcast_to(np.asarray(mass, dtype=np.float64), (n_new,))
            radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n_new,))
            inertia = SPHERE_INERTIA_FACTOR * mass * radius ** 2
            self._append(self.count, n_new, as_rows(position), as_rows(velocity), as_rows(angular_velocity),
                         np.ascontiguousarray(radius), np.ascontiguousarray(1.0 / mass),
                         np.ascontiguousarray(1.0 / inertia),
                         np.ascontiguousarray(particle_type, dtype=np.int32), ids)
        self.count += n_new
        self.next_id += n_new
        return ids

    @ti.kernel
    def _append(self, start: ti.i32, n_new: ti.i32, position: ti.types.ndarray(), velocity: ti.types.ndarray(),
                angular_velocity: ti.types.ndarray(), radius: ti.types.ndarray(),
                inverse_mass: ti.types.ndarray(), inverse_inertia: ti.types.ndarray(),
                particle_type: ti.types.ndarray(), particle_id: ti.types.ndarray()):
        """Write rows [start, start + n_new) from host arrays: no force, no contact history."""
        for k in range(n_new):
            slot = start + k
            for axis in ti.static(range(3)):
                self.position[slot][axis] = position[k, axis]
                self.position_at_rebuild[slot][axis] = position[k, axis]
                self.velocity[slot][axis] = velocity[k, axis]
                self.angular_velocity[slot][axis] = angular_velocity[k, axis]
            self.force[slot] = ti.Vector([0.0, 0.0, 0.0], dt=f64)
            self.torque[slot] = ti.Vector([0.0, 0.0, 0.0], dt=f64)
            self.radius[slot] = radius[k]
            self.inverse_mass[slot] = inverse_mass[k]
            self.inverse_inertia[slot] = inverse_inertia[k]
            self.particle_type[slot] = particle_type[k]
            self.particle_id[slot] = particle_id[k]
            self.overlap_ratio[slot] = 0.0
            for wall in range(self.wall_history.shape[1]):
                self.wall_history[slot, wall] = ti.Vector([0.0] * self.history_size, dt=f64)
            for m in range(self.mesh_triangle.shape[1]):
                self.mesh_triangle[slot, m] = -1
                self.mesh_point[slot, m] = ti.Vector([0.0, 0.0, 0.0], dt=f64)
                self.mesh_history[slot, m] = ti.Vector([0.0] * self.history_size, dt=f64)

    def to_numpy(self, names=None) -> dict[str, np.ndarray]:
        """Copies of the fields for particles [0, count)."""
        names = names or (self.VECTOR_FIELDS + self.SCALAR_FIELDS)
        return {name: getattr(self, name).to_numpy()[: self.count] for name in names}

    def set_numpy(self, name: str, values: np.ndarray):
        """Overwrite field ``name`` for particles [0, count)."""
        target = getattr(self, name)
        full = target.to_numpy()
        full[: self.count] = values
        target.from_numpy(full)

    # ---------------------------------------------------------------- kernels
    @ti.kernel
    def _permute(self, order: ti.template(), n: ti.i32, serial: ti.template()):
        """Every per-particle field gathered through ``order`` into its scratch twin, then
        copied back: two loops in one launch, whatever the number of fields."""
        ti.loop_config(serialize=serial)
        for slot in range(n):
            for pair in ti.static(range(len(self._permuted))):
                _gather_row(self._permuted[pair][1], slot, self._permuted[pair][0], order[slot])
        ti.loop_config(serialize=serial)
        for slot in range(n):
            for pair in ti.static(range(len(self._permuted))):
                _gather_row(self._permuted[pair][0], slot, self._permuted[pair][1], slot)

    def permute(self, order, n: int, serial: bool = False):
        """Reorder particles so that new slot s holds old particle ``order[s]``; keep n
        (``serial``: on one thread)."""
        self._permute(order, n, serial)
        self.count = n

    @ti.kernel
    def kinetic_energy(self, n: ti.i32) -> f64:
        """Translational plus rotational kinetic energy of particles [0, n), J."""
        energy = 0.0
        for i in range(n):
            mass = 1.0 / self.inverse_mass[i]
            inertia = 1.0 / self.inverse_inertia[i]
            energy += 0.5 * mass * self.velocity[i].norm_sqr() + 0.5 * inertia * self.angular_velocity[i].norm_sqr()
        return energy

