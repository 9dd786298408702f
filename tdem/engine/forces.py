"""The contact pass: forces and torques of all contacts, in two passes without atomics.

Pass one evaluates each particle pair once, by the particle with the smaller id (the pair's
owner, "i"), and leaves the result in the pair's entry of the neighbour list. Pass two has every
particle sum its row in row order (the same order for any thread count and memory order, so
runs are deterministic), then its plane walls and its mesh triangles (compiled only when the
scene has some).

These are Taichi functions on :class:`ForceFunctions`, one per choice of compiled physics
(:func:`force_functions`); the kernels that call them are :mod:`tdem.engine.integrate`'s. Every
scene-dependent number (parameters per pair of kinds, walls, the cohesion's reach) is data in
the engine's fields.
"""

import dataclasses
import functools
from collections import namedtuple

import numpy as np

from tdem.backend.taichi_api import ti
from tdem.case.wall_mesh import FACE, SAME_POINT_FRACTION
from tdem.contact import ContactSlots, pair_parameters
from tdem.contact.laws import make_contact_law
from tdem.contact.mechanics import hooke_stiffness
from tdem.contact.slots import CONTACT_DISTANCE, ROLLING_INERTIA_FACTOR, UNSCALED, size_scaling
from tdem.engine.neighbors import PAIR_RESULT_SIZE, minimum_image, plane_bit
from tdem.engine.state import SPHERE_INERTIA_FACTOR
from tdem.engine.views import TableRow, write_rows
from tdem.engine.walls import PlaneWalls, TriangleWalls, closest_on, contains, feature_vertices, owns, signed_distance

f64 = ti.f64
# One particle's values, read from the state once by the force pass and handed to the wall laws
# (its inverse mass and inertia only where sizes are drawn per particle, else 0).
Particle = namedtuple("Particle", "position velocity angular_velocity radius particle_type inverse_mass "
                                  "inverse_inertia")
# The rolling inertia about the contact point, 7/5 m r², over the sphere's own 2/5 m r².
ROLLING_OVER_SPHERE_INERTIA = ROLLING_INERTIA_FACTOR / SPHERE_INERTIA_FACTOR

# Mesh contacts one particle can hold at once (a sphere in a concave corner of a box has 3).
MESH_CONTACTS_PER_PARTICLE = 6
# A contact whose closest point moved less than this multiple of the particle's own step
# (|v| dt) since the last step is the same contact, also when it moved onto a neighbouring
# triangle (the closest point of a convex piece of surface moves at most as far as the centre).
CONTACT_POINT_TRAVEL_FACTOR = 2.0
# Entries of the flag array the stepping kernels write: a particle moved more than half the
# skin (rebuild first); mesh contacts that found no free place (must stay 0; checked by the host).
MOVED_TOO_FAR = 0
MESH_OVERFLOW = 1
N_FLAGS = 2


def parameter_table(slots: ContactSlots, table, sized: bool = False,
                    characteristic_speed: float = 0.0) -> np.ndarray:
    """A dense [a, b, k] table of what the compiled contact law reads: k runs over
    ``slots.parameter_names`` (:func:`tdem.contact.pair_parameters`); an engine holds it as one
    vector per entry, one load. Where every particle of a type has the type's radius and mass,
    R* and m* are per pair of kinds and in the table; where sizes are drawn per particle
    (``sized``) the table holds each parameter at R* = 1 m, m* = 1 kg, I_r = 1 kg·m² (Hooke's
    spring at ``characteristic_speed``, m/s), and the kernel scales it for each contact
    (:data:`tdem.contact.slots.SIZE_SCALING`)."""
    shape = table.effective_radius.shape
    values = np.zeros((shape[0], shape[1], len(slots.parameter_names)))
    if sized:
        unit, nothing = np.ones(shape), np.zeros(shape)
        table = dataclasses.replace(table, effective_radius=unit, effective_mass=unit, rolling_inertia=unit,
                                    contact_distance=nothing,
                                    hooke_stiffness=hooke_stiffness(unit, table.effective_youngs, unit,
                                                                    characteristic_speed))
    if shape[0] and shape[1]:
        parameters = pair_parameters(slots, table)
        for column, name in enumerate(slots.parameter_names):
            values[:, :, column] = parameters[name]
    return values


