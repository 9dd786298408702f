"""The rasterizer's Taichi kernels and the constants they are compiled with (:mod:`tdem.render.raster`
drives them): :func:`_splat_spheres`, :func:`_shade_spheres`, :func:`_composite` and the
tiles' triangle lists :func:`_tile_lists`, with their ``ti.func`` helpers (the pixel's ray, the
pixel scale); how a sphere is cut (the view's clip plane, the periodic box's faces) is
:mod:`tdem.render.sphere_cuts`'. Walls and their edges are cut by the view's clip plane only."""
import math

import numpy as np

from tdem.backend.taichi_api import ti

from . import camera as cam_layout
from .sphere_cuts import (CLIP_NORMAL, CLIP_POINT, CUT_FACE_KIND, CUT_PLANES, MISS_KIND, _cut_face_normal, _cut_plane,
                          _outline_margin_m, _ray_sphere, _vec3)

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

# Taichi functions shared by the kernels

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
def _key_depth(key) -> float:
    return ti.bit_cast(ti.cast(key >> 32, ti.i32), ti.f32)


# Kernels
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
        visible = radius > 0.0
        for cut in ti.static(range(CUT_PLANES)):      # not wholly on the far side of a cut
            plane_point, normal, active = _cut_plane(clip, cut)
            if active and (centre - plane_point).dot(normal) < -radius:
                visible = False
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
                        if kind != MISS_KIND:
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
            if kind >= CUT_FACE_KIND:
                normal = _cut_face_normal(kind, clip)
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


# Host side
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
