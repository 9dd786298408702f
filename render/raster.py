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
cut by it show their flat cut face, walls and edges there are not drawn. In a periodic scene the
faces of the periodic box cut the spheres too (walls and edges are not cut by them), so that no
sphere sticks out of the box: what a sphere loses there its periodic image on the far side shows
(:func:`tdem.render.frames.drawn_spheres` adds the images).

The kernels and the constants they are compiled with are :mod:`tdem.render.raster_kernels`'.
"""
import time
from dataclasses import dataclass

import numpy as np

from tdem.backend.runtime import ensure_taichi

from .raster_kernels import (EMPTY_KEY, MAX_WALL_OPACITY, STYLE_AMBIENT, STYLE_AO_RADIUS, STYLE_AO_STRENGTH,
                             STYLE_BACKGROUND, STYLE_CAP_SHADE, STYLE_COUNT, STYLE_DIFFUSE, STYLE_EDGE_ALPHA,
                             STYLE_EDGE_COLOUR, STYLE_EDGE_HALF_WIDTH, STYLE_EDGE_HIDDEN_ALPHA, STYLE_FOG_FAR,
                             STYLE_FOG_NEAR, STYLE_FOG_STRENGTH, STYLE_LIGHT, STYLE_SHININESS, STYLE_SPECULAR,
                             STYLE_WALL_AMBIENT, _composite, _shade_spheres, _splat_spheres, _tile_lists)
from .sphere_cuts import CLIP_BOX_AXES, CLIP_BOX_HIGH, CLIP_BOX_LOW, CLIP_COUNT, CLIP_NORMAL, CLIP_POINT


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


def clip_parameters(point=None, normal=None, periodic=None) -> np.ndarray:
    """The clip vector: keep the side of the plane through ``point`` that ``normal`` points to
    (no clip plane when ``normal`` is None) and, with ``periodic`` (a
    :class:`tdem.io.packing.PeriodicBox`), cut the spheres at the box's faces along its
    periodic axes (the box from ``lo`` to ``hi``, m)."""
    params = np.zeros(CLIP_COUNT, dtype=np.float64)
    if normal is not None:
        normal = np.asarray(normal, dtype=np.float64)
        params[CLIP_POINT:CLIP_POINT + 3] = point
        params[CLIP_NORMAL:CLIP_NORMAL + 3] = normal / np.linalg.norm(normal)
    if periodic is not None:
        params[CLIP_BOX_LOW:CLIP_BOX_LOW + 3] = periodic.lo
        params[CLIP_BOX_HIGH:CLIP_BOX_HIGH + 3] = periodic.hi
        params[CLIP_BOX_AXES + np.asarray(periodic.axes, dtype=np.int64)] = 1.0
    return params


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
