"""CPU rasterizer of spheres and translucent triangle meshes, on Taichi kernels.

Three kernels make a frame, each compiled once per process whatever the image size or the
scene (every buffer is a NumPy array handed to the kernel as an external array):

1. :func:`_splat_spheres` — one thread per sphere: the exact bounding box of its projected
   outline, one ray per pixel in it, the exact ray–sphere depth, and an atomic minimum on a
   64-bit key (depth bits << 32 | sphere index) per pixel: a z-buffer of sphere impostors with
   exact depth, independent of thread order (so the same input gives the same image).
2. :func:`_shade_spheres` — one thread per pixel: the winning sphere's exact normal, Lambert +
   ambient + a specular highlight, screen-space ambient occlusion read from the key buffer, and
   fog with depth; also the signed distance (px) of the pixel centre to the sphere's outline.
3. :func:`_composite` — one thread per pixel: anti-aliased sphere edges (analytic coverage from
   the outline distances of the pixel's own and neighbouring spheres), then the wall triangles of
   the pixel's 16 × 16 tile as a translucent layer in front of the spheres (order-independent
   weighted blending, so particles behind walls stay visible), then the walls' feature edges as
   anti-aliased lines (fainter where particles hide them), into an 8-bit RGB image.

A clip plane (the ``section`` view) removes everything on the negative side of a plane: spheres
cut by it show their flat cut face, walls and edges there are not drawn.
"""


import math
import time
from dataclasses import dataclass

import numpy as np

from tdem.backend.runtime import ensure_taichi
from tdem.backend.taichi_api import ti

from . import camera as cam_layout

#: Pixels per side of the tiles into which wall triangles and edges are binned.
TILE_PX = 16
#: Bits of the key buffer: the f32 depth's bits in the upper 32, the sphere index in the lower 32.
KEY_INDEX_MASK = 0xFFFFFFFF
#: The key of a pixel no sphere covers: depth +inf (0x7F800000 as f32 bits), index all ones.
F32_INF_BITS = 0x7F800000
EMPTY_KEY = (F32_INF_BITS << 32) | KEY_INDEX_MASK
#: Depth of an empty pixel in the depth buffer (m): larger than any scene.
FAR_DEPTH_M = 1.0e30

# Offsets in the style vector (:meth:`ShadingStyle.kernel_parameters`).
STYLE_LIGHT = 0            # 3: unit vector towards the key light (world)
STYLE_AMBIENT = 3          # ambient fraction of the base colour
STYLE_DIFFUSE = 4          # Lambert fraction of the base colour
STYLE_SPECULAR = 5         # specular highlight intensity (0-1 added to each channel)
STYLE_SHININESS = 6        # Phong exponent of the highlight
STYLE_FOG_NEAR = 7         # view depth (m) where fog starts
STYLE_FOG_FAR = 8          # view depth (m) where fog reaches STYLE_FOG_STRENGTH
STYLE_FOG_STRENGTH = 9     # fraction of the fog colour at STYLE_FOG_FAR
STYLE_BACKGROUND = 10      # 3: background and fog colour, linear 0-1
STYLE_AO_RADIUS = 13       # m: screen-space AO sampling radius in the scene
STYLE_AO_STRENGTH = 14     # darkening of a fully occluded pixel (0-1)
STYLE_CAP_SHADE = 15       # factor on the base colour of a sphere's cut face
STYLE_WALL_AMBIENT = 16    # ambient fraction of the wall colour
STYLE_EDGE_HALF_WIDTH = 17 # px: half the width of a wall edge line
STYLE_EDGE_ALPHA = 18      # opacity of a visible wall edge
STYLE_EDGE_HIDDEN_ALPHA = 19  # opacity of a wall edge behind particles
STYLE_EDGE_COLOUR = 20     # 3
STYLE_COUNT = 23

# Offsets in the clip vector.
CLIP_POINT = 0             # 3: a point of the plane, m
CLIP_NORMAL = 3            # 3: unit normal towards the kept side; zero vector = no clipping
CLIP_COUNT = 6

#: Opacity of a wall layer is capped below 1 so that log(1 - opacity) stays finite.
MAX_WALL_OPACITY = 0.999
#: Wall hits remembered per pixel to count a seam between two triangles once.
RECENT_HITS = 4
#: Relative tolerance of the ray-triangle inside test and of "the same depth" at a seam.
SEAM_TOLERANCE = 1e-7
#: AO sample offsets on the unit circle (8 directions, alternating full and half radius).
AO_SAMPLES = 8
#: A sample nearer the eye than the pixel by this range of depths (in AO radii) occludes it: less is
#: the same surface, more a distant object in front; the occlusion fades out linearly to the far end.
AO_NEAREST_OCCLUDER = 0.05
AO_FARTHEST_OCCLUDER = 4.0


