"""The walls a particle can touch: infinite planes and the triangles of meshes, as arrays.

The Taichi functions take the fields' named tuple (``PlaneArrays``, ``TriangleArrays``, an
engine's), so the kernels that use them serve any number of walls and triangles up to the
engine's capacity. The closest
point on a triangle here is the kernels'; :mod:`tdem.case.wall_mesh` holds its NumPy twin and the rule
that turns closest points into contacts.
"""

from collections import namedtuple

import numpy as np

from tdem.backend.taichi_api import ti
from tdem.case.wall_mesh import EDGE_AB, EDGE_BC, EDGE_CA, FACE, FEATURE_CORNERS, VERTEX_A, VERTEX_B, VERTEX_C
from tdem.engine.views import new_field, write_rows

f64 = ti.f64

PlaneArrays = namedtuple("PlaneArrays", "point normal")
TriangleArrays = namedtuple("TriangleArrays", "corner_a corner_b corner_c normal vertex_id owned wall")


def plane_fields(capacity: int) -> PlaneArrays:
    return PlaneArrays(new_field(f64, capacity, 3), new_field(f64, capacity, 3))


def triangle_fields(capacity: int) -> TriangleArrays:
    return TriangleArrays(new_field(f64, capacity, 3), new_field(f64, capacity, 3), new_field(f64, capacity, 3),
                          new_field(f64, capacity, 3), new_field(ti.i32, capacity, 3), new_field(ti.i32, capacity),
                          new_field(ti.i32, capacity))


class PlaneWalls:
    """Primitive infinite planes: a point (m) and a unit normal pointing to the particles' side,
    written into an engine's plane fields."""

    def __init__(self, points: np.ndarray, normals: np.ndarray):
        self.n = len(points)
        self.points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        self.normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)

    def write(self, planes: PlaneArrays):
        write_rows(planes.point, self.points)
        write_rows(planes.normal, self.normals)


@ti.func
def signed_distance(planes: ti.template(), wall, position):
    """Distance of ``position`` from plane ``wall`` along its normal, m."""
    return (position - planes.point[wall]).dot(planes.normal[wall])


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


class TriangleWalls:
    """All mesh-wall triangles of a scene: corners (m), unit normals, vertex ids (global over the
    scene's meshes, for adjacency), ownership of edges and vertices (bit k: edge k = AB, BC, CA;
    bit 3 + k: vertex k) and the wall each belongs to (index into the wall pair table); NumPy,
    written into an engine's triangle fields."""

    def __init__(self, meshes, first_wall_index: int):
        self.n = sum(mesh.n_faces for mesh in meshes)
        corners = np.zeros((1, 3, 3))
        normals = np.zeros((1, 3))
        vertex_ids = np.zeros((1, 3), dtype=np.int32)
        owned = np.zeros(1, dtype=np.int32)
        wall = np.zeros(1, dtype=np.int32)
        if self.n:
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
            normals, vertex_ids = np.concatenate(normals), np.concatenate(vertex_ids)
            owned, wall = np.concatenate(owned), np.concatenate(wall)
            self.corners = corners  # (T, 3, 3) for binning on the host
        self.values = (corners[:, 0], corners[:, 1], corners[:, 2], normals, vertex_ids, owned, wall)

    def write(self, triangles: TriangleArrays):
        """Into an engine's triangle fields."""
        if self.n:
            for field, values in zip(triangles, self.values):
                write_rows(field, values)


@ti.func
def closest_on(triangles: ti.template(), t, position):
    """Closest point of triangle t to ``position`` and its feature."""
    return closest_point_on_triangle(position, triangles.corner_a[t], triangles.corner_b[t], triangles.corner_c[t])


@ti.func
def owns(triangles: ti.template(), t, feature):
    """Whether triangle t owns the feature (faces are always its own)."""
    result = True
    if feature != FACE:
        result = (triangles.owned[t] >> (feature - 1)) & 1 == 1
    return result


@ti.func
def feature_vertices(triangles: ti.template(), t, feature):
    """The feature's vertex ids, smaller first: an edge (i, j), a vertex (i, i), the face (−1, −1)."""
    ids = triangles.vertex_id[t]
    first, second = -1, -1
    for candidate in ti.static(range(EDGE_AB, len(FEATURE_CORNERS))):  # tdem.case.wall_mesh's table
        if feature == candidate:
            first, second = ids[FEATURE_CORNERS[candidate][0]], ids[FEATURE_CORNERS[candidate][1]]
    return ti.min(first, second), ti.max(first, second)


@ti.func
def contains(triangles: ti.template(), t, first, second):
    """Whether triangle t has the vertices ``first`` and ``second`` (an edge, or a vertex when
    they are equal)."""
    ids = triangles.vertex_id[t]
    has_first = ids[0] == first or ids[1] == first or ids[2] == first
    has_second = ids[0] == second or ids[1] == second or ids[2] == second
    return has_first and has_second

