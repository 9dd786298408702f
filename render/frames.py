"""Frames of a scene: a fixed view of the walls, one image per particle snapshot.

:class:`FrameRenderer` sets up the camera, the wall layer and the buffers once and renders
many snapshots with them (a video's frames agree in framing and colour scale);
:func:`render_snapshot` is the one-call form a simulation loop can use for
``output.frame_interval``.

In a periodic scene (a :class:`tdem.io.packing.PeriodicBox` given as ``periodic``) the faces
of the periodic box cut the spheres, and :func:`drawn_spheres` adds the periodic image of each
sphere reaching across a face (up to 2³ where it reaches across several), in its particle's
colour, so that the bed runs on through the faces and nothing sticks out of the box.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from tdem.case.periodic import periodic_images

from .camera import DEFAULT_IMAGE_SIZE
from .colors import particle_colours
from .overlay import draw_overlays
from .raster import Rasterizer, ShadingStyle, WallLayer, clip_parameters
from .scene import DrawnMesh, ParticleFrame, TypeTable, scene_bounds
from .views import view_setup

if TYPE_CHECKING:
    from tdem.case.periodic import PeriodicBox

#: Walls: a light steel blue, this opaque per layer (particles behind two layers keep ~75 %).
WALL_RGB = (0.62, 0.70, 0.82)
WALL_ALPHA = 0.13
#: Key light: from above the camera, a little to its left and towards the scene (weights of
#: the camera's up, right and backward directions plus world +z).
LIGHT_UP, LIGHT_LEFT, LIGHT_BACK, LIGHT_ZENITH = 0.6, 0.35, 0.7, 0.4
#: AO sampling radius (m) until the first frame's particles set it (no type table given).
DEFAULT_AO_RADIUS_M = 0.005
#: Image size of :func:`render_snapshot` when none is given (px).
DEFAULT_SIZE = DEFAULT_IMAGE_SIZE


def _walls_from(walls) -> list:
    """Walls as a list of :class:`DrawnMesh`, from such a list or a {name: (vertices, faces)}
    dict (the form :class:`tdem.io.run_folder.RunWriter` takes)."""
    if walls is None:
        return []
    if isinstance(walls, dict):
        return [DrawnMesh(name, np.asarray(v, float), np.asarray(f, np.int64)) for name, (v, f) in walls.items()]
    return list(walls)


def wall_layer(walls, rgb=WALL_RGB, alpha: float = WALL_ALPHA) -> WallLayer:
    """Every wall's triangles in one translucent colour, with their feature edges."""
    walls = _walls_from(walls)
    if not walls:
        return WallLayer.empty()
    triangles = np.concatenate([wall.triangles for wall in walls]) if walls else np.zeros((0, 3, 3))
    colours = np.tile(np.array([*rgb, alpha], dtype=np.float32), (len(triangles), 1))
    edges = np.concatenate([wall.feature_edges() for wall in walls])
    return WallLayer(triangles, colours, edges)


@dataclass(frozen=True)
class DrawnSpheres:
    """The spheres a frame draws: centres (M, 3) and radii (M,) in m, and ``particle`` (M,) the
    index in the frame of the particle each one shows (the particles first, then the images)."""

    centre: np.ndarray
    radius: np.ndarray
    particle: np.ndarray


def drawn_spheres(frame: ParticleFrame, periodic: PeriodicBox | None = None) -> DrawnSpheres:
    """The particles of ``frame`` as drawn: themselves, and with ``periodic`` the periodic images
    of those within their radius of a periodic face (beyond the opposite face; one per
    combination of the faces it reaches across)."""
    if periodic is None:
        return DrawnSpheres(frame.position, frame.radius, np.arange(frame.count))
    return DrawnSpheres(*periodic_images(frame.position, frame.radius, periodic))


