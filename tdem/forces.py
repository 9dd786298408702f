"""The contact pass: forces and torques of all contacts, in two passes without atomics.

Pass one evaluates each particle pair once, by the particle with the smaller id (the pair's
owner, "i"), and leaves the result in the pair's slot of the neighbour list. Pass two has every
particle sum its row in row order (the same order for any thread count and memory order, so
runs are deterministic), then its plane walls, unrolled at compile time (a scene without plane
walls compiles no wall code), and its mesh triangles (compiled only when the scene has some).
"""

import numpy as np
import taichi as ti

from .contact import ContactSlots, make_contact_law, pair_parameters
from .mesh import (EDGE_AB, EDGE_BC, EDGE_CA, FACE, FEATURE_CORNERS, SAME_POINT_FRACTION, VERTEX_A,
                   VERTEX_B, VERTEX_C)
from .neighbors import PAIR_RESULT_SIZE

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


# Mesh contacts one particle can hold at once (a sphere in a concave corner of a box has 3).
MESH_CONTACT_SLOTS = 6
# A contact whose closest point moved less than this multiple of the particle's own step
# (|v| dt) since the last step is the same contact, also when it moved onto a neighbouring
# triangle (the closest point of a convex piece of surface moves at most as far as the centre).
CONTACT_POINT_TRAVEL_FACTOR = 2.0


@ti.func
def closest_point_on_triangle(point, a, b, c):
    """Closest point of triangle abc to ``point`` and the feature holding it (Ericson, *Real-Time
    Collision Detection*, 2005, §5.1.5)."""
    ab, ac, ap = b - a, c - a, point - a
    d1, d2 = ab.dot(ap), ac.dot(ap)
    bp = point - b
    d3, d4 = ab.dot(bp), ac.dot(bp)
    cp = point - c
    d5, d6 = ab.dot(cp), ac.dot(cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    closest = a
    feature = VERTEX_A
    if d1 <= 0.0 and d2 <= 0.0:
        closest, feature = a, VERTEX_A
    elif d3 >= 0.0 and d4 <= d3:
        closest, feature = b, VERTEX_B
    elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        closest, feature = a + d1 / (d1 - d3) * ab, EDGE_AB
    elif d6 >= 0.0 and d5 <= d6:
        closest, feature = c, VERTEX_C
    elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        closest, feature = a + d2 / (d2 - d6) * ac, EDGE_CA
    elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        closest, feature = b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b), EDGE_BC
    else:
        scale = 1.0 / (va + vb + vc)
        closest, feature = a + ab * (vb * scale) + ac * (vc * scale), FACE
    return closest, feature