@dataclass(frozen=True)
class ShadingStyle:
    """How a frame is lit and shaded. Colours linear RGB in [0, 1]; depths in m."""

    light_direction: tuple = (0.0, 0.0, 1.0)
    ambient: float = 0.35
    diffuse: float = 0.65
    specular: float = 0.18
    shininess: float = 40.0
    fog_near_m: float = 0.0
    fog_far_m: float = 1.0
    fog_strength: float = 0.35
    background: tuple = (1.0, 1.0, 1.0)
    ao_radius_m: float = 0.005
    ao_strength: float = 0.45
    cap_shade: float = 0.8
    wall_ambient: float = 0.6
    edge_half_width_px: float = 0.8
    edge_alpha: float = 0.85
    edge_hidden_alpha: float = 0.25
    edge_colour: tuple = (0.12, 0.14, 0.18)

    def kernel_parameters(self) -> np.ndarray:
        params = np.zeros(STYLE_COUNT, dtype=np.float64)
        light = np.asarray(self.light_direction, dtype=np.float64)
        params[STYLE_LIGHT:STYLE_LIGHT + 3] = light / np.linalg.norm(light)
        params[STYLE_AMBIENT] = self.ambient
        params[STYLE_DIFFUSE] = self.diffuse
        params[STYLE_SPECULAR] = self.specular
        params[STYLE_SHININESS] = self.shininess
        params[STYLE_FOG_NEAR] = self.fog_near_m
        params[STYLE_FOG_FAR] = max(self.fog_far_m, self.fog_near_m + 1e-9)
        params[STYLE_FOG_STRENGTH] = self.fog_strength
        params[STYLE_BACKGROUND:STYLE_BACKGROUND + 3] = self.background
        params[STYLE_AO_RADIUS] = self.ao_radius_m
        params[STYLE_AO_STRENGTH] = self.ao_strength
        params[STYLE_CAP_SHADE] = self.cap_shade
        params[STYLE_WALL_AMBIENT] = self.wall_ambient
        params[STYLE_EDGE_HALF_WIDTH] = self.edge_half_width_px
        params[STYLE_EDGE_ALPHA] = self.edge_alpha
        params[STYLE_EDGE_HIDDEN_ALPHA] = self.edge_hidden_alpha
        params[STYLE_EDGE_COLOUR:STYLE_EDGE_COLOUR + 3] = self.edge_colour
        return params


def clip_parameters(point=None, normal=None) -> np.ndarray:
    """The clip vector: keep the side of the plane through ``point`` that ``normal`` points to;
    no clipping when ``normal`` is None."""
    params = np.zeros(CLIP_COUNT, dtype=np.float64)
    if normal is not None:
        normal = np.asarray(normal, dtype=np.float64)
        params[CLIP_POINT:CLIP_POINT + 3] = point
        params[CLIP_NORMAL:CLIP_NORMAL + 3] = normal / np.linalg.norm(normal)
    return params


# ---------------------------------------------------------------------------------------------
# Taichi functions shared by the kernels
# ---------------------------------------------------------------------------------------------
@ti.func
def _vec3(array: ti.template(), offset: ti.template()):
    return ti.Vector([array[offset], array[offset + 1], array[offset + 2]])


@ti.func
def _pixel_ray(cam: ti.template(), column: float, row: float):
    """Origin and unit direction of the ray through pixel point (column, row)."""
    x = column - 0.5 * cam[cam_layout.PARAM_WIDTH]
    y = 0.5 * cam[cam_layout.PARAM_HEIGHT] - row
    eye = _vec3(cam, cam_layout.PARAM_EYE)
    right = _vec3(cam, cam_layout.PARAM_RIGHT)
    up = _vec3(cam, cam_layout.PARAM_UP)
    forward = _vec3(cam, cam_layout.PARAM_FORWARD)
    origin = eye
    direction = forward * cam[cam_layout.PARAM_FOCAL_PX] + right * x + up * y
    if cam[cam_layout.PARAM_IS_ORTHO] > 0.5:
        origin = eye + (right * x + up * y) * cam[cam_layout.PARAM_PIXEL_M]
        direction = forward
    return origin, direction.normalized()


@ti.func
def _px_per_m(cam: ti.template(), view_depth: float) -> float:
    """Pixels per metre in the image at view depth ``view_depth`` (m)."""
    scale = 1.0 / cam[cam_layout.PARAM_PIXEL_M]
    if cam[cam_layout.PARAM_IS_ORTHO] < 0.5:
        scale = cam[cam_layout.PARAM_FOCAL_PX] / ti.max(view_depth, 1e-12)
    return scale


@ti.func
def _ray_sphere(origin, direction, centre, radius: float, clip: ti.template()):
    """First visible hit of a ray on a sphere cut by the clip plane.

    Returns (t, kind): t the distance along the ray (m), kind 0 = miss, 1 = sphere surface,
    2 = the flat cut face (the ray enters the kept side inside the sphere)."""
    clip_point = _vec3(clip, CLIP_POINT)
    clip_normal = _vec3(clip, CLIP_NORMAL)
    to_origin = origin - centre
    along = to_origin.dot(direction)
    miss_sq = to_origin.dot(to_origin) - along * along
    t = -1.0
    kind = 0
    if miss_sq < radius * radius:
        half_chord = ti.sqrt(radius * radius - miss_sq)
        t_enter = -along - half_chord
        t_exit = -along + half_chord
        if (origin + t_enter * direction - clip_point).dot(clip_normal) >= 0.0:
            t = t_enter
            kind = 1
        else:
            approach = direction.dot(clip_normal)
            if approach > 0.0:
                t_plane = (clip_point - origin).dot(clip_normal) / approach
                if t_plane > t_enter and t_plane <= t_exit:
                    t = t_plane
                    kind = 2
    if t <= 0.0:
        kind = 0
    return t, kind


