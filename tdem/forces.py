"""The contact pass: every particle gathers the forces and torques of its contacts.

Particle pairs come from the full neighbour list; each pair is evaluated in a canonical order
(the particle with the smaller id is "i"), so the two rows that hold a pair compute bit-identical
forces and histories and no atomics are needed. Plane walls follow in the same pass, unrolled at
compile time (a scene without plane walls compiles no wall code).
"""

import numpy as np
import taichi as ti

from .contact import ContactSlots, make_contact_law

f64 = ti.f64


@ti.data_oriented
class PlaneWalls:
    """Primitive infinite planes: a point and a unit normal pointing to the particles' side."""

    def __init__(self, points: np.ndarray, normals: np.ndarray):
        self.n = len(points)
        slots = max(self.n, 1)
        self.point = ti.Vector.field(3, f64, shape=slots)
        self.normal = ti.Vector.field(3, f64, shape=slots)
        if self.n:
            self.point.from_numpy(np.asarray(points, dtype=np.float64))
            self.normal.from_numpy(np.asarray(normals, dtype=np.float64))

    @ti.func
    def signed_distance(self, wall, position):
        """Distance of ``position`` from plane ``wall`` along its normal, m."""
        return (position - self.point[wall]).dot(self.normal[wall])


@ti.data_oriented
class ParameterTable:
    """A dense [a, b] table of the contact parameters of a :class:`tdem.model.PairTable`."""

    def __init__(self, table):
        shape = table.effective_youngs.shape
        slots = (max(shape[0], 1), max(shape[1], 1))
        self.effective_youngs = ti.field(f64, shape=slots)
        self.effective_shear = ti.field(f64, shape=slots)
        self.damping_ratio = ti.field(f64, shape=slots)
        self.friction = ti.field(f64, shape=slots)
        if shape[0] and shape[1]:
            for name in ("effective_youngs", "effective_shear", "damping_ratio", "friction"):
                getattr(self, name).from_numpy(np.asarray(getattr(table, name), dtype=np.float64))


@ti.data_oriented
class ContactForces:
    """Computes ``state.force`` and ``state.torque`` from contacts (gravity is added by the
    integrator). ``slots`` fixes the compiled physics."""

    def __init__(self, slots: ContactSlots, type_pairs, wall_pairs, walls: PlaneWalls, time_step: float):
        self.slots = slots
        self.law = make_contact_law(slots)
        self.type_table = ParameterTable(type_pairs)
        self.wall_table = ParameterTable(wall_pairs)
        self.walls = walls
        self.time_step = float(time_step)

    @ti.kernel
    def compute(self, state: ti.template(), neighbors: ti.template(), index: ti.template(),
                history: ti.template(), n: ti.i32, serial: ti.template()):
        """Forces and torques on particles [0, n); ``serial`` (compile time) runs one thread."""
        ti.loop_config(serialize=serial)
        for p in range(n):
            self.particle(state, neighbors, index, history, p)

    @ti.func
    def particle(self, state: ti.template(), neighbors: ti.template(), index: ti.template(),
                 history: ti.template(), p):
        """Gather the contact force and torque of particle ``p``; update its histories."""
        force = ti.Vector([0.0, 0.0, 0.0], dt=f64)
        torque = ti.Vector([0.0, 0.0, 0.0], dt=f64)
        own_radius = state.radius[p]
        worst_overlap = 0.0
        own_id = state.particle_id[p]
        for slot in range(neighbors.start[p], neighbors.start[p] + neighbors.count[p]):
            q = index[slot]
            i, j = p, q
            if state.particle_id[q] < own_id:
                i, j = q, p
            separation = state.position[i] - state.position[j]
            radius_sum = state.radius[i] + state.radius[j]
            distance_squared = separation.norm_sqr()
            new_history = ti.Vector([0.0, 0.0, 0.0], dt=f64)
            if distance_squared < radius_sum * radius_sum:
                distance = ti.sqrt(distance_squared)
                normal = separation / distance
                overlap = radius_sum - distance
                lever_i = state.radius[i] - 0.5 * overlap
                lever_j = state.radius[j] - 0.5 * overlap
                relative_velocity = state.velocity[i] - state.velocity[j]
                normal_speed = relative_velocity.dot(normal)
                tangential_velocity = (relative_velocity - normal_speed * normal
                                       + normal.cross(lever_i * state.angular_velocity[i]
                                                      + lever_j * state.angular_velocity[j]))
                mass_i = 1.0 / state.inverse_mass[i]
                mass_j = 1.0 / state.inverse_mass[j]
                type_i = state.particle_type[i]
                type_j = state.particle_type[j]
                force_on_i, tangential_force, new_history = self.law(
                    overlap, normal, normal_speed, tangential_velocity,
                    state.radius[i] * state.radius[j] / radius_sum,
                    mass_i * mass_j / (mass_i + mass_j),
                    self.type_table.effective_youngs[type_i, type_j],
                    self.type_table.effective_shear[type_i, type_j],
                    self.type_table.damping_ratio[type_i, type_j],
                    self.type_table.friction[type_i, type_j],
                    history[slot], self.time_step)
                if p == i:
                    force += force_on_i
                    torque -= lever_i * normal.cross(tangential_force)
                else:
                    force -= force_on_i
                    torque -= lever_j * normal.cross(tangential_force)
                worst_overlap = ti.max(worst_overlap, overlap)
            history[slot] = new_history
        for wall in ti.static(range(self.walls.n)):
            distance = self.walls.signed_distance(wall, state.position[p])
            overlap = own_radius - distance
            new_history = ti.Vector([0.0, 0.0, 0.0], dt=f64)
            if overlap > 0.0:
                normal = self.walls.normal[wall]
                lever = own_radius - 0.5 * overlap
                velocity = state.velocity[p]
                normal_speed = velocity.dot(normal)
                tangential_velocity = (velocity - normal_speed * normal
                                       + normal.cross(lever * state.angular_velocity[p]))
                own_type = state.particle_type[p]
                force_on_p, tangential_force, new_history = self.law(
                    overlap, normal, normal_speed, tangential_velocity,
                    own_radius, 1.0 / state.inverse_mass[p],
                    self.wall_table.effective_youngs[wall, own_type],
                    self.wall_table.effective_shear[wall, own_type],
                    self.wall_table.damping_ratio[wall, own_type],
                    self.wall_table.friction[wall, own_type],
                    state.wall_history[p, wall], self.time_step)
                force += force_on_p
                torque -= lever * normal.cross(tangential_force)
                worst_overlap = ti.max(worst_overlap, overlap)
            state.wall_history[p, wall] = new_history
        state.force[p] = force
        state.torque[p] = torque
        state.overlap_ratio[p] = worst_overlap / (2.0 * own_radius)