@ti.data_oriented
class TriangleWalls:
    """All mesh-wall triangles of a scene: corners, unit normals, vertex ids (global over the
    scene's meshes, for adjacency), ownership of edges and vertices (bit k: edge k = AB, BC, CA;
    bit 3 + k: vertex k) and the wall each belongs to (index into the wall pair table)."""

    def __init__(self, meshes, first_wall_index: int):
        self.n = sum(mesh.n_faces for mesh in meshes)
        slots = max(self.n, 1)
        self.corner_a = ti.Vector.field(3, f64, shape=slots)
        self.corner_b = ti.Vector.field(3, f64, shape=slots)
        self.corner_c = ti.Vector.field(3, f64, shape=slots)
        self.normal = ti.Vector.field(3, f64, shape=slots)
        self.vertex_id = ti.Vector.field(3, ti.i32, shape=slots)
        self.owned = ti.field(ti.i32, shape=slots)
        self.wall = ti.field(ti.i32, shape=slots)
        if not self.n:
            return
        corners, normals, vertex_ids, owned, wall = [], [], [], [], []
        vertex_offset = 0
        for index, mesh in enumerate(meshes):
            corners.append(mesh.vertices[mesh.faces])
            normals.append(mesh.normals)
            vertex_ids.append(mesh.faces + vertex_offset)
            bits = (mesh.owns_edge.astype(np.int32) << np.arange(3)).sum(axis=1)
            bits += (mesh.owns_vertex.astype(np.int32) << (3 + np.arange(3))).sum(axis=1)
            owned.append(bits)
            wall.append(np.full(mesh.n_faces, first_wall_index + index))
            vertex_offset += len(mesh.vertices)
        corners = np.concatenate(corners)
        self.corners = corners  # (T, 3, 3) for binning on the host
        self.corner_a.from_numpy(corners[:, 0].copy())
        self.corner_b.from_numpy(corners[:, 1].copy())
        self.corner_c.from_numpy(corners[:, 2].copy())
        self.normal.from_numpy(np.concatenate(normals))
        self.vertex_id.from_numpy(np.concatenate(vertex_ids).astype(np.int32))
        self.owned.from_numpy(np.concatenate(owned).astype(np.int32))
        self.wall.from_numpy(np.concatenate(wall).astype(np.int32))

    @ti.func
    def closest(self, t, position):
        return closest_point_on_triangle(position, self.corner_a[t], self.corner_b[t], self.corner_c[t])

    @ti.func
    def owns(self, t, feature):
        """Whether triangle t owns the feature (faces are always its own)."""
        result = True
        if feature != FACE:
            result = (self.owned[t] >> (feature - 1)) & 1 == 1
        return result

    @ti.func
    def feature_vertices(self, t, feature):
        """The feature's vertex ids, smaller first: an edge (i, j), a vertex (i, i), the face
        (−1, −1)."""
        ids = self.vertex_id[t]
        first, second = -1, -1
        for candidate in ti.static(range(EDGE_AB, len(FEATURE_CORNERS))):  # tdem.mesh's table
            if feature == candidate:
                first, second = ids[FEATURE_CORNERS[candidate][0]], ids[FEATURE_CORNERS[candidate][1]]
        return ti.min(first, second), ti.max(first, second)

    @ti.func
    def contains(self, t, first, second):
        """Whether triangle t has the vertices ``first`` and ``second`` (an edge, or a vertex
        when they are equal)."""
        ids = self.vertex_id[t]
        has_first = ids[0] == first or ids[1] == first or ids[2] == first
        has_second = ids[0] == second or ids[1] == second or ids[2] == second
        return has_first and has_second


@ti.data_oriented
class ParameterTable:
    """A dense [a, b] table of what the compiled contact law reads (every particle of a type
    has the type's radius and mass, so R* and m* are per pair of kinds): one Taichi struct per
    pair whose members are exactly ``slots.parameter_names``
    (:func:`tdem.contact.pair_parameters`)."""

    def __init__(self, slots: ContactSlots, table):
        shape = table.effective_radius.shape
        slots_shape = (max(shape[0], 1), max(shape[1], 1))
        self.names = slots.parameter_names
        self.values = ti.Struct.field({name: f64 for name in self.names}, shape=slots_shape)
        if shape[0] and shape[1]:
            self.values.from_numpy(pair_parameters(slots, table))

    @ti.func
    def law_parameters(self, a, b):
        """The parameter struct of the pair of kinds [a, b]."""
        return self.values[a, b]