@ti.func
def _outline_margin_m(origin, direction, centre, radius: float, clip: ti.template()) -> float:
    """Signed distance (m, positive inside) from a ray to the visible outline of a sphere cut by
    the clip plane: the larger of the silhouette margin (where the silhouette point nearest the
    ray lies on the kept side) and the margin of the cut face's disc."""
    clip_point = _vec3(clip, CLIP_POINT)
    clip_normal = _vec3(clip, CLIP_NORMAL)
    to_centre = centre - origin
    along = to_centre.dot(direction)
    perpendicular = to_centre - along * direction        # from the ray's closest point to the centre
    miss = perpendicular.norm()
    margin = -1.0e30
    silhouette_point = centre
    if miss > 0.0:
        silhouette_point = centre - perpendicular / miss * radius
    if (silhouette_point - clip_point).dot(clip_normal) >= 0.0:
        margin = radius - miss
    height = (centre - clip_point).dot(clip_normal)    # signed distance of the centre to the plane
    approach = direction.dot(clip_normal)
    if clip_normal.norm() > 0.5 and ti.abs(height) < radius and approach > 0.0:
        t_plane = (clip_point - origin).dot(clip_normal) / approach
        on_plane = origin + t_plane * direction
        disc_centre = centre - height * clip_normal
        disc_radius = ti.sqrt(radius * radius - height * height)
        # in-plane distance, times the plane's foreshortening, approximates the image distance
        margin = ti.max(margin, (disc_radius - (on_plane - disc_centre).norm()) * approach)
    return margin


@ti.func
def _key_depth(key) -> float:
    return ti.bit_cast(ti.cast(key >> 32, ti.i32), ti.f32)


# ---------------------------------------------------------------------------------------------
# Kernels
# ---------------------------------------------------------------------------------------------
@ti.kernel
def _splat_spheres(cam: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   centres: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   radii: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   clip: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   order: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   keys: ti.types.ndarray(dtype=ti.i64, ndim=2)):
    """Spheres in the sequence ``order`` (nearest first makes most hidden pixels cheap)."""
    width = keys.shape[1]
    height = keys.shape[0]
    eye = _vec3(cam, cam_layout.PARAM_EYE)
    right = _vec3(cam, cam_layout.PARAM_RIGHT)
    up = _vec3(cam, cam_layout.PARAM_UP)
    forward = _vec3(cam, cam_layout.PARAM_FORWARD)
    clip_point = _vec3(clip, CLIP_POINT)
    clip_normal = _vec3(clip, CLIP_NORMAL)
    is_ortho = cam[cam_layout.PARAM_IS_ORTHO] > 0.5
    focal = cam[cam_layout.PARAM_FOCAL_PX]
    pixel_m = cam[cam_layout.PARAM_PIXEL_M]
    for k in range(order.shape[0]):
        i = order[k]
        centre = ti.Vector([centres[i, 0], centres[i, 1], centres[i, 2]])
        radius = radii[i]
        offset = centre - eye
        vx = offset.dot(right)
        vy = offset.dot(up)
        vz = offset.dot(forward)
        visible = (centre - clip_point).dot(clip_normal) >= -radius and radius > 0.0
        x_lo = 0.0
        x_hi = 0.0
        y_lo = 0.0
        y_hi = 0.0
        if is_ortho:
            visible = visible and vz + radius > 0.0
            x_lo = (vx - radius) / pixel_m
            x_hi = (vx + radius) / pixel_m
            y_lo = (vy - radius) / pixel_m
            y_hi = (vy + radius) / pixel_m
        else:
            # whole sphere in front of the eye; the outline's extent in x (y) is set by the
            # planes through the eye's up (right) axis tangent to the sphere
            visible = visible and vz > radius
            if visible:
                angle_x = ti.atan2(vx, vz)
                spread_x = ti.asin(ti.min(radius / ti.sqrt(vx * vx + vz * vz), 1.0))
                angle_y = ti.atan2(vy, vz)
                spread_y = ti.asin(ti.min(radius / ti.sqrt(vy * vy + vz * vz), 1.0))
                x_lo = focal * ti.tan(angle_x - spread_x)
                x_hi = focal * ti.tan(angle_x + spread_x)
                y_lo = focal * ti.tan(angle_y - spread_y)
                y_hi = focal * ti.tan(angle_y + spread_y)
        if visible:
            column_lo = ti.max(0, ti.cast(ti.floor(0.5 * width + x_lo), ti.i32))
            column_hi = ti.min(width - 1, ti.cast(ti.floor(0.5 * width + x_hi), ti.i32))
            row_lo = ti.max(0, ti.cast(ti.floor(0.5 * height - y_hi), ti.i32))
            row_hi = ti.min(height - 1, ti.cast(ti.floor(0.5 * height - y_lo), ti.i32))
            # no ray can meet the sphere nearer than this: a pixel already holding a nearer
            # sphere is skipped without a ray (the spheres come nearest first)
            nearest = vz - radius
            if not is_ortho:
                nearest = offset.norm() - radius
            nearest_bits = ti.cast(ti.bit_cast(ti.cast(ti.max(nearest, 0.0), ti.f32), ti.i32), ti.i64) << 32
            for row in range(row_lo, row_hi + 1):
                for column in range(column_lo, column_hi + 1):
                    if keys[row, column] > nearest_bits:
                        origin, direction = _pixel_ray(cam, column + 0.5, row + 0.5)
                        t, kind = _ray_sphere(origin, direction, centre, radius, clip)
                        if kind > 0:
                            depth_bits = ti.cast(ti.bit_cast(ti.cast(t, ti.f32), ti.i32), ti.i64)
                            key = (depth_bits << 32) | ti.cast(i, ti.i64)
                            if key < keys[row, column]:
                                ti.atomic_min(keys[row, column], key)


