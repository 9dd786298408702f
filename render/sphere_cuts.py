"""How the rasterizer cuts a sphere: the clip vector's layout (the view's clip plane and the
periodic box's faces), the exact ray–sphere hit up to those cuts, the shading normal of a cut
face and a sphere's outline margin along a face's trace (Taichi functions;
:mod:`tdem.render.raster_kernels` composes them into the kernels).

Spheres are cut by up to :data:`CUT_PLANES` half-spaces, all read from the clip vector: the
view's clip plane (cut 0: the ``section`` view) and the two faces of each periodic axis of the
scene's periodic box (cuts 1–6: low x, high x, low y, high y, low z, high z), so that a sphere
reaching across a periodic face is drawn up to the face and its image beyond the other face
fills the rest."""
from tdem.backend.taichi_api import ti

# Offsets in the clip vector.
CLIP_POINT = 0             # 3: a point of the view's clip plane, m
CLIP_NORMAL = 3            # 3: unit normal towards the kept side; zero vector = no clipping
CLIP_BOX_LOW = 6           # 3: the periodic box's low corner, m
CLIP_BOX_HIGH = 9          # 3: the periodic box's high corner, m
CLIP_BOX_AXES = 12         # 3: 1 where the box's two faces normal to that axis cut the spheres, else 0
CLIP_COUNT = 15

#: Half-spaces that cut the spheres: the view's clip plane and the periodic box's six faces.
CUT_PLANES = 7
#: Ray–sphere hit kinds: a miss, the sphere's surface, and the flat face where cut k cuts it
#: (kind CUT_FACE_KIND + k).
MISS_KIND = 0
SURFACE_KIND = 1
CUT_FACE_KIND = 2
#: Outline margin (m) of a sphere no periodic box face cuts: larger than any scene.
NO_CUT_MARGIN_M = 1.0e30
#: Floor of the part of a face's normal across a ray (a face seen straight on has no trace).
MIN_ACROSS = 1.0e-12


@ti.func
def _vec3(array: ti.template(), offset: ti.template()):
    return ti.Vector([array[offset], array[offset + 1], array[offset + 2]])