@ti.data_oriented
class ContactForces:
    """Computes ``state.force`` and ``state.torque`` from contacts (gravity is added by the
    integrator). ``slots`` fixes the compiled physics."""

    def __init__(self, slots: ContactSlots, type_pairs, wall_pairs, walls: PlaneWalls,
                 triangles: TriangleWalls, time_step: float):
        self.slots = slots
        self.law = make_contact_law(slots)
        self.type_table = ParameterTable(slots, type_pairs)
        self.wall_table = ParameterTable(slots, wall_pairs)
        # how far beyond contact a pair interacts (cohesion), m; 0 compiles the touching test alone
        self.reach = float(slots.reach)
        self.rolls = slots.rolling != "none"  # compile the rolling torques at all
        self.history_size = slots.history_size
        self.walls = walls
        self.triangles = triangles
        self.time_step = float(time_step)
        # mesh contacts that found no free slot (must stay 0; checked by the host)
        self.mesh_overflow = ti.field(ti.i32, shape=())

    @ti.func
    def wall_contact(self, state: ti.template(), p, normal, overlap, wall, history, time_step):
        """Force, torque and new history of particle p touching wall ``wall`` (plane or
        triangle) with ``overlap`` (m; negative: a gap, with cohesion) along ``normal`` (unit,
        from the wall to the centre)."""
        lever = state.radius[p] - 0.5 * overlap
        velocity = state.velocity[p]
        spin = state.angular_velocity[p]
        normal_speed = velocity.dot(normal)
        tangential_velocity = velocity - normal_speed * normal + normal.cross(lever * spin)
        force, tangential_force, rolling_torque, new_history = self.law(
            overlap, normal, normal_speed, tangential_velocity, spin,
            self.wall_table.law_parameters(wall, state.particle_type[p]), history, time_step)
        torque = -lever * normal.cross(tangential_force)
        if ti.static(self.rolls):
            torque += rolling_torque
        return force, torque, new_history

    @ti.kernel
    def compute(self, state: ti.template(), neighbors: ti.template(), pairs: ti.template(),
                triangle_index: ti.template(), n: ti.i32, spring_time_step: f64, serial: ti.template()):
        """Forces and torques on particles [0, n); ``serial`` (compile time) runs one thread.
        The springs advance by ``spring_time_step`` (s): the step, or 0 in the set-up pass (as
        LIGGGHTS' set-up, shearupdate = 0). The growable buffers of ``neighbors`` come as their
        own arguments, so that a grown buffer recompiles the kernel."""
        ti.loop_config(serialize=serial)
        for p in range(n):
            self.owned_pairs(state, neighbors, pairs, p, spring_time_step)
        ti.loop_config(serialize=serial)
        for p in range(n):
            self.gather(state, neighbors, pairs, triangle_index, p, spring_time_step)

    @ti.func
    def owned_pairs(self, state: ti.template(), neighbors: ti.template(), pairs: ti.template(), i, time_step):
        """Pass one of the force pass: evaluate the pairs that particle ``i`` owns (neighbours
        with larger ids: the end of its row), update their tangential histories, leave in each
        pair's slot what the other particle takes from it, and store i's own sum of them in
        ``state.force``/``state.torque`` (pass two adds the rest)."""
        force = ti.Vector([0.0, 0.0, 0.0], dt=f64)
        torque = ti.Vector([0.0, 0.0, 0.0], dt=f64)
        worst_overlap = 0.0
        position_i, velocity_i, radius_i = state.position[i], state.velocity[i], state.radius[i]
        angular_velocity_i, type_i = state.angular_velocity[i], state.particle_type[i]
        first = neighbors.start[i] + neighbors.lower[i]
        for slot in range(first, neighbors.start[i] + neighbors.count[i]):
            j = pairs.index[slot]
            separation = position_i - state.position[j]
            radius_sum = radius_i + state.radius[j]
            distance_squared = separation.norm_sqr()
            new_history = ti.Vector([0.0] * self.history_size, dt=f64)
            interacting = radius_sum
            if ti.static(self.reach > 0.0):  # cohesion reaches beyond contact
                interacting = radius_sum + self.reach
            if distance_squared < interacting * interacting:
                distance = ti.sqrt(distance_squared)
                normal = separation * (1.0 / distance)
                overlap = radius_sum - distance
                lever_i = radius_i - 0.5 * overlap
                lever_j = state.radius[j] - 0.5 * overlap
                angular_velocity_j = state.angular_velocity[j]
                relative_velocity = velocity_i - state.velocity[j]
                normal_speed = relative_velocity.dot(normal)
                tangential_velocity = (relative_velocity - normal_speed * normal
                                       + normal.cross(lever_i * angular_velocity_i
                                                      + lever_j * angular_velocity_j))
                force_on_i, tangential_force, rolling_torque, new_history = self.law(
                    overlap, normal, normal_speed, tangential_velocity,
                    angular_velocity_i - angular_velocity_j,
                    self.type_table.law_parameters(type_i, state.particle_type[j]),
                    pairs.history[slot], time_step)
                lever_cross_force = normal.cross(tangential_force)
                force += force_on_i
                torque -= lever_i * lever_cross_force
                worst_overlap = ti.max(worst_overlap, overlap)
                other_torque = -lever_j * lever_cross_force
                if ti.static(self.rolls):
                    torque += rolling_torque
                    other_torque -= rolling_torque
                pairs.result[slot] = ti.Vector([force_on_i[0], force_on_i[1], force_on_i[2],
                                                other_torque[0], other_torque[1], other_torque[2], overlap])
            else:
                if ti.static(self.reach > 0.0):  # pass two adds every slot
                    pairs.result[slot] = ti.Vector([0.0] * PAIR_RESULT_SIZE, dt=f64)
                else:  # apart: only the overlap is read
                    pairs.result[slot][PAIR_RESULT_SIZE - 1] = 0.0
            pairs.history[slot] = new_history
        state.force[i] = force
        state.torque[i] = torque
        state.overlap_ratio[i] = worst_overlap

    @ti.func
    def gather(self, state: ti.template(), neighbors: ti.template(), pairs: ti.template(),
               triangle_index: ti.template(), p, time_step):
        """Pass two of the force pass: add to particle ``p``'s own pairs (pass one) the pairs
        its neighbours own, in row order (through the mirror slots), then its wall and mesh
        contacts."""
        force = state.force[p]
        torque = state.torque[p]
        own_radius = state.radius[p]
        worst_overlap = state.overlap_ratio[p]  # pass one left the overlap itself there
        first = neighbors.start[p]
        for slot in range(first, first + neighbors.lower[p]):
            result = pairs.result[pairs.mirror[slot]]
            overlap = result[PAIR_RESULT_SIZE - 1]
            if ti.static(self.reach > 0.0):  # cohesion: a pair apart may pull (its slot holds 0 if not)
                force -= ti.Vector([result[0], result[1], result[2]])
                torque += ti.Vector([result[3], result[4], result[5]])
                worst_overlap = ti.max(worst_overlap, overlap)
            elif overlap > 0.0:
                force -= ti.Vector([result[0], result[1], result[2]])
                torque += ti.Vector([result[3], result[4], result[5]])
                worst_overlap = ti.max(worst_overlap, overlap)
        for wall in ti.static(range(self.walls.n)):
            overlap = own_radius - self.walls.signed_distance(wall, state.position[p])
            new_history = ti.Vector([0.0] * self.history_size, dt=f64)
            if overlap > -self.reach:
                wall_force, wall_torque, new_history = self.wall_contact(
                    state, p, self.walls.normal[wall], overlap, wall, state.wall_history[p, wall], time_step)
                force += wall_force
                torque += wall_torque
                worst_overlap = ti.max(worst_overlap, overlap)
            state.wall_history[p, wall] = new_history
        if ti.static(self.triangles.n > 0):
            mesh_force, mesh_torque, mesh_overlap = self.mesh_contacts(state, neighbors, triangle_index, p,
                                                                       time_step)
            force += mesh_force
            torque += mesh_torque
            worst_overlap = ti.max(worst_overlap, mesh_overlap)
        state.force[p] = force
        state.torque[p] = torque
        state.overlap_ratio[p] = worst_overlap / (2.0 * own_radius)

    @ti.func
    def is_local_minimum(self, triangle_index: ti.template(), first, end, t, feature, position, distance_squared):
        """Whether triangle t's closest point, on its edge or vertex ``feature``, is a local
        minimum of the distance to the mesh: no candidate triangle that contains that edge or
        vertex has a strictly closer point on another feature (tdem.mesh's rule)."""
        triangles = self.triangles
        low, high = triangles.feature_vertices(t, feature)
        minimum = True
        for entry in range(first, end):
            u = triangle_index[entry]
            if u != t and triangles.contains(u, low, high):
                point, other_feature = triangles.closest(u, position)
                if (position - point).norm_sqr() < distance_squared:
                    other_low, other_high = triangles.feature_vertices(u, other_feature)
                    if other_low != low or other_high != high:
                        minimum = False
        return minimum

    @ti.func
    def mesh_contacts(self, state: ti.template(), neighbors: ti.template(), triangle_index: ti.template(), p,
                      time_step):
        """Contacts of particle p with its candidate triangles: one per local minimum of the
        distance from its centre to the surface (tdem.mesh's module docstring).

        A face point counts; an edge or vertex point counts once (its owner reports it) and only
        if no triangle containing it is strictly closer. Points closer than SAME_POINT_FRACTION of
        the radius (rounding ties) are one contact. A contact keeps its history while it stays on
        its triangle or while its point moves continuously onto a neighbouring one (less than
        CONTACT_POINT_TRAVEL_FACTOR times the particle's step |v| dt): a sphere sliding or
        rolling across a seam, flat or not, keeps its tangential spring."""
        slots = ti.static(MESH_CONTACT_SLOTS)
        triangles = self.triangles
        position = state.position[p]
        radius = state.radius[p]
        found_triangle = ti.Vector([-1] * slots, dt=ti.i32)
        found_overlap = ti.Vector([0.0] * slots, dt=f64)
        found_point = ti.Matrix([[0.0, 0.0, 0.0] for _ in range(slots)], dt=f64)
        n_found = 0
        same_point = SAME_POINT_FRACTION * radius
        interacting = radius
        if ti.static(self.reach > 0.0):  # cohesion reaches beyond contact
            interacting = radius + self.reach
        first = neighbors.triangle_start[p]
        end = first + neighbors.triangle_count[p]
        for entry in range(first, end):
            t = triangle_index[entry]
            point, feature = triangles.closest(t, position)
            distance_squared = (position - point).norm_sqr()
            if distance_squared < interacting * interacting and triangles.owns(t, feature):
                keep = True
                if feature != FACE:
                    keep = self.is_local_minimum(triangle_index, first, end, t, feature, position,
                                                 distance_squared)
                if keep:
                    overlap = radius - ti.sqrt(distance_squared)
                    duplicate = -1
                    for k in ti.static(range(slots)):
                        if k < n_found:
                            existing = ti.Vector([found_point[k, 0], found_point[k, 1], found_point[k, 2]])
                            if (existing - point).norm() <= same_point:
                                duplicate = k
                    if duplicate < 0 and n_found >= slots:
                        ti.atomic_add(self.mesh_overflow[None], 1)
                    target = duplicate
                    if duplicate < 0:
                        target = n_found
                        n_found += 1
                    for k in ti.static(range(slots)):
                        if k == target and (duplicate < 0 or overlap > found_overlap[k]):
                            found_triangle[k] = t
                            found_overlap[k] = overlap
                            for axis in ti.static(range(3)):
                                found_point[k, axis] = point[axis]
        # each contact's history: the old contact on the same triangle, else the nearest old
        # contact point within this step's travel that no other contact continues
        travel = CONTACT_POINT_TRAVEL_FACTOR * state.velocity[p].norm() * time_step + same_point
        previous_slot = ti.Vector([-1] * slots, dt=ti.i32)
        taken = ti.Vector([0] * slots, dt=ti.i32)
        for k in ti.static(range(slots)):
            for m in ti.static(range(slots)):
                if k < n_found and previous_slot[k] < 0 and taken[m] == 0 \
                        and state.mesh_triangle[p, m] == found_triangle[k]:
                    previous_slot[k] = m
                    taken[m] = 1
        for k in ti.static(range(slots)):
            if k < n_found and previous_slot[k] < 0:
                point = ti.Vector([found_point[k, 0], found_point[k, 1], found_point[k, 2]])
                nearest = travel * travel
                for m in ti.static(range(slots)):
                    if taken[m] == 0 and state.mesh_triangle[p, m] >= 0:
                        moved_squared = (point - state.mesh_point[p, m]).norm_sqr()
                        if moved_squared <= nearest:
                            nearest = moved_squared
                            previous_slot[k] = m
                for m in ti.static(range(slots)):
                    if previous_slot[k] == m:
                        taken[m] = 1
        force = ti.Vector([0.0, 0.0, 0.0], dt=f64)
        torque = ti.Vector([0.0, 0.0, 0.0], dt=f64)
        worst_overlap = 0.0
        history_size = ti.static(self.history_size)
        new_history = ti.Matrix([[0.0] * history_size for _ in range(slots)], dt=f64)
        for k in ti.static(range(slots)):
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
                for m in ti.static(range(slots)):
                    if previous_slot[k] == m:
                        previous = state.mesh_history[p, m]
                contact_force, contact_torque, history = self.wall_contact(
                    state, p, normal, found_overlap[k], triangles.wall[t], previous, time_step)
                force += contact_force
                torque += contact_torque
                worst_overlap = ti.max(worst_overlap, found_overlap[k])
                for column in ti.static(range(history_size)):
                    new_history[k, column] = history[column]
        for k in ti.static(range(slots)):
            state.mesh_triangle[p, k] = found_triangle[k]
            state.mesh_point[p, k] = ti.Vector([found_point[k, 0], found_point[k, 1], found_point[k, 2]])
            state.mesh_history[p, k] = ti.Vector([new_history[k, column] for column in range(history_size)])
        return force, torque, worst_overlap
