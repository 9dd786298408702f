"""The dynamic state of a scene: particles as structure-of-arrays Taichi ndarrays.

Arrays are sized from the case (``capacity`` particles) and live in this object, never at
module level. Slots ``[0, n)`` hold the particles in the domain, kept in cell order by the
neighbour list's rebuild (see :meth:`ParticleState.permute`). The kernels that write them are
compiled once per history length (:func:`state_kernels`) and shared by every state.
"""

import functools
from collections import namedtuple

import numpy as np
import taichi as ti

from .launch import PreparedKernel
from .views import ARRAY, new_array

# Solid sphere moment of inertia I = 2/5 m r².
SPHERE_INERTIA_FACTOR = 0.4

f64 = ti.f64

# Every per-particle array, in the order kernels take them.
ParticleArrays = namedtuple("ParticleArrays", (
    "position", "velocity", "angular_velocity", "force", "torque", "position_at_rebuild",
    "radius", "inverse_mass", "inverse_inertia", "particle_type", "particle_id", "overlap_ratio",
    "wall_history", "mesh_triangle", "mesh_point", "mesh_history"))
VECTOR_ARRAYS = ("position", "velocity", "angular_velocity", "force", "torque", "position_at_rebuild")
SCALAR_ARRAYS = ("radius", "inverse_mass", "inverse_inertia", "particle_type", "particle_id")


@ti.data_oriented
class StateKernels:
    """The kernels that fill, reorder and measure a :class:`ParticleState`, for contact
    histories of ``history_size`` numbers."""

    def __init__(self, history_size: int):
        self.history_size = history_size

    @ti.kernel
    def append(self, position: ARRAY, velocity: ARRAY, angular_velocity: ARRAY, force: ARRAY, torque: ARRAY,
               position_at_rebuild: ARRAY, radius: ARRAY, inverse_mass: ARRAY, inverse_inertia: ARRAY,
               particle_type: ARRAY, particle_id: ARRAY, overlap_ratio: ARRAY, wall_history: ARRAY,
               mesh_triangle: ARRAY, mesh_point: ARRAY, mesh_history: ARRAY,
               start: ti.i32, n_new: ti.i32, new_position: ARRAY, new_velocity: ARRAY,
               new_angular_velocity: ARRAY, new_radius: ARRAY, new_inverse_mass: ARRAY,
               new_inverse_inertia: ARRAY, new_type: ARRAY, new_id: ARRAY):
        """Write rows [start, start + n_new) from host arrays: no force, no contact history."""
        for k in range(n_new):
            slot = start + k
            for axis in ti.static(range(3)):
                position[slot][axis] = new_position[k, axis]
                position_at_rebuild[slot][axis] = new_position[k, axis]
                velocity[slot][axis] = new_velocity[k, axis]
                angular_velocity[slot][axis] = new_angular_velocity[k, axis]
            force[slot] = ti.Vector([0.0, 0.0, 0.0], dt=f64)
            torque[slot] = ti.Vector([0.0, 0.0, 0.0], dt=f64)
            radius[slot] = new_radius[k]
            inverse_mass[slot] = new_inverse_mass[k]
            inverse_inertia[slot] = new_inverse_inertia[k]
            particle_type[slot] = new_type[k]
            particle_id[slot] = new_id[k]
            overlap_ratio[slot] = 0.0
            for wall in range(wall_history.shape[1]):
                wall_history[slot, wall] = ti.Vector([0.0] * self.history_size, dt=f64)
            for m in range(mesh_triangle.shape[1]):
                mesh_triangle[slot, m] = -1
                mesh_point[slot, m] = ti.Vector([0.0, 0.0, 0.0], dt=f64)
                mesh_history[slot, m] = ti.Vector([0.0] * self.history_size, dt=f64)

    @ti.kernel
    def permute(self, position: ARRAY, velocity: ARRAY, angular_velocity: ARRAY, force: ARRAY, torque: ARRAY,
                position_at_rebuild: ARRAY, radius: ARRAY, inverse_mass: ARRAY, inverse_inertia: ARRAY,
                particle_type: ARRAY, particle_id: ARRAY, overlap_ratio: ARRAY, wall_history: ARRAY,
                mesh_triangle: ARRAY, mesh_point: ARRAY, mesh_history: ARRAY,
                scratch_position: ARRAY, scratch_velocity: ARRAY, scratch_angular_velocity: ARRAY,
                scratch_force: ARRAY, scratch_torque: ARRAY, scratch_position_at_rebuild: ARRAY,
                scratch_radius: ARRAY, scratch_inverse_mass: ARRAY, scratch_inverse_inertia: ARRAY,
                scratch_particle_type: ARRAY, scratch_particle_id: ARRAY, scratch_overlap_ratio: ARRAY,
                scratch_wall_history: ARRAY, scratch_mesh_triangle: ARRAY, scratch_mesh_point: ARRAY,
                scratch_mesh_history: ARRAY, order: ARRAY, n: ti.i32, serial: ti.template()):
        """Every per-particle array gathered through ``order`` into its scratch twin, then
        copied back: two loops in one launch."""
        arrays = ti.static((position, velocity, angular_velocity, force, torque, position_at_rebuild, radius,
                            inverse_mass, inverse_inertia, particle_type, particle_id, overlap_ratio,
                            wall_history, mesh_triangle, mesh_point, mesh_history))
        scratch = ti.static((scratch_position, scratch_velocity, scratch_angular_velocity, scratch_force,
                             scratch_torque, scratch_position_at_rebuild, scratch_radius, scratch_inverse_mass,
                             scratch_inverse_inertia, scratch_particle_type, scratch_particle_id,
                             scratch_overlap_ratio, scratch_wall_history, scratch_mesh_triangle,
                             scratch_mesh_point, scratch_mesh_history))
        ti.loop_config(serialize=serial)
        for slot in range(n):
            source = order[slot]
            for k in ti.static(range(len(arrays))):
                if ti.static(k < 12):
                    scratch[k][slot] = arrays[k][source]
                else:
                    for column in range(arrays[k].shape[1]):
                        scratch[k][slot, column] = arrays[k][source, column]
        ti.loop_config(serialize=serial)
        for slot in range(n):
            for k in ti.static(range(len(arrays))):
                if ti.static(k < 12):
                    arrays[k][slot] = scratch[k][slot]
                else:
                    for column in range(arrays[k].shape[1]):
                        arrays[k][slot, column] = scratch[k][slot, column]

    @ti.kernel
    def kinetic_energy(self, velocity: ARRAY, angular_velocity: ARRAY, inverse_mass: ARRAY,
                       inverse_inertia: ARRAY, n: ti.i32) -> f64:
        """Translational plus rotational kinetic energy of particles [0, n), J."""
        energy = 0.0
        for i in range(n):
            mass = 1.0 / inverse_mass[i]
            inertia = 1.0 / inverse_inertia[i]
            energy += 0.5 * mass * velocity[i].norm_sqr() + 0.5 * inertia * angular_velocity[i].norm_sqr()
        return energy


