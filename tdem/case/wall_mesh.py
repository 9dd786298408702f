"""Triangle-mesh walls on the host: loading, welding, checks, contact topology, and the NumPy
twin of the kernels' sphere–mesh contact rule.

A wall mesh becomes a :class:`WallMesh`: welded vertices, faces, unit face normals, and for each
triangle which of its three edges and three vertices it *owns* (every shared edge and vertex is
owned by exactly one triangle, the lowest-numbered one), so that a sphere touching a shared edge
or vertex gets one contact, not one per triangle. Walls are two-sided (zero-thickness plates
work); open edges are fine.

The contact rule (the kernels' ``ForceFunctions.mesh_contacts`` and :func:`mesh_contacts` here):
a sphere's contacts with a mesh are the local minima of the distance from its centre to the
surface. Every candidate triangle's closest point is one of its face, edges or vertices
(Ericson 2005, §5.1.5). A face point is a local minimum. An edge or vertex point is one only if
no triangle that contains that edge or vertex has a strictly closer point on another feature
(then the centre lies in the feature's own region, outside every adjacent face's prism); a shared
edge or vertex is reported by its owner alone. So a sphere over a convex seam, edge or vertex
gets exactly one contact, whose point moves continuously from a face to the edge to the next
face, and a sphere in an inner (concave) corner gets one per face it touches. Contacts closer
together than ``SAME_POINT_FRACTION`` of the radius (rounding ties between a face point and the
edge it borders) are one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# LIGGGHTS' fix mesh/surface "curvature" (degrees), written into exported decks: LIGGGHTS merges
# the contacts of neighbouring triangles whose normals differ by less than this. tdem's own
# contact rule needs no such tolerance (see the module docstring).
DEFAULT_CURVATURE_DEG = 5.0
# Feature of a triangle that holds the closest point to a sphere centre (as in the kernels).
FACE, EDGE_AB, EDGE_BC, EDGE_CA, VERTEX_A, VERTEX_B, VERTEX_C = range(7)
# The corners (k, m) of each feature: edges k→m, vertices k = m; the face has none.
FEATURE_CORNERS = ((-1, -1), (0, 1), (1, 2), (2, 0), (0, 0), (1, 1), (2, 2))
# Two contact points of one sphere closer than this fraction of its radius are one contact: a
# face point and the edge point it borders can tie in rounding (their distances differ by the
# square of their separation), so the tolerance is far above rounding and far below any real
# pair of contacts (an inner corner's points lie about a radius apart).
SAME_POINT_FRACTION = 1e-6


class MeshError(ValueError):
    """A mesh that cannot be used as a wall; the message says why."""


@dataclass(frozen=True)
class WallMesh:
    name: str
    material: str
    vertices: np.ndarray  # (V, 3) m
    faces: np.ndarray  # (F, 3) vertex indices
    normals: np.ndarray  # (F, 3) unit face normals (right-hand winding)
    owns_edge: np.ndarray  # (F, 3) bool: edge k = (v[k], v[k+1 mod 3])
    owns_vertex: np.ndarray  # (F, 3) bool
    open_edges: int  # edges with one triangle only (plates, open boxes)
    curvature_deg: float = DEFAULT_CURVATURE_DEG  # LIGGGHTS export only, degrees
    conducting: bool = False  # image-charge attraction of charged spheres (cohesion = "electrostatic")

    @property
    def n_faces(self) -> int:
        return len(self.faces)


def check_triangles(name: str, vertices: np.ndarray, faces: np.ndarray):
    """Raise :class:`MeshError` for an empty mesh or degenerate faces (the rule of
    ``geometry.mesh_checks``, which the builders follow too)."""
    from tdem.geometry.mesh_checks import degenerate_faces  # loads trimesh: not at start-up

    if len(faces) == 0:
        raise MeshError(f"mesh {name!r} has no triangles")
    degenerate = degenerate_faces(vertices, faces)
    if degenerate.size:
        raise MeshError(f"mesh {name!r} has {degenerate.size} degenerate (zero-area) triangles, "
                        f"e.g. triangle {degenerate[0]} with corners {vertices[faces[degenerate[0]]].tolist()}")


def wall_mesh(name: str, material: str, vertices, faces,
              weld_tolerance: float | None = None,
              curvature_deg: float = DEFAULT_CURVATURE_DEG, conducting: bool = False) -> WallMesh:
    """Weld (vertices closer than ``weld_tolerance`` m are one; default
    ``geometry.mesh_checks.WELD_TOLERANCE_M``), check and build the contact topology of one wall
    mesh."""
    from tdem.geometry.mesh_checks import WELD_TOLERANCE_M, weld  # loads trimesh: not at start-up

    finite = np.all(np.isfinite(np.asarray(vertices, dtype=np.float64)), axis=1)
    if not np.all(finite):
        raise MeshError(f"mesh {name!r}: vertex {int(np.argmin(finite))} has a non-finite coordinate "
                        f"({int((~finite).sum())} such vertices)")
    vertices, faces = weld(vertices, faces, WELD_TOLERANCE_M if weld_tolerance is None else weld_tolerance)
    check_triangles(name, vertices, faces)
    corners = vertices[faces]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = cross / np.linalg.norm(cross, axis=1, keepdims=True)
    owns_edge = np.zeros(faces.shape, dtype=bool)
    edge_owner = {}
    edge_users = {}
    for face, (a, b, c) in enumerate(faces.tolist()):
        for k, edge in enumerate(((a, b), (b, c), (c, a))):
            key = (min(edge), max(edge))
            edge_users[key] = edge_users.get(key, 0) + 1
            if key not in edge_owner:
                edge_owner[key] = face
                owns_edge[face, k] = True
    owns_vertex = np.zeros(faces.shape, dtype=bool)
    vertex_owner = np.full(len(vertices), -1)
    for face, corner_ids in enumerate(faces.tolist()):
        for k, vertex in enumerate(corner_ids):
            if vertex_owner[vertex] < 0:
                vertex_owner[vertex] = face
                owns_vertex[face, k] = True
    open_edges = sum(1 for users in edge_users.values() if users == 1)
    return WallMesh(name, material, vertices, faces.astype(np.int32), normals, owns_edge, owns_vertex,
                    open_edges, curvature_deg, conducting)


def rotation_matrix(rotate_deg) -> np.ndarray:
    """Rotation by angles (degrees) about x, then y, then z (fixed axes)."""
    rx, ry, rz = (math.radians(angle) for angle in rotate_deg)
    about_x = np.array([[1, 0, 0], [0, math.cos(rx), -math.sin(rx)], [0, math.sin(rx), math.cos(rx)]])
    about_y = np.array([[math.cos(ry), 0, math.sin(ry)], [0, 1, 0], [-math.sin(ry), 0, math.cos(ry)]])
    about_z = np.array([[math.cos(rz), -math.sin(rz), 0], [math.sin(rz), math.cos(rz), 0], [0, 0, 1]])
    return about_z @ about_y @ about_x


def read_mesh_file(path: Path):
    """(vertices, faces) of an STL, OBJ or PLY file, read with trimesh."""
    import trimesh

    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except ModuleNotFoundError as error:  # a reader's optional package: say which to install
        raise MeshError(f"cannot read mesh file {path}: trimesh needs the Python package {error.name!r} for it "
                        f"(pip install {error.name})") from None
    except Exception as error:  # trimesh raises many kinds; report the file and the reason
        raise MeshError(f"cannot read mesh file {path}: not an STL, OBJ or PLY mesh that trimesh can read "
                        f"({type(error).__name__}: {error})") from None
    if not hasattr(loaded, "faces") or len(loaded.faces) == 0:
        raise MeshError(f"mesh file {path} holds no triangles")
    return np.asarray(loaded.vertices, dtype=np.float64), np.asarray(loaded.faces, dtype=np.int64)


def transformed(vertices, scale=1.0, rotate_deg=(0.0, 0.0, 0.0), translate=(0.0, 0.0, 0.0)):
    """Scale, then rotate (degrees about x, y, z), then translate (m)."""
    return (np.asarray(vertices) * scale) @ rotation_matrix(rotate_deg).T + np.asarray(translate)


def closest_points_on_triangles(points, a, b, c):
    """Closest point of triangle (a, b, c) to ``points`` and the feature holding it (FACE,
    EDGE_*, VERTEX_*), broadcast over the leading axes of all four (..., 3) arrays (Ericson,
    *Real-Time Collision Detection*, 2005, §5.1.5; the same tests in the same order as the
    kernels' ``closest_point_on_triangle``). Returns (closest (..., 3), feature (...))."""
    points, a, b, c = (np.asarray(x, dtype=np.float64) for x in (points, a, b, c))
    ab, ac = b - a, c - a
    ap, bp, cp = points - a, points - b, points - c
    dot = lambda x, y: np.sum(x * y, axis=-1)  # noqa: E731
    d1, d2 = dot(ab, ap), dot(ac, ap)
    d3, d4 = dot(ab, bp), dot(ac, bp)
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    shape = np.broadcast_shapes(points.shape, a.shape, b.shape, c.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        total = va + vb + vc
        face = a + ab * (vb / total)[..., None] + ac * (vc / total)[..., None]
        regions = [
            ((d1 <= 0) & (d2 <= 0), a, VERTEX_A),
            ((d3 >= 0) & (d4 <= d3), b, VERTEX_B),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * (d1 / (d1 - d3))[..., None], EDGE_AB),
            ((d6 >= 0) & (d5 <= d6), c, VERTEX_C),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * (d2 / (d2 - d6))[..., None], EDGE_CA),
            ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
             b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[..., None], EDGE_BC)]
    closest = np.broadcast_to(face, shape).copy()
    feature = np.full(shape[:-1], FACE, dtype=np.int64)
    decided = np.zeros(shape[:-1], dtype=bool)
    for condition, point, name in regions:
        use = np.broadcast_to(condition, decided.shape) & ~decided
        closest[use] = np.broadcast_to(point, shape)[use]
        feature[use] = name
        decided |= use
    return closest, feature