@ti.func
def _cut_plane(clip: ti.template(), cut: ti.template()):
    """Cut ``cut`` (static: 0 the view's clip plane, 1 + 2 axis + side a face of the periodic
    box, side 0 low, 1 high): a point of its plane (m), its unit normal towards the kept side,
    and whether it cuts at all."""
    point = ti.Vector([0.0, 0.0, 0.0])
    normal = ti.Vector([0.0, 0.0, 0.0])
    active = False
    if ti.static(cut == 0):
        point = _vec3(clip, CLIP_POINT)
        normal = _vec3(clip, CLIP_NORMAL)
        active = normal.norm() > 0.5
    else:
        axis = ti.static((cut - 1) // 2)
        if ti.static((cut - 1) % 2 == 1):                 # the high face: kept below it
            point[axis] = clip[CLIP_BOX_HIGH + axis]
            normal[axis] = -1.0
        else:                                             # the low face: kept above it
            point[axis] = clip[CLIP_BOX_LOW + axis]
            normal[axis] = 1.0
        active = clip[CLIP_BOX_AXES + axis] > 0.5
    return point, normal, active


@ti.func
def _kept_by_view_plane(point, clip: ti.template()) -> bool:
    """Whether ``point`` lies on the kept side of the view's clip plane (cut 0; True without one)."""
    plane_point, normal, active = _cut_plane(clip, 0)
    return not (active and (point - plane_point).dot(normal) < 0.0)


@ti.func
def _box_cut_margin_m(point, direction, clip: ti.template(), skipped: ti.template()) -> float:
    """Signed distance (m, positive inside) across the image from the ray through ``point`` to
    the nearest trace of a periodic box face (cuts 1–6 but cut ``skipped``, static): each face's
    height of ``point`` over it over the part of its normal across the ray; NO_CUT_MARGIN_M
    when no face cuts."""
    margin = NO_CUT_MARGIN_M
    for cut in ti.static(range(1, CUT_PLANES)):
        if ti.static(cut != skipped):
            plane_point, normal, active = _cut_plane(clip, cut)
            if active:
                across = (normal - normal.dot(direction) * direction).norm()
                margin = ti.min(margin, (point - plane_point).dot(normal) / ti.max(across, MIN_ACROSS))
    return margin


@ti.func
def _ray_sphere(origin, direction, centre, radius: float, clip: ti.template()):
    """First visible hit of a ray on a sphere cut by the cuts of ``clip``.

    Returns (t, kind): t the distance along the ray (m), kind MISS_KIND, SURFACE_KIND, or
    CUT_FACE_KIND + k for the flat face of cut k (the ray enters the kept side inside the
    sphere). The ray's stretch inside the sphere is shortened by each cut's half-space."""
    to_origin = origin - centre
    along = to_origin.dot(direction)
    miss_sq = to_origin.dot(to_origin) - along * along
    t = -1.0
    kind = MISS_KIND
    if miss_sq < radius * radius:
        half_chord = ti.sqrt(radius * radius - miss_sq)
        t_first = -along - half_chord
        t_last = -along + half_chord
        kind = SURFACE_KIND
        for cut in ti.static(range(CUT_PLANES)):
            plane_point, normal, active = _cut_plane(clip, cut)
            if active:
                approach = direction.dot(normal)
                if approach != 0.0:
                    t_plane = (plane_point - origin).dot(normal) / approach
                    if approach > 0.0 and t_plane > t_first:     # enters the kept side inside the sphere
                        t_first = t_plane
                        kind = CUT_FACE_KIND + cut
                    if approach < 0.0:                           # leaves the kept side
                        t_last = ti.min(t_last, t_plane)
                elif (origin - plane_point).dot(normal) < 0.0:   # runs along the cut, on its far side
                    t_last = -1.0e30
        if t_first <= t_last:
            t = t_first
        else:
            kind = MISS_KIND
    if t <= 0.0:
        kind = MISS_KIND
    return t, kind


@ti.func
def _cut_face_normal(kind: int, clip: ti.template()):
    """The outward normal of the flat face of hit ``kind`` (>= CUT_FACE_KIND): against its cut's
    kept side."""
    face_normal = ti.Vector([0.0, 0.0, 0.0])
    for cut in ti.static(range(CUT_PLANES)):
        if kind == CUT_FACE_KIND + cut:
            _, normal, _ = _cut_plane(clip, cut)
            face_normal = -normal
    return face_normal


@ti.func
def _outline_margin_m(origin, direction, centre, radius: float, clip: ti.template()) -> float:
    """Signed distance (m, positive inside) from a ray to the visible outline of a sphere cut by
    the cuts of ``clip``: the larger of the margin of its surface (the silhouette margin where
    the silhouette point nearest the ray lies on the kept side of the view's clip plane, less
    where a periodic box face's trace is nearer: taken at the ray's entry into the sphere, or at
    that silhouette point for a ray that misses it) and the margins of the cut faces' discs that
    face the ray (each where the ray meets the disc's plane on the kept side of the view's clip
    plane, less where another box face's trace is nearer)."""
    to_centre = centre - origin
    along = to_centre.dot(direction)
    perpendicular = to_centre - along * direction        # from the ray's closest point to the centre
    miss = perpendicular.norm()
    margin = -1.0e30
    silhouette_point = centre
    if miss > 0.0:
        silhouette_point = centre - perpendicular / miss * radius
    if _kept_by_view_plane(silhouette_point, clip):
        surface_point = silhouette_point
        if miss < radius:
            surface_point = origin + (along - ti.sqrt(radius * radius - miss * miss)) * direction
        margin = ti.min(radius - miss, _box_cut_margin_m(surface_point, direction, clip, -1))
    for cut in ti.static(range(CUT_PLANES)):
        plane_point, normal, active = _cut_plane(clip, cut)
        height = (centre - plane_point).dot(normal)    # signed distance of the centre to the plane
        approach = direction.dot(normal)
        if active and ti.abs(height) < radius and approach > 0.0:
            t_plane = (plane_point - origin).dot(normal) / approach
            on_plane = origin + t_plane * direction
            if ti.static(cut == 0) or _kept_by_view_plane(on_plane, clip):
                disc_centre = centre - height * normal
                disc_radius = ti.sqrt(radius * radius - height * height)
                # in-plane distance, times the plane's foreshortening, approximates the image distance
                disc_margin = (disc_radius - (on_plane - disc_centre).norm()) * approach
                margin = ti.max(margin, ti.min(disc_margin, _box_cut_margin_m(on_plane, direction, clip, cut)))
    return margin