class ContactForces:
    """The contact pass' scene data — parameter tables, plane walls, triangles — written into
    an engine, whose compiled functions for ``slots`` compute ``state.force`` and
    ``state.torque`` (gravity is added by the integrator)."""

    def __init__(self, slots: ContactSlots, type_pairs, wall_pairs, walls: PlaneWalls, triangles: TriangleWalls,
                 engine, characteristic_speed: float = 0.0):
        self.slots = slots
        self.engine = engine
        sized = engine.forces.sized
        self.type_table = parameter_table(slots, type_pairs, sized, characteristic_speed)
        self.wall_table = parameter_table(slots, wall_pairs, sized, characteristic_speed)
        self.names = slots.parameter_names
        write_rows(engine.tables.type, self.type_table)
        write_rows(engine.tables.wall, self.wall_table)
        self.walls, self.triangles = walls, triangles
        walls.write(engine.planes)
        triangles.write(engine.triangles)
        engine.flags.fill(0)

    def mesh_overflow(self) -> int:
        """Mesh contacts that found no free place since the engine was taken (must stay 0)."""
        return int(self.engine.flags.to_numpy()[MESH_OVERFLOW])


def compile_key(slots: ContactSlots, has_mesh: bool, sized: bool = False, periodic: bool = False) -> tuple:
    """What the compiled kernels depend on: the slot choices (not the reach's value), whether
    sizes are drawn per particle, whether the domain has periodic axes (not which: run-time
    data) and, last, whether there are mesh walls."""
    return (slots.normal, slots.tangential, slots.rolling, slots.cohesion, slots.limit_force,
            slots.tangential_damping, slots.history_rotation, sized, periodic, has_mesh)


@functools.lru_cache(maxsize=None)
def force_functions(key: tuple) -> "ForceFunctions":
    """The one :class:`ForceFunctions` of this process for a :func:`compile_key`."""
    (normal, tangential, rolling, cohesion, limit_force, tangential_damping, history_rotation, sized, periodic,
     has_mesh) = key
    # a stand-in reach: the slots' validation wants one with cohesion; its value is run-time data
    slots = ContactSlots(normal=normal, tangential=tangential, rolling=rolling, cohesion=cohesion,
                         limit_force=limit_force, tangential_damping=tangential_damping,
                         history_rotation=history_rotation, reach=1.0 if cohesion != "none" else 0.0)
    return ForceFunctions(slots, has_mesh, sized, periodic)


@ti.func
def _power(value, exponent: ti.template()):
    """value^exponent for a compile-time exponent (1 for 0, the value for 1, a root for ½)."""
    result = 1.0
    if ti.static(exponent == 1.0):
        result = value
    elif ti.static(exponent == 0.5):
        result = ti.sqrt(value)
    elif ti.static(exponent != 0.0):
        result = ti.pow(value, exponent)
    return result