class FrameRenderer:
    """Renders snapshots of one scene in one view at one size.

    ``walls``: :class:`DrawnMesh` list or {name: (vertices, faces)}; ``particle_bounds``: (lo,
    hi) in m of the particles over the whole run (framing); ``types``: a :class:`TypeTable`;
    ``color_by``: one of :data:`tdem.render.colors.COLOR_KEYS`; ``value_range``: fixed (low,
    high) of the colour bar; ``overlays``: legend, time stamp and scale bar; ``periodic``: the
    scene's periodic sides (a :class:`tdem.io.packing.PeriodicBox`; None: none)."""

    def __init__(self, walls, view: str = "iso", size=DEFAULT_SIZE, types: TypeTable | None = None,
                 color_by: str = "type", particle_bounds=None, value_range=None, overlays: bool = True,
                 style: ShadingStyle | None = None, title: str = "", periodic: PeriodicBox | None = None):
        width, height = (int(size[0]), int(size[1]))
        self.walls = _walls_from(walls)
        self.types = types or TypeTable()
        self.color_by = color_by
        self.value_range = value_range
        self.overlays = overlays
        self.title = title
        self.periodic = periodic
        self.view = view_setup(view, self.walls, particle_bounds, width, height)
        self.camera = self.view.camera
        self.clip = clip_parameters(self.view.clip_point, self.view.clip_normal, periodic)
        self.walls_layer = wall_layer(self.walls)
        self.rasterizer = Rasterizer(width, height)
        self._ao_radius_from_frame = style is None and not any(d > 0.0 for d in self.types.diameters)
        self.style = style or self._default_style(particle_bounds)

    def _default_style(self, particle_bounds) -> ShadingStyle:
        camera = self.camera
        lo, hi = scene_bounds(self.walls, particle_bounds)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        depth = camera.view_coordinates(corners)[:, 2]
        light = (camera.up * LIGHT_UP - camera.right * LIGHT_LEFT - camera.forward * LIGHT_BACK
                 + np.array([0.0, 0.0, LIGHT_ZENITH]))
        diameters = [low for low, _ in map(self.types.sizes, range(len(self.types.diameters))) if low > 0.0]
        ao_radius = 0.5 * min(diameters) if diameters else DEFAULT_AO_RADIUS_M
        return ShadingStyle(light_direction=tuple(light), fog_near_m=float(max(depth.min(), 0.0)),
                            fog_far_m=float(depth.max()), ao_radius_m=ao_radius)

    def metres_per_px(self) -> float:
        return self.camera.scale_m_per_px(self.view.scale_depth_m)

    def render(self, frame: ParticleFrame) -> np.ndarray:
        """The image (H, W, 3) uint8 of ``frame`` (a new array)."""
        if self._ao_radius_from_frame and frame.count:
            # no type table: the AO radius follows the particles of the first frame
            self.style = replace(self.style, ao_radius_m=float(np.median(frame.radius)))
            self._ao_radius_from_frame = False
        colours, legend = particle_colours(frame, self.color_by, self.types, self.value_range, self.periodic)
        spheres = drawn_spheres(frame, self.periodic)
        image = self.rasterizer.render(self.camera, spheres.centre, spheres.radius, colours[spheres.particle],
                                       self.walls_layer, self.style, self.clip)
        if not self.overlays:
            return image.copy()
        scale = self.metres_per_px()
        return draw_overlays(image, legend=legend, time_s=frame.time, metres_per_px=scale, title=self.title)


def render_snapshot(data, walls, view: str = "iso", size=DEFAULT_SIZE, color_by: str = "type",
                    types: TypeTable | None = None, overlays: bool = True, particle_bounds=None,
                    periodic: PeriodicBox | None = None) -> np.ndarray:
    """One frame (H, W, 3) uint8 of a snapshot dict ``data`` (``position``, ``radius``, and
    ``type``, ``velocity``, ``time`` where known: what :func:`tdem.read_snapshot` returns) with
    ``walls`` ({name: (vertices, faces)} or :class:`DrawnMesh` list). ``size`` is (width, height)
    in px. The frame shows the walls and ``particle_bounds`` ((lo, hi) in m; default: these
    particles' bounds). For the frames of a run (``output.frame_interval``) pass the simulation
    domain as ``particle_bounds`` so that every frame has the same framing, or keep one
    :class:`FrameRenderer` for the run (it also keeps its buffers). ``periodic``: the scene's
    periodic sides (:class:`FrameRenderer`)."""
    frame = ParticleFrame.from_data(data)
    renderer = FrameRenderer(walls, view=view, size=size, types=types, color_by=color_by,
                             particle_bounds=frame.bounds() if particle_bounds is None else particle_bounds,
                             overlays=overlays, periodic=periodic)
    return renderer.render(frame)
