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


@ti.data_oriented
class ParticleState:
    """Per-particle fields (SI): positions m, velocities m/s, angular velocities rad/s,
    forces N, torques N·m; the tangential history of each particle's plane-wall contacts."""

    # every per-particle field, so that a permutation moves all of them together
    VECTOR_FIELDS = ("position", "velocity", "angular_velocity", "force", "torque",
                     "position_at_rebuild")
    SCALAR_FIELDS = ("radius", "inverse_mass", "inverse_inertia", "particle_type", "particle_id")

    def __init__(self, capacity: int, n_plane_walls: int, mesh_contact_slots: int = 0):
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
        self.wall_history = ti.Vector.field(3, f64, shape=(capacity, wall_slots))
        # triangle-mesh contacts of each particle: the triangle (−1: free slot) and the history
        mesh_slots = max(mesh_contact_slots, 1)
        self.mesh_triangle = ti.field(ti.i32, shape=(capacity, mesh_slots))
        self.mesh_history = ti.Vector.field(3, f64, shape=(capacity, mesh_slots))
        self.mesh_triangle.fill(-1)
        self._mesh_triangle_scratch = ti.field(ti.i32, shape=(capacity, mesh_slots))
        self._mesh_history_scratch = ti.Vector.field(3, f64, shape=(capacity, mesh_slots))
        # scratch copies for permutations
        self._vector_scratch = ti.Vector.field(3, f64, shape=capacity)
        self._scalar_scratch = ti.field(f64, shape=capacity)
        self._int_scratch = ti.field(ti.i64, shape=capacity)
        self._wall_scratch = ti.Vector.field(3, f64, shape=(capacity, wall_slots))
        self.count = 0  # particles in [0, count)
        self.next_id = 0

    # ---------------------------------------------------------------- host side
    def add(self, particle_type, position, velocity, angular_velocity, radius, mass):
        """Append particles (NumPy arrays, SI units). Returns their ids."""
        n_new = len(position)
        if self.count + n_new > self.capacity:
            raise ValueError(f"particle capacity {self.capacity} exceeded")
        start, stop = self.count, self.count + n_new
        ids = np.arange(self.next_id, self.next_id + n_new, dtype=np.int64)
        inertia = SPHERE_INERTIA_FACTOR * mass * radius ** 2
        columns = {
            "position": position, "velocity": velocity, "angular_velocity": angular_velocity,
            "force": np.zeros((n_new, 3)), "torque": np.zeros((n_new, 3)),
            "position_at_rebuild": position,
            "radius": radius, "inverse_mass": 1.0 / mass, "inverse_inertia": 1.0 / inertia,
            "particle_type": particle_type, "particle_id": ids,
        }
        for name, values in columns.items():
            target = getattr(self, name)
            full = target.to_numpy()
            full[start:stop] = values
            target.from_numpy(full)
        for target, empty in ((self.wall_history, 0.0), (self.mesh_history, 0.0), (self.mesh_triangle, -1)):
            values = target.to_numpy()
            values[start:stop] = empty
            target.from_numpy(values)
        self.count = stop
        self.next_id += n_new
        return ids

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
    def _gather_vector(self, source: ti.template(), order: ti.template(), n: ti.i32):
        for slot in range(n):
            self._vector_scratch[slot] = source[order[slot]]
        for slot in range(n):
            source[slot] = self._vector_scratch[slot]

    @ti.kernel
    def _gather_scalar(self, source: ti.template(), order: ti.template(), n: ti.i32):
        for slot in range(n):
            self._scalar_scratch[slot] = ti.cast(source[order[slot]], f64)
        for slot in range(n):
            source[slot] = ti.cast(self._scalar_scratch[slot], source.dtype)

    @ti.kernel
    def _gather_integer(self, source: ti.template(), order: ti.template(), n: ti.i32):
        for slot in range(n):
            self._int_scratch[slot] = ti.cast(source[order[slot]], ti.i64)
        for slot in range(n):
            source[slot] = ti.cast(self._int_scratch[slot], source.dtype)

    @ti.kernel
    def _gather_wall_history(self, order: ti.template(), n: ti.i32):
        for slot, wall in ti.ndrange(n, self.wall_history.shape[1]):
            self._wall_scratch[slot, wall] = self.wall_history[order[slot], wall]
        for slot, wall in ti.ndrange(n, self.wall_history.shape[1]):
            self.wall_history[slot, wall] = self._wall_scratch[slot, wall]

    @ti.kernel
    def _gather_mesh_contacts(self, order: ti.template(), n: ti.i32):
        for slot, k in ti.ndrange(n, self.mesh_triangle.shape[1]):
            self._mesh_triangle_scratch[slot, k] = self.mesh_triangle[order[slot], k]
            self._mesh_history_scratch[slot, k] = self.mesh_history[order[slot], k]
        for slot, k in ti.ndrange(n, self.mesh_triangle.shape[1]):
            self.mesh_triangle[slot, k] = self._mesh_triangle_scratch[slot, k]
            self.mesh_history[slot, k] = self._mesh_history_scratch[slot, k]

    def permute(self, order, n: int):
        """Reorder particles so that new slot s holds old particle ``order[s]``; keep n."""
        for name in self.VECTOR_FIELDS:
            self._gather_vector(getattr(self, name), order, n)
        for name in ("radius", "inverse_mass", "inverse_inertia"):
            self._gather_scalar(getattr(self, name), order, n)
        for name in ("particle_type", "particle_id"):
            self._gather_integer(getattr(self, name), order, n)
        self._gather_wall_history(order, n)
        if self.mesh_contact_slots:
            self._gather_mesh_contacts(order, n)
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