@ti.kernel
def _shade_spheres(cam: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   style: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   clip: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   centres: ti.types.ndarray(dtype=ti.f64, ndim=2),
                   radii: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   colours: ti.types.ndarray(dtype=ti.f32, ndim=2),
                   keys: ti.types.ndarray(dtype=ti.i64, ndim=2),
                   rgb: ti.types.ndarray(dtype=ti.f32, ndim=3),
                   depth: ti.types.ndarray(dtype=ti.f32, ndim=2),
                   margin_px: ti.types.ndarray(dtype=ti.f32, ndim=2)):
    width = keys.shape[1]
    height = keys.shape[0]
    light = _vec3(style, STYLE_LIGHT)
    forward = _vec3(cam, cam_layout.PARAM_FORWARD)
    clip_normal = _vec3(clip, CLIP_NORMAL)
    background = _vec3(style, STYLE_BACKGROUND)
    fog_near = style[STYLE_FOG_NEAR]
    fog_far = style[STYLE_FOG_FAR]
    ao_radius = style[STYLE_AO_RADIUS]
    for row, column in keys:
        key = keys[row, column]
        depth[row, column] = ti.cast(FAR_DEPTH_M, ti.f32)
        margin_px[row, column] = ti.cast(-1.0e30, ti.f32)
        for channel in ti.static(range(3)):
            rgb[row, column, channel] = ti.cast(background[channel], ti.f32)
        if key != ti.i64(EMPTY_KEY):
            index = ti.cast(key & ti.i64(KEY_INDEX_MASK), ti.i32)
            centre = ti.Vector([centres[index, 0], centres[index, 1], centres[index, 2]])
            radius = radii[index]
            origin, direction = _pixel_ray(cam, column + 0.5, row + 0.5)
            t, kind = _ray_sphere(origin, direction, centre, radius, clip)
            hit = origin + t * direction
            normal = (hit - centre) / radius
            base = ti.Vector([colours[index, 0], colours[index, 1], colours[index, 2]], dt=ti.f64)
            if kind == 2:
                normal = -clip_normal
                base *= style[STYLE_CAP_SHADE]
            view_depth = t * direction.dot(forward)
            scale = _px_per_m(cam, view_depth)
            # screen-space ambient occlusion: neighbours nearer than this pixel by less than a
            # few AO radii darken it
            sample_px = ao_radius * scale
            occlusion = 0.0
            for sample in ti.static(range(AO_SAMPLES)):
                angle = 2.0 * math.pi * sample / AO_SAMPLES
                reach = sample_px * (1.0 if sample % 2 == 0 else 0.5)
                sample_row = ti.min(ti.max(row + ti.cast(ti.round(reach * ti.sin(angle)), ti.i32), 0), height - 1)
                sample_column = ti.min(ti.max(column + ti.cast(ti.round(reach * ti.cos(angle)), ti.i32), 0), width - 1)
                sample_t = ti.cast(_key_depth(keys[sample_row, sample_column]), ti.f64)
                closer = t - sample_t
                if closer > AO_NEAREST_OCCLUDER * ao_radius and closer < AO_FARTHEST_OCCLUDER * ao_radius:
                    occlusion += 1.0 - closer / (AO_FARTHEST_OCCLUDER * ao_radius)
            ambient_occlusion = 1.0 - style[STYLE_AO_STRENGTH] * occlusion / AO_SAMPLES
            lambert = ti.max(normal.dot(light), 0.0)
            reflected = 2.0 * normal.dot(light) * normal - light
            highlight = style[STYLE_SPECULAR] * ti.pow(ti.max(reflected.dot(-direction), 0.0), style[STYLE_SHININESS])
            shaded = base * (style[STYLE_AMBIENT] * ambient_occlusion + style[STYLE_DIFFUSE] * lambert) + highlight
            fog = style[STYLE_FOG_STRENGTH] * ti.min(ti.max((view_depth - fog_near) / (fog_far - fog_near), 0.0), 1.0)
            shaded = shaded * (1.0 - fog) + background * fog
            for channel in ti.static(range(3)):
                rgb[row, column, channel] = ti.cast(ti.min(shaded[channel], 1.0), ti.f32)
            depth[row, column] = ti.cast(view_depth, ti.f32)
            margin_px[row, column] = ti.cast(_outline_margin_m(origin, direction, centre, radius, clip) * scale, ti.f32)