@ti.data_oriented
class ForceFunctions:
    """The force pass' Taichi functions for one choice of physics: ``slots`` (the law, what
    the histories hold), ``has_mesh``, ``sized`` (sizes drawn per particle: R*, m* and I_r
    from the two particles) and ``periodic`` (contacts by the minimum image, positions wrapped).
    They read the scene through the named tuples the kernels build (state, neighbours, walls,
    triangles, tables, scene scalars)."""

    def __init__(self, slots: ContactSlots, has_mesh: bool, sized: bool = False, periodic: bool = False):
        self.slots = slots
        self.law = make_contact_law(slots)
        self.names = slots.parameter_names
        self.sized, self.periodic = sized, periodic
        self.scaling = size_scaling(slots)
        self.cohesive = slots.cohesion != "none"  # pairs interact beyond contact: compile that test
        self.rolls = slots.rolling != "none"  # compile the rolling torques at all
        self.history_size = slots.history_size
        self.has_mesh = has_mesh

    @ti.func
    def parameters(self, table: ti.template(), a, b, effective_radius, effective_mass, rolling_inertia,
                   contact_distance):
        """The law's parameters for the pair of kinds [a, b] of ``table``, loaded once into
        registers (a local vector) and read by name. Where sizes are drawn per particle the
        entry (per unit R*, m*, I_r) is scaled for this contact by R* (m), m* (kg) and I_r
        (kg·m²), and its contact distance is r_a + r_b (m); elsewhere those are not read."""
        row = table[a, b]
        if ti.static(self.sized):
            for column in ti.static(range(len(self.names))):
                radius_exponent, mass_exponent, inertia_exponent = ti.static(self.scaling[column])
                if ti.static(self.names[column] == CONTACT_DISTANCE):
                    row[column] = contact_distance
                elif ti.static(self.scaling[column] != UNSCALED):
                    row[column] *= (_power(effective_radius, radius_exponent)
                                    * _power(effective_mass, mass_exponent)
                                    * _power(rolling_inertia, inertia_exponent))
        return ti.static(TableRow((self.names, row)))

    @ti.func
    def wall_contact(self, tables: ti.template(), particle: ti.template(), normal, overlap, wall, history,
                     time_step):
        """Force, torque and new history of ``particle`` (a :class:`Particle`, read once by the
        caller) touching wall ``wall`` (plane or triangle) with ``overlap`` (m; negative: a gap,
        with cohesion) along ``normal`` (unit, from the wall to the centre)."""
        lever = particle.radius - 0.5 * overlap
        velocity = particle.velocity
        spin = particle.angular_velocity
        normal_speed = velocity.dot(normal)
        tangential_velocity = velocity - normal_speed * normal + normal.cross(lever * spin)
        mass, rolling_inertia = 1.0, 1.0  # against a fixed wall: the particle's own R, m and I_r
        if ti.static(self.sized):
            mass, rolling_inertia = 1.0 / particle.inverse_mass, ROLLING_OVER_SPHERE_INERTIA / particle.inverse_inertia
        force, tangential_force, rolling_torque, new_history = self.law(
            overlap, normal, normal_speed, tangential_velocity, spin,
            self.parameters(tables.wall, wall, particle.particle_type, particle.radius, mass, rolling_inertia,
                            particle.radius), history, time_step)
        torque = -lever * normal.cross(tangential_force)
        if ti.static(self.rolls):
            torque += rolling_torque
        return force, torque, new_history

    @ti.func
    def owned_pairs(self, state: ti.template(), neighbors: ti.template(), tables: ti.template(),
                    scalars: ti.template(), i, time_step):
        """Pass one of the force pass: evaluate the pairs that particle ``i`` owns (neighbours
        with larger ids: the end of its row), update their tangential histories, leave in each
        pair's entry what the other particle takes from it, and store i's own sum of them in
        ``state.force``/``state.torque`` (pass two adds the rest)."""
        force = ti.Vector([0.0, 0.0, 0.0], dt=f64)
        torque = ti.Vector([0.0, 0.0, 0.0], dt=f64)
        worst_overlap = 0.0
        position_i, velocity_i, radius_i = state.position[i], state.velocity[i], state.radius[i]
        angular_velocity_i, type_i = state.angular_velocity[i], state.particle_type[i]
        first = neighbors.start[i] + neighbors.lower[i]
        owned = neighbors.owned_start[i] - first  # + entry: the pair's owned position
        for entry in range(first, neighbors.start[i] + neighbors.count[i]):
            j = neighbors.pair_index[entry]
            radius_j = state.radius[j]
            separation = position_i - state.position[j]
            if ti.static(self.periodic):
                separation = minimum_image(scalars, separation)
            radius_sum = radius_i + radius_j
            distance_squared = separation.norm_sqr()
            interacting = radius_sum
            if ti.static(self.cohesive):  # cohesion reaches beyond contact
                interacting = radius_sum + scalars.reach
            if distance_squared < interacting * interacting:
                distance = ti.sqrt(distance_squared)
                normal = separation * (1.0 / distance)
                overlap = radius_sum - distance
                lever_i = radius_i - 0.5 * overlap
                lever_j = radius_j - 0.5 * overlap
                angular_velocity_j = state.angular_velocity[j]
                relative_velocity = velocity_i - state.velocity[j]
                normal_speed = relative_velocity.dot(normal)
                tangential_velocity = (relative_velocity - normal_speed * normal
                                       + normal.cross(lever_i * angular_velocity_i
                                                      + lever_j * angular_velocity_j))
                effective_radius, effective_mass, rolling_inertia = 1.0, 1.0, 1.0  # read only when sized
                if ti.static(self.sized):
                    effective_radius = radius_i * radius_j / radius_sum
                    effective_mass = 1.0 / (state.inverse_mass[i] + state.inverse_mass[j])
                    rolling_inertia = (ROLLING_OVER_SPHERE_INERTIA
                                       / (state.inverse_inertia[i] + state.inverse_inertia[j]))
                force_on_i, tangential_force, rolling_torque, new_history = self.law(
                    overlap, normal, normal_speed, tangential_velocity,
                    angular_velocity_i - angular_velocity_j,
                    self.parameters(tables.type, type_i, state.particle_type[j], effective_radius, effective_mass,
                                    rolling_inertia, radius_sum),
                    neighbors.pair_history[owned + entry], time_step)
                neighbors.pair_history[owned + entry] = new_history
                neighbors.pair_live[owned + entry] = ti.u8(1)
                lever_cross_force = normal.cross(tangential_force)
                force += force_on_i
                torque -= lever_i * lever_cross_force
                worst_overlap = ti.max(worst_overlap, overlap)
                other_torque = -lever_j * lever_cross_force
                if ti.static(self.rolls):
                    torque += rolling_torque
                    other_torque -= rolling_torque
                neighbors.pair_result[owned + entry] = ti.Vector([force_on_i[0], force_on_i[1], force_on_i[2],
                                                other_torque[0], other_torque[1], other_torque[2], overlap])
            elif neighbors.pair_live[owned + entry]:  # apart since the last pass: its spring goes
                neighbors.pair_history[owned + entry] = ti.Vector([0.0] * self.history_size, dt=f64)
                neighbors.pair_live[owned + entry] = ti.u8(0)
        state.force[i] = force
        state.torque[i] = torque
        state.overlap_ratio[i] = worst_overlap

    @ti.func
    def gather(self, state: ti.template(), neighbors: ti.template(), planes: ti.template(),
               triangles: ti.template(), tables: ti.template(), scalars: ti.template(), flags: ti.template(), p,
               time_step):
        """Pass two of the force pass: add to particle ``p``'s own pairs (pass one) the pairs
        its neighbours own, in row order (through the mirror entries), then its wall and mesh
        contacts."""
        force = state.force[p]
        torque = state.torque[p]
        # read once into registers (in a parallel loop the compiler may not reuse a field's value)
        position, velocity, spin = state.position[p], state.velocity[p], state.angular_velocity[p]
        own_radius, own_type = state.radius[p], state.particle_type[p]
        inverse_mass, inverse_inertia = 0.0, 0.0
        if ti.static(self.sized):
            inverse_mass, inverse_inertia = state.inverse_mass[p], state.inverse_inertia[p]
        particle = ti.static(Particle(position, velocity, spin, own_radius, own_type, inverse_mass, inverse_inertia))
        worst_overlap = state.overlap_ratio[p]  # pass one left the overlap itself there
        first = neighbors.start[p]
        owned_start = neighbors.owned_start[p]
        for entry in range(first, first + neighbors.lower[p]):
            owned_position = neighbors.pair_mirror[entry - owned_start]
            if neighbors.pair_live[owned_position]:  # pass one wrote a result (else the pair is apart)
                result = neighbors.pair_result[owned_position]
                overlap = result[PAIR_RESULT_SIZE - 1]
                if ti.static(self.cohesive) or overlap > 0.0:  # cohesion: a pair apart within reach pulls
                    force -= ti.Vector([result[0], result[1], result[2]])
                    torque += ti.Vector([result[3], result[4], result[5]])
                    worst_overlap = ti.max(worst_overlap, overlap)
        reach = scalars.reach
        near = neighbors.plane_mask[p]  # the planes within reach until the next rebuild
        for wall in range(scalars.n_planes):
            if near & plane_bit(wall):
                overlap = own_radius - signed_distance(planes, wall, particle.position)
                new_history = ti.Vector([0.0] * self.history_size, dt=f64)
                if overlap > -reach:
                    wall_force, wall_torque, new_history = self.wall_contact(
                        tables, particle, planes.normal[wall], overlap, wall, state.wall_history[p, wall],
                        time_step)
                    force += wall_force
                    torque += wall_torque
                    worst_overlap = ti.max(worst_overlap, overlap)
                state.wall_history[p, wall] = new_history
        if ti.static(self.has_mesh):
            # nothing to do (and nothing to rewrite) for a particle with no candidate triangle and
            # no mesh contact (its places fill from the first: an empty first entry means none)
            if neighbors.triangle_count[p] > 0 or state.mesh_triangle[p, 0] >= 0:
                mesh_force, mesh_torque, mesh_overlap = self.mesh_contacts(state, neighbors, triangles, tables,
                                                                           scalars, flags, p, particle, time_step)
                force += mesh_force
                torque += mesh_torque
                worst_overlap = ti.max(worst_overlap, mesh_overlap)
        state.force[p] = force
        state.torque[p] = torque
        state.overlap_ratio[p] = worst_overlap / (2.0 * own_radius)

    @ti.func
    def is_local_minimum(self, neighbors: ti.template(), triangles: ti.template(), first, end, t, feature, position,
                         distance_squared):
        """Whether triangle t's closest point, on its edge or vertex ``feature``, is a local
        minimum of the distance to the mesh: no candidate triangle that contains that edge or
        vertex has a strictly closer point on another feature (tdem.case.wall_mesh's rule)."""
        low, high = feature_vertices(triangles, t, feature)
        minimum = True
        for entry in range(first, end):
            u = neighbors.triangle_index[entry]
            if u != t and contains(triangles, u, low, high):
                point, other_feature = closest_on(triangles, u, position)
                if (position - point).norm_sqr() < distance_squared:
                    other_low, other_high = feature_vertices(triangles, u, other_feature)
                    if other_low != low or other_high != high:
                        minimum = False
        return minimum

    @ti.func
    def mesh_contacts(self, state: ti.template(), neighbors: ti.template(), triangles: ti.template(),
                      tables: ti.template(), scalars: ti.template(), flags: ti.template(), p, particle: ti.template(),
                      time_step):
        """Contacts of particle p (``particle``: its values) with its candidate triangles: one per local minimum of the
        distance from its centre to the surface (tdem.case.wall_mesh's module docstring).

        A face point counts; an edge or vertex point counts once (its owner reports it) and only
        if no triangle containing it is strictly closer. Points closer than SAME_POINT_FRACTION of
        the radius (rounding ties) are one contact. A contact keeps its history while it stays on
        its triangle or while its point moves continuously onto a neighbouring one (less than
        CONTACT_POINT_TRAVEL_FACTOR times the particle's step |v| dt): a sphere sliding or
        rolling across a seam, flat or not, keeps its tangential spring."""
        room = ti.static(MESH_CONTACTS_PER_PARTICLE)
        position = particle.position
        radius = particle.radius
        found_triangle = ti.Vector([-1] * room, dt=ti.i32)
        found_overlap = ti.Vector([0.0] * room, dt=f64)
        found_point = ti.Matrix([[0.0, 0.0, 0.0] for _ in range(room)], dt=f64)
        n_found = 0
        same_point = SAME_POINT_FRACTION * radius
        interacting = radius
        if ti.static(self.cohesive):  # cohesion reaches beyond contact
            interacting = radius + scalars.reach
        first = neighbors.triangle_start[p]
        end = first + neighbors.triangle_count[p]
        for entry in range(first, end):
            t = neighbors.triangle_index[entry]
            point, feature = closest_on(triangles, t, position)
            distance_squared = (position - point).norm_sqr()
            if distance_squared < interacting * interacting and owns(triangles, t, feature):
                keep = True
                if feature != FACE:
                    keep = self.is_local_minimum(neighbors, triangles, first, end, t, feature, position,
                                                 distance_squared)
                if keep:
                    overlap = radius - ti.sqrt(distance_squared)
                    duplicate = -1
                    for k in ti.static(range(room)):
                        if k < n_found:
                            existing = ti.Vector([found_point[k, 0], found_point[k, 1], found_point[k, 2]])
                            if (existing - point).norm() <= same_point:
                                duplicate = k
                    if duplicate < 0 and n_found >= room:
                        ti.atomic_add(flags[MESH_OVERFLOW], 1)
                    target = duplicate
                    if duplicate < 0:
                        target = n_found
                        n_found += 1
                    for k in ti.static(range(room)):
                        if k == target and (duplicate < 0 or overlap > found_overlap[k]):
                            found_triangle[k] = t
                            found_overlap[k] = overlap
                            for axis in ti.static(range(3)):
                                found_point[k, axis] = point[axis]
        # each contact's history: the old contact on the same triangle, else the nearest old
        # contact point within this step's travel that no other contact continues
        travel = CONTACT_POINT_TRAVEL_FACTOR * particle.velocity.norm() * time_step + same_point
        continued = ti.Vector([-1] * room, dt=ti.i32)
        taken = ti.Vector([0] * room, dt=ti.i32)
        old_triangle = ti.Vector([state.mesh_triangle[p, m] for m in ti.static(range(room))], dt=ti.i32)
        for k in ti.static(range(room)):
            for m in ti.static(range(room)):
                if k < n_found and continued[k] < 0 and taken[m] == 0 \
                        and old_triangle[m] == found_triangle[k]:
                    continued[k] = m
                    taken[m] = 1
        for k in ti.static(range(room)):
            if k < n_found and continued[k] < 0:
                point = ti.Vector([found_point[k, 0], found_point[k, 1], found_point[k, 2]])
                nearest = travel * travel
                for m in ti.static(range(room)):
                    if taken[m] == 0 and old_triangle[m] >= 0:
                        moved_squared = (point - state.mesh_point[p, m]).norm_sqr()
                        if moved_squared <= nearest:
                            nearest = moved_squared
                            continued[k] = m
                for m in ti.static(range(room)):
                    if continued[k] == m:
                        taken[m] = 1
        force = ti.Vector([0.0, 0.0, 0.0], dt=f64)
        torque = ti.Vector([0.0, 0.0, 0.0], dt=f64)
        worst_overlap = 0.0
        history_size = ti.static(self.history_size)
        new_history = ti.Matrix([[0.0] * history_size for _ in range(room)], dt=f64)
        for k in ti.static(range(room)):
            if k < n_found:
                t = found_triangle[k]
                point = ti.Vector([found_point[k, 0], found_point[k, 1], found_point[k, 2]])
                offset = position - point
                distance = offset.norm()
                normal = triangles.normal[t]
                if distance > same_point:
                    normal = offset / distance
                elif normal.dot(offset) < 0.0:
                    normal = -normal
                previous = ti.Vector([0.0] * history_size, dt=f64)
                if continued[k] >= 0:
                    previous = state.mesh_history[p, continued[k]]
                contact_force, contact_torque, history = self.wall_contact(
                    tables, particle, normal, found_overlap[k], triangles.wall[t], previous, time_step)
                force += contact_force
                torque += contact_torque
                worst_overlap = ti.max(worst_overlap, found_overlap[k])
                for column in ti.static(range(history_size)):
                    new_history[k, column] = history[column]
        for k in ti.static(range(room)):
            state.mesh_triangle[p, k] = found_triangle[k]
            state.mesh_point[p, k] = ti.Vector([found_point[k, 0], found_point[k, 1], found_point[k, 2]])
            state.mesh_history[p, k] = ti.Vector([new_history[k, column] for column in range(history_size)])
        return force, torque, worst_overlap