@functools.lru_cache(maxsize=None)
def state_kernels(history_size: int) -> StateKernels:
    """The one :class:`StateKernels` of this process for ``history_size``."""
    return StateKernels(history_size)


class ParticleState:
    """Per-particle arrays (SI): positions m, velocities m/s, angular velocities rad/s,
    forces N, torques N·m; the tangential history of each particle's plane-wall and mesh
    contacts."""

    VECTOR_FIELDS = VECTOR_ARRAYS
    SCALAR_FIELDS = SCALAR_ARRAYS

    def __init__(self, capacity: int, n_plane_walls: int, mesh_contact_slots: int = 0, history_size: int = 3):
        self.capacity = capacity
        self.n_plane_walls = n_plane_walls
        self.mesh_contact_slots = mesh_contact_slots
        self.history_size = history_size
        self.kernels = state_kernels(history_size)
        self.arrays = self._new_arrays()
        self._scratch = self._new_arrays()
        for name, array in zip(ParticleArrays._fields, self.arrays):
            setattr(self, name, array)
        self.mesh_triangle.fill(-1)
        self.count = 0  # particles in [0, count)
        self.next_id = 0
        self._permute = None  # the prepared permutation, made at the first rebuild

    def _new_arrays(self) -> ParticleArrays:
        capacity = self.capacity
        wall_slots = max(self.n_plane_walls, 1)
        mesh_slots = max(self.mesh_contact_slots, 1)
        vector = lambda: new_array(f64, capacity, 3)  # noqa: E731
        return ParticleArrays(
            position=vector(), velocity=vector(), angular_velocity=vector(), force=vector(), torque=vector(),
            position_at_rebuild=vector(),
            radius=new_array(f64, capacity), inverse_mass=new_array(f64, capacity),
            inverse_inertia=new_array(f64, capacity), particle_type=new_array(ti.i32, capacity),
            particle_id=new_array(ti.i64, capacity),
            # largest overlap / own diameter over this particle's contacts, refreshed every step
            overlap_ratio=new_array(f64, capacity),
            wall_history=new_array(f64, (capacity, wall_slots), self.history_size),
            # triangle-mesh contacts of each particle: the triangle (−1: free slot), the contact
            # point on the surface (m; a contact moving to a neighbouring triangle is recognised
            # by it) and the history
            mesh_triangle=new_array(ti.i32, (capacity, mesh_slots)),
            mesh_point=new_array(f64, (capacity, mesh_slots), 3),
            mesh_history=new_array(f64, (capacity, mesh_slots), self.history_size))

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
            self.kernels.append(*self.arrays, self.count, n_new, as_rows(position), as_rows(velocity),
                                as_rows(angular_velocity), np.ascontiguousarray(radius),
                                np.ascontiguousarray(1.0 / mass), np.ascontiguousarray(1.0 / inertia),
                                np.ascontiguousarray(particle_type, dtype=np.int32), ids)
        self.count += n_new
        self.next_id += n_new
        return ids

    def to_numpy(self, names=None) -> dict[str, np.ndarray]:
        """Copies of the arrays for particles [0, count)."""
        names = names or (VECTOR_ARRAYS + SCALAR_ARRAYS)
        return {name: getattr(self, name).to_numpy()[: self.count] for name in names}

    def set_numpy(self, name: str, values: np.ndarray):
        """Overwrite array ``name`` for particles [0, count)."""
        target = getattr(self, name)
        full = target.to_numpy()
        full[: self.count] = values
        target.from_numpy(full)

    def permute(self, order, n: int, serial: bool = False):
        """Reorder particles so that new slot s holds old particle ``order[s]`` (an i32 ndarray);
        keep n (``serial``: on one thread)."""
        if self._permute is None or self._permute[0] is not order or self._permute[1] != serial:
            self._permute = (order, serial, PreparedKernel(self.kernels.permute, *self.arrays, *self._scratch,
                                                           order, n, serial))
        self._permute[2](n)
        self.count = n

    def kinetic_energy(self, n: int) -> float:
        """Translational plus rotational kinetic energy of particles [0, n), J."""
        return self.kernels.kinetic_energy(self.velocity, self.angular_velocity, self.inverse_mass,
                                           self.inverse_inertia, n)