@dataclass(frozen=True)
class MeshContacts:
    """Sphere–mesh contacts of :func:`mesh_contacts`, one row each."""

    particle: np.ndarray  # (K,) particle index
    triangle: np.ndarray  # (K,) triangle index
    point: np.ndarray  # (K, 3) contact point on the surface, m
    distance: np.ndarray  # (K,) centre to contact point, m


def mesh_contacts(position, reach, vertices, faces) -> MeshContacts:
    """The contacts of spheres (centres ``position`` (N, 3), m) with one mesh, out to ``reach``
    (N,) m from each centre (a radius, or a radius widened by a tolerance): the local minima of
    the distance to the surface (the module docstring's rule, the kernels' rule)."""
    from scipy.spatial import cKDTree

    position = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    reach = np.broadcast_to(np.asarray(reach, dtype=np.float64), (len(position),))
    empty = MeshContacts(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0))
    faces = np.asarray(faces, dtype=np.int64)
    if not len(position) or not len(faces):
        return empty
    corners = np.asarray(vertices, dtype=np.float64)[faces]
    centroid = corners.mean(axis=1)
    extent = np.linalg.norm(corners - centroid[:, None, :], axis=2).max(axis=1)
    tree = cKDTree(position)
    hits = tree.query_ball_point(centroid, extent + float(reach.max()))
    triangle = np.repeat(np.arange(len(faces)), [len(near) for near in hits])
    if not len(triangle):
        return empty
    particle = np.concatenate([np.asarray(near, dtype=np.int64) for near in hits if near])
    point, feature = closest_points_on_triangles(position[particle], *np.moveaxis(corners[triangle], 1, 0))
    distance = np.linalg.norm(position[particle] - point, axis=1)
    near = distance <= reach[particle]
    particle, triangle, point, feature, distance = (x[near] for x in (particle, triangle, point, feature, distance))
    order = np.lexsort((triangle, particle))
    particle, triangle, point, feature, distance = (x[order] for x in (particle, triangle, point, feature, distance))
    keep = _local_minima(particle, faces[triangle], feature, distance)
    particle, triangle, point, distance = particle[keep], triangle[keep], point[keep], distance[keep]
    keep = np.ones(len(particle), dtype=bool)  # same-point ties: the first (closest) of each
    for start, end in _runs(particle):
        tolerance = SAME_POINT_FRACTION * reach[particle[start]]
        by_distance = start + np.argsort(distance[start:end], kind="stable")
        for k, row in enumerate(by_distance):
            if any(keep[other] and np.linalg.norm(point[row] - point[other]) <= tolerance
                   for other in by_distance[:k]):
                keep[row] = False
    return MeshContacts(particle[keep], triangle[keep], point[keep], distance[keep])