@ti.kernel
def _composite(cam: ti.types.ndarray(dtype=ti.f64, ndim=1),
               style: ti.types.ndarray(dtype=ti.f64, ndim=1),
               clip: ti.types.ndarray(dtype=ti.f64, ndim=1),
               centres: ti.types.ndarray(dtype=ti.f64, ndim=2),
               radii: ti.types.ndarray(dtype=ti.f64, ndim=1),
               keys: ti.types.ndarray(dtype=ti.i64, ndim=2),
               rgb: ti.types.ndarray(dtype=ti.f32, ndim=3),
               depth: ti.types.ndarray(dtype=ti.f32, ndim=2),
               margin_px: ti.types.ndarray(dtype=ti.f32, ndim=2),
               triangles: ti.types.ndarray(dtype=ti.f64, ndim=2),
               triangle_colours: ti.types.ndarray(dtype=ti.f32, ndim=2),
               tile_triangle_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
               tile_triangles: ti.types.ndarray(dtype=ti.i32, ndim=1),
               edges: ti.types.ndarray(dtype=ti.f64, ndim=2),
               tile_edge_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
               tile_edges: ti.types.ndarray(dtype=ti.i32, ndim=1),
               image: ti.types.ndarray(dtype=ti.u8, ndim=3)):
    """``triangles`` (T, 12): linear forms of the image point per triangle
    (:meth:`Rasterizer._triangle_forms`); ``triangle_colours`` (T, 5): shaded RGB, opacity and
    log(1 - opacity);
    ``edges`` (E, 6): end points in pixels and view depths (column0, row0, depth0, column1, row1,
    depth1); tile lists in CSR layout over tiles of TILE_PX pixels, row-major."""
    width = keys.shape[1]
    height = keys.shape[0]
    tiles_per_row = (width + TILE_PX - 1) // TILE_PX
    forward = _vec3(cam, cam_layout.PARAM_FORWARD)
    clip_point = _vec3(clip, CLIP_POINT)
    clip_normal = _vec3(clip, CLIP_NORMAL)
    edge_colour = _vec3(style, STYLE_EDGE_COLOUR)
    for row, column in keys:
        key = keys[row, column]
        own = ti.Vector([rgb[row, column, 0], rgb[row, column, 1], rgb[row, column, 2]], dt=ti.f64)
        own_depth = ti.cast(depth[row, column], ti.f64)
        colour = own
        origin, direction = _pixel_ray(cam, column + 0.5, row + 0.5)
        # --- anti-aliased sphere outlines -------------------------------------------------
        # a pixel whose centre lies inside its sphere within half a pixel of the outline is
        # partly covered by what lies behind (the farthest different neighbour); a pixel near
        # the outline of a nearer neighbouring sphere is partly covered by it.
        behind = own
        behind_depth = own_depth
        front = own
        front_coverage = 0.0
        for neighbour in ti.static(range(4)):
            d_row = ti.static((-1, 1, 0, 0)[neighbour])
            d_column = ti.static((0, 0, -1, 1)[neighbour])
            n_row = ti.min(ti.max(row + d_row, 0), height - 1)
            n_column = ti.min(ti.max(column + d_column, 0), width - 1)
            n_key = keys[n_row, n_column]
            if (n_key & ti.i64(KEY_INDEX_MASK)) != (key & ti.i64(KEY_INDEX_MASK)):
                n_depth = ti.cast(depth[n_row, n_column], ti.f64)
                n_colour = ti.Vector([rgb[n_row, n_column, 0], rgb[n_row, n_column, 1], rgb[n_row, n_column, 2]], dt=ti.f64)
                if n_depth > behind_depth:          # the farthest neighbour behind this pixel
                    behind = n_colour
                    behind_depth = n_depth
                if n_depth < own_depth and n_key != ti.i64(EMPTY_KEY):
                    index = ti.cast(n_key & ti.i64(KEY_INDEX_MASK), ti.i32)
                    centre = ti.Vector([centres[index, 0], centres[index, 1], centres[index, 2]])
                    outside_px = -_outline_margin_m(origin, direction, centre, radii[index], clip) * _px_per_m(cam, n_depth)
                    coverage = ti.min(ti.max(0.5 - outside_px, 0.0), 1.0)
                    if coverage > front_coverage:
                        front_coverage = coverage
                        front = n_colour
        if key != ti.i64(EMPTY_KEY):
            own_coverage = ti.min(ti.max(0.5 + ti.cast(margin_px[row, column], ti.f64), 0.5), 1.0)
            colour = own * own_coverage + behind * (1.0 - own_coverage)
        colour = colour * (1.0 - front_coverage) + front * front_coverage
        # --- translucent walls in front of the spheres --------------------------------------
        tile = (row // TILE_PX) * tiles_per_row + column // TILE_PX
        weighted = ti.Vector([0.0, 0.0, 0.0])
        weight = 0.0
        log_transmittance = 0.0
        # depths of the last few wall hits of this pixel: the two triangles of a seam both
        # report it (the inside test is widened by SEAM_TOLERANCE so no ray slips between
        # them), and a repeated depth is counted once
        recent = ti.Vector([-1.0] * RECENT_HITS)
        n_hits = 0
        image_x = column + 0.5 - 0.5 * width
        image_y = 0.5 * height - (row + 0.5)
        clipping = clip_normal.norm() > 0.5
        for slot in range(tile_triangle_start[tile], tile_triangle_start[tile + 1]):
            tri = tile_triangles[slot]
            # ray-triangle intersection with the per-triangle linear forms of the image point
            # (see Rasterizer._triangle_forms): det, det*u, det*v and det*depth
            det = triangles[tri, 0] * image_x + triangles[tri, 1] * image_y + triangles[tri, 2]
            if ti.abs(det) > 1e-300:
                inverse = 1.0 / det
                u = (triangles[tri, 3] * image_x + triangles[tri, 4] * image_y + triangles[tri, 5]) * inverse
                v = (triangles[tri, 6] * image_x + triangles[tri, 7] * image_y + triangles[tri, 8]) * inverse
                view_depth = (triangles[tri, 9] * image_x + triangles[tri, 10] * image_y + triangles[tri, 11]) * inverse
                if (u >= -SEAM_TOLERANCE and v >= -SEAM_TOLERANCE and u + v <= 1.0 + SEAM_TOLERANCE
                        and view_depth > 0.0 and view_depth < own_depth):
                    repeated = False
                    for k in ti.static(range(RECENT_HITS)):
                        if ti.abs(recent[k] - view_depth) <= SEAM_TOLERANCE * view_depth:
                            repeated = True
                    if clipping:
                        hit = origin + direction * (view_depth / direction.dot(forward))
                        if (hit - clip_point).dot(clip_normal) < 0.0:
                            repeated = True
                    if not repeated:
                        for k in ti.static(range(RECENT_HITS)):
                            if n_hits % RECENT_HITS == k:
                                recent[k] = view_depth
                        n_hits += 1
                        alpha = ti.cast(triangle_colours[tri, 3], ti.f64)
                        tint = ti.Vector([triangle_colours[tri, 0], triangle_colours[tri, 1], triangle_colours[tri, 2]], dt=ti.f64)
                        weighted += alpha * tint
                        weight += alpha
                        log_transmittance += ti.cast(triangle_colours[tri, 4], ti.f64)
        if weight > 0.0:
            transmittance = ti.exp(log_transmittance)
            colour = colour * transmittance + weighted / weight * (1.0 - transmittance)
        # --- wall edges as anti-aliased lines ------------------------------------------------
        edge_coverage = 0.0
        for slot in range(tile_edge_start[tile], tile_edge_start[tile + 1]):
            edge = tile_edges[slot]
            start = ti.Vector([edges[edge, 0], edges[edge, 1]])
            segment = ti.Vector([edges[edge, 3], edges[edge, 4]]) - start
            point = ti.Vector([column + 0.5, row + 0.5])
            length_sq = segment.dot(segment)
            u = 0.0
            if length_sq > 0.0:
                u = ti.min(ti.max((point - start).dot(segment) / length_sq, 0.0), 1.0)
            distance = (point - start - u * segment).norm()
            coverage = ti.min(ti.max(style[STYLE_EDGE_HALF_WIDTH] + 0.5 - distance, 0.0), 1.0)
            if coverage > 0.0:
                # perspective-correct depth along the segment (1/z is linear on the screen)
                inverse_depth = (1.0 - u) / edges[edge, 2] + u / edges[edge, 5]
                if cam[cam_layout.PARAM_IS_ORTHO] > 0.5:
                    inverse_depth = 1.0 / ((1.0 - u) * edges[edge, 2] + u * edges[edge, 5])
                edge_depth = 1.0 / inverse_depth
                hit = origin + direction * (edge_depth / direction.dot(forward))
                if (hit - clip_point).dot(clip_normal) >= 0.0:
                    alpha = style[STYLE_EDGE_ALPHA]
                    if edge_depth > own_depth * (1.0 + 1e-4):
                        alpha = style[STYLE_EDGE_HIDDEN_ALPHA]
                    edge_coverage = ti.max(edge_coverage, coverage * alpha)
        colour = colour * (1.0 - edge_coverage) + edge_colour * edge_coverage
        for channel in ti.static(range(3)):
            image[row, column, channel] = ti.cast(ti.min(ti.max(colour[channel], 0.0), 1.0) * 255.0 + 0.5, ti.u8)


# ---------------------------------------------------------------------------------------------
# Host side
# ---------------------------------------------------------------------------------------------
def _tile_lists(lo_column, hi_column, lo_row, hi_row, width: int, height: int, segments=None,
                reach_px: float = 0.0):
    """CSR lists of the items whose pixel bounding boxes [lo, hi] overlap each tile; with
    ``segments`` (items, 4: column0, row0, column1, row1) only the tiles that the segment passes
    within ``reach_px`` of."""
    tiles_x = (width + TILE_PX - 1) // TILE_PX
    tiles_y = (height + TILE_PX - 1) // TILE_PX
    n_tiles = tiles_x * tiles_y
    tx0 = np.clip(np.floor(lo_column / TILE_PX), 0, tiles_x - 1).astype(np.int64)
    tx1 = np.clip(np.floor(hi_column / TILE_PX), 0, tiles_x - 1).astype(np.int64)
    ty0 = np.clip(np.floor(lo_row / TILE_PX), 0, tiles_y - 1).astype(np.int64)
    ty1 = np.clip(np.floor(hi_row / TILE_PX), 0, tiles_y - 1).astype(np.int64)
    on_screen = (hi_column >= 0) & (lo_column < width) & (hi_row >= 0) & (lo_row < height)
    tile_ids, item_ids = [], []
    for item in np.flatnonzero(on_screen):
        ys = np.arange(ty0[item], ty1[item] + 1)
        xs = np.arange(tx0[item], tx1[item] + 1)
        tiles = (ys[:, None] * tiles_x + xs[None, :]).ravel()
        if segments is not None:
            centres = np.stack([(tiles % tiles_x + 0.5) * TILE_PX, (tiles // tiles_x + 0.5) * TILE_PX], axis=1)
            start, end = segments[item, 0:2], segments[item, 2:4]
            along = end - start
            fraction = np.clip((centres - start) @ along / max(float(along @ along), 1e-300), 0.0, 1.0)
            distance = np.linalg.norm(centres - start - fraction[:, None] * along, axis=1)
            tiles = tiles[distance <= reach_px + TILE_PX * math.sqrt(0.5)]
        tile_ids.append(tiles)
        item_ids.append(np.full(len(tiles), item, dtype=np.int64))
    if tile_ids:
        tile_ids = np.concatenate(tile_ids)
        item_ids = np.concatenate(item_ids)
        order = np.argsort(tile_ids * (len(lo_column) + 1) + item_ids, kind="stable")
        tile_ids, item_ids = tile_ids[order], item_ids[order]
    else:
        tile_ids = np.zeros(0, dtype=np.int64)
        item_ids = np.zeros(0, dtype=np.int64)
    start = np.zeros(n_tiles + 1, dtype=np.int32)
    np.cumsum(np.bincount(tile_ids, minlength=n_tiles), out=start[1:])
    items = item_ids.astype(np.int32)
    if len(items) == 0:
        items = np.zeros(1, dtype=np.int32)      # kernels need a non-empty array
    return start, items


@dataclass
class WallLayer:
    """Wall triangles and feature edges to draw over the spheres.

    ``triangles`` (T, 3, 3) in m; ``colours`` (T, 4) RGB + opacity in [0, 1]; ``edges`` (E, 2, 3)
    end points in m."""

    triangles: np.ndarray
    colours: np.ndarray
    edges: np.ndarray

    @classmethod
    def empty(cls) -> "WallLayer":
        return cls(np.zeros((0, 3, 3)), np.zeros((0, 4), dtype=np.float32), np.zeros((0, 2, 3)))


#: Perspective: the near plane (m in front of the eye) to which wall edges are clipped.
NEAR_PLANE_M = 1.0e-4


class Rasterizer:
    """Renders spheres and walls into an (H, W, 3) uint8 image; keeps its buffers between frames
    of one size. Call :func:`tdem.backend.runtime.ensure_taichi` before the first frame (done here)."""

    def __init__(self, width: int, height: int):
        ensure_taichi()
        self.width = int(width)
        self.height = int(height)
        shape = (self.height, self.width)
        self.keys = np.empty(shape, dtype=np.int64)
        self.rgb = np.empty(shape + (3,), dtype=np.float32)
        self.depth = np.empty(shape, dtype=np.float32)
        self.margin_px = np.empty(shape, dtype=np.float32)
        self.image = np.empty(shape + (3,), dtype=np.uint8)
        #: Seconds spent in each phase of the last frame (splat, shade, walls and composite).
        self.last_timings: dict = {}

    # walls ----------------------------------------------------------------------------------
    @staticmethod
    def _triangle_forms(camera, triangles: np.ndarray) -> np.ndarray:
        """Per triangle (T, 3, 3 corners in m) the coefficients (T, 12) of four linear forms
        c0 x + c1 y + c2 of the image point (x, y) (px from the image centre, y up): the ray's
        Moller-Trumbore determinant D, D·u, D·v (barycentric u, v) and D·z (z the view depth
        of the hit), so a pixel's hit costs four forms and one division.

        Perspective, ray direction d = x R + y U + f F from the eye E, s = E − A:
        D = d·(AC × AB), D·u = d·(AC × s), D·v = d·(s × AB), D·z = f AC·(s × AB).
        Orthographic, ray F from E + p (x R + y U) (p m per px), s = s0 + p (x R + y U):
        D = F·(AC × AB), D·u = s·(F × AC), D·v = s·(AB × F), D·z = s·(AB × AC)."""
        a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
        ab, ac = b - a, c - a
        s0 = np.asarray(camera.eye, dtype=np.float64) - a
        right, up, forward = camera.right, camera.up, camera.forward
        forms = np.zeros((len(triangles), 12))

        def along_ray(w):          # d·w as (x, y, 1) coefficients, perspective
            return np.stack([w @ right, w @ up, camera.focal_px * (w @ forward)], axis=1)

        def along_origin(w):       # s·w as (x, y, 1) coefficients, orthographic
            pixel = camera.pixel_m
            return np.stack([pixel * (w @ right), pixel * (w @ up), np.einsum("ij,ij->i", s0, w)], axis=1)

        if camera.is_orthographic:
            forms[:, 2] = np.cross(ac, ab) @ forward
            forms[:, 3:6] = along_origin(np.cross(forward, ac))
            forms[:, 6:9] = along_origin(np.cross(ab, forward))
            forms[:, 9:12] = along_origin(np.cross(ab, ac))
        else:
            forms[:, 0:3] = along_ray(np.cross(ac, ab))
            forms[:, 3:6] = along_ray(np.cross(ac, s0))
            forms[:, 6:9] = along_ray(np.cross(s0, ab))
            forms[:, 11] = camera.focal_px * np.einsum("ij,ij->i", ac, np.cross(s0, ab))
        return forms

    @staticmethod
    def _shaded_wall_colours(triangles: np.ndarray, colours: np.ndarray, style: ShadingStyle) -> np.ndarray:
        """(T, 5): RGB lit two-sided (ambient + Lambert on |n·L|), opacity, log(1 − opacity)."""
        light = np.asarray(style.light_direction, dtype=np.float64)
        light = light / np.linalg.norm(light)
        normal = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        shade = style.wall_ambient + (1.0 - style.wall_ambient) * np.abs(normal @ light)
        result = np.zeros((len(triangles), 5), dtype=np.float32)
        result[:, 0:3] = colours[:, 0:3] * shade[:, None]
        alpha = np.clip(colours[:, 3], 0.0, MAX_WALL_OPACITY)
        result[:, 3] = alpha
        result[:, 4] = np.log1p(-alpha)
        return result

    def _bin_triangles(self, camera, triangles: np.ndarray):
        if len(triangles) == 0:
            return _tile_lists(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), self.width, self.height)
        flat = triangles.reshape(-1, 3)
        view = camera.view_coordinates(flat).reshape(-1, 3, 3)
        if camera.is_orthographic:
            pixels = camera.project(flat).reshape(-1, 3, 2)
            behind = np.zeros(len(triangles), dtype=bool)
        else:
            behind = (view[:, :, 2] <= NEAR_PLANE_M).any(axis=1)
            safe = flat.copy()
            pixels = np.zeros((len(flat), 2))
            in_front = view.reshape(-1, 3)[:, 2] > NEAR_PLANE_M
            pixels[in_front] = camera.project(safe[in_front])
            pixels = pixels.reshape(-1, 3, 2)
        lo = pixels.min(axis=1) - 1.0
        hi = pixels.max(axis=1) + 1.0
        # a triangle reaching behind the eye: every tile (the per-pixel ray test is exact)
        lo[behind] = 0.0
        hi[behind] = (self.width, self.height)
        return _tile_lists(lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1], self.width, self.height)

    def _edge_pixels(self, camera, edges: np.ndarray) -> np.ndarray:
        """Edges (E, 2, 3) in m → (E', 6) pixel end points with view depths, clipped to the near
        plane (perspective)."""
        if len(edges) == 0:
            return np.zeros((0, 6))
        view = camera.view_coordinates(edges.reshape(-1, 3)).reshape(-1, 2, 3)
        starts, ends = edges[:, 0].copy(), edges[:, 1].copy()
        if not camera.is_orthographic:
            z0, z1 = view[:, 0, 2], view[:, 1, 2]
            keep = (z0 > NEAR_PLANE_M) | (z1 > NEAR_PLANE_M)
            fraction = np.clip((NEAR_PLANE_M - z0) / np.where(z1 != z0, z1 - z0, 1.0), 0.0, 1.0)
            move_start = z0 <= NEAR_PLANE_M
            move_end = z1 <= NEAR_PLANE_M
            clipped = starts + (ends - starts) * fraction[:, None]
            starts = np.where(move_start[:, None], clipped, starts)
            ends = np.where(move_end[:, None], clipped, ends)
            starts, ends = starts[keep], ends[keep]
        result = np.zeros((len(starts), 6))
        result[:, 0:2] = camera.project(starts)
        result[:, 3:5] = camera.project(ends)
        result[:, 2] = np.maximum(camera.view_coordinates(starts)[:, 2], NEAR_PLANE_M)
        result[:, 5] = np.maximum(camera.view_coordinates(ends)[:, 2], NEAR_PLANE_M)
        return result

    # frame ----------------------------------------------------------------------------------
    def render(self, camera, centres, radii, colours, walls: WallLayer | None = None,
               style: ShadingStyle = ShadingStyle(), clip: np.ndarray | None = None) -> np.ndarray:
        """One frame: spheres at ``centres`` (N, 3) m with ``radii`` (N,) m and ``colours``
        (N, 3) linear RGB in [0, 1], then ``walls``. Returns the image buffer (H, W, 3) uint8
        (overwritten by the next call: copy it to keep it)."""
        if (camera.width, camera.height) != (self.width, self.height):
            raise ValueError(f"camera is {camera.width}x{camera.height}, rasterizer {self.width}x{self.height}")
        walls = walls if walls is not None else WallLayer.empty()
        cam = camera.kernel_parameters()
        style_params = style.kernel_parameters()
        clip = clip_parameters() if clip is None else np.asarray(clip, dtype=np.float64)
        centres = np.ascontiguousarray(centres, dtype=np.float64).reshape(-1, 3)
        radii = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
        colours = np.ascontiguousarray(colours, dtype=np.float32).reshape(-1, 3)
        if not len(centres) == len(radii) == len(colours):
            raise ValueError("centres, radii and colours must have one row per sphere")
        if len(centres) == 0:                       # kernels need non-empty arrays
            centres, radii, colours = np.zeros((1, 3)), np.zeros(1), np.zeros((1, 3), dtype=np.float32)
        tic = time.perf_counter()
        self.keys.fill(EMPTY_KEY)
        nearest = (centres - camera.eye) @ camera.forward - radii if camera.is_orthographic else \
            np.linalg.norm(centres - np.asarray(camera.eye), axis=1) - radii
        order = np.argsort(nearest, kind="stable").astype(np.int32)
        _splat_spheres(cam, centres, radii, clip, order, self.keys)
        splat_done = time.perf_counter()
        _shade_spheres(cam, style_params, clip, centres, radii, colours, self.keys, self.rgb,
                       self.depth, self.margin_px)
        shade_done = time.perf_counter()

        corners = np.asarray(walls.triangles, dtype=np.float64).reshape(-1, 3, 3)
        triangles = np.ascontiguousarray(self._triangle_forms(camera, corners))
        triangle_colours = self._shaded_wall_colours(
            corners, np.asarray(walls.colours, dtype=np.float32).reshape(-1, 4), style)
        tri_start, tri_items = self._bin_triangles(camera, corners)
        edges = self._edge_pixels(camera, np.asarray(walls.edges, dtype=np.float64).reshape(-1, 2, 3))
        pad = style.edge_half_width_px + 1.0
        edge_start, edge_items = _tile_lists(
            np.minimum(edges[:, 0], edges[:, 3]) - pad, np.maximum(edges[:, 0], edges[:, 3]) + pad,
            np.minimum(edges[:, 1], edges[:, 4]) - pad, np.maximum(edges[:, 1], edges[:, 4]) + pad,
            self.width, self.height, segments=edges[:, [0, 1, 3, 4]], reach_px=pad)
        if len(triangles) == 0:
            triangles = np.zeros((1, 12))
            triangle_colours = np.zeros((1, 5), dtype=np.float32)
        if len(edges) == 0:
            edges = np.ones((1, 6))
        _composite(cam, style_params, clip, centres, radii, self.keys, self.rgb, self.depth,
                   self.margin_px, triangles, triangle_colours, tri_start, tri_items,
                   np.ascontiguousarray(edges), edge_start, edge_items, self.image)
        self.last_timings = {"splat_s": splat_done - tic, "shade_s": shade_done - splat_done,
                             "walls_and_composite_s": time.perf_counter() - shade_done}
        return self.image