def _runs(sorted_keys):
    """(start, end) of each run of equal values in a sorted array (none for an empty one)."""
    if not len(sorted_keys):
        return iter(())
    edges = np.flatnonzero(np.diff(sorted_keys)) + 1
    bounds = np.concatenate([[0], edges, [len(sorted_keys)]])
    return zip(bounds[:-1], bounds[1:])


def _feature_key(corner_ids, feature):
    """The feature as sorted vertex ids: (i, j) an edge, (i, i) a vertex, (−1, −1) the face."""
    k, m = FEATURE_CORNERS[feature]
    if k < 0:
        return (-1, -1)
    i, j = int(corner_ids[k]), int(corner_ids[m])
    return (min(i, j), max(i, j))


def _local_minima(particle, corner_ids, feature, distance) -> np.ndarray:
    """Which rows (sorted by particle) are local minima of the distance: faces always; an edge
    or vertex once per particle (its first reporter, as the kernels' owner), unless a row of the
    same particle whose triangle contains it has a strictly closer point on another feature."""
    keep = feature == FACE
    for start, end in _runs(particle):
        keys = [_feature_key(corner_ids[row], feature[row]) for row in range(start, end)]
        seen = set()
        for offset, key in enumerate(keys):
            row = start + offset
            if key[0] < 0 or key in seen:
                continue
            seen.add(key)
            dominated = any(
                other_key != key and distance[start + other] < distance[row]
                and key[0] in corner_ids[start + other] and key[1] in corner_ids[start + other]
                for other, other_key in enumerate(keys))
            keep[row] = not dominated
    return keep
