"""View presets: where the camera stands for ``iso``, ``side``, ``top``, ``ramp`` and
``section``, framed on the scene's bounds (walls and particles). Lengths in m, angles in rad.

- ``iso``: the whole scene in perspective from the front right, above.
- ``side``: the whole scene from the side (looking along +y), orthographic.
- ``container``: the container alone from the side, as the thesis' Figure 32 (the ramp above
  it cropped); the container is the wall named ``*container*``, else the particles' bounds.
- ``top``: the whole scene from above, orthographic (x to the right, y up).
- ``ramp``: from above the ramp's upper end looking down the ramp (the wall ``*ramp_floor*``,
  its steepest descent), in perspective; ``iso`` when the scene has no ramp.
- ``section``: the ``container`` view with the near half cut away by the plane y = the
  container's centre: the spheres cut by it show their cut faces, the inside of the bed is seen.

Every view but ``container``, ``section`` and ``ramp`` (which say what they show) holds every
wall and particle with a margin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tdem.render.scene import scene_bounds

from .camera import ORTHOGRAPHIC, PERSPECTIVE, Camera

VIEW_NAMES = ("iso", "side", "container", "top", "ramp", "section")
#: The views that show one part of the scene (their names say which).
PART_VIEWS = ("container", "section", "ramp")

#: Free border around the framed bounds, as a fraction of their size.
FRAME_MARGIN = 0.06
#: Vertical angle of view of the perspective presets (rad).
ISO_FOV_RAD = math.radians(30.0)
RAMP_FOV_RAD = math.radians(50.0)
#: Direction from the scene's centre to the eye of ``iso`` (x, y, z; normalised): front right,
#: above, so that a chute descending toward +x runs from left to right.
ISO_DIRECTION = (0.55, -1.0, 0.62)
#: ``ramp``: the eye above the ramp's upper edge, as fractions of the ramp's length: behind the
#: edge (up the slope) and above the floor.
RAMP_EYE_BACK = 0.25
RAMP_EYE_ABOVE = 0.85
#: ``ramp``: the point looked at, as a fraction of the ramp's length past its upper edge.
RAMP_TARGET_ALONG = 0.62
#: Orthographic eyes stand this many scene sizes away from the framed box (m/m), so every
#: object lies in front of them.
ORTHO_STANDOFF = 2.0


@dataclass(frozen=True)
class ViewSetup:
    """A camera plus the clip plane of the view (``clip_point``/``clip_normal`` None when the
    view cuts nothing) and the depth (m) at which the scale bar holds."""

    name: str
    camera: Camera
    clip_point: tuple | None = None
    clip_normal: tuple | None = None
    scale_depth_m: float = 1.0


def _find_wall(walls, fragment: str):
    matches = [wall for wall in walls if fragment in wall.name.lower() and len(wall.vertices)]
    return matches[0] if matches else None


def _box_corners(lo, hi) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def _fit_perspective(direction, lo, hi, fov_rad: float, width: int, height: int, up=(0.0, 0.0, 1.0)) -> Camera:
    """A perspective camera looking along -``direction`` that shows the whole box [lo, hi]
    with a margin: the eye distance is the smallest that keeps every corner in the frame, and
    the target is moved so that the box's image is centred."""
    direction = np.asarray(direction, float) / np.linalg.norm(direction)
    corners = _box_corners(lo, hi)
    target = 0.5 * (np.asarray(lo, float) + np.asarray(hi, float))
    tan_v = math.tan(0.5 * fov_rad) / (1.0 + 2.0 * FRAME_MARGIN)
    tan_h = tan_v * width / height
    camera = None
    for _ in range(3):
        probe = Camera(eye=tuple(target + direction), target=tuple(target), up_hint=up, projection=PERSPECTIVE,
                       vertical_fov_rad=fov_rad, width=width, height=height)
        view = (corners - target) @ np.stack([probe.right, probe.up, -probe.forward]).T
        # corner i is inside when |x_i| <= tan_h (D - z_i): D >= |x_i| / tan_h + z_i
        distance = max(float(np.max(np.abs(view[:, 0]) / tan_h + view[:, 2])),
                       float(np.max(np.abs(view[:, 1]) / tan_v + view[:, 2])))
        camera = Camera(eye=tuple(target + direction * distance), target=tuple(target), up_hint=up,
                        projection=PERSPECTIVE, vertical_fov_rad=fov_rad, width=width, height=height)
        pixels = camera.project(corners)
        shift_px = 0.5 * (pixels.min(axis=0) + pixels.max(axis=0)) - (0.5 * width, 0.5 * height)
        if np.all(np.abs(shift_px) < 0.5):
            break
        metres_per_px = distance / camera.focal_px
        target = target + camera.right * shift_px[0] * metres_per_px - camera.up * shift_px[1] * metres_per_px
    return camera


def _fit_orthographic(forward, up, lo, hi, width: int, height: int, standoff_m: float) -> Camera:
    """An orthographic camera looking along ``forward`` that shows the box [lo, hi], its eye
    ``standoff_m`` before the box's centre."""
    forward = np.asarray(forward, float) / np.linalg.norm(forward)
    centre = 0.5 * (np.asarray(lo, float) + np.asarray(hi, float))
    size = float(np.linalg.norm(np.asarray(hi, float) - np.asarray(lo, float))) or 1.0
    probe = Camera(eye=tuple(centre - forward * size), target=tuple(centre), up_hint=up,
                   projection=ORTHOGRAPHIC, width=width, height=height)
    view = (_box_corners(lo, hi) - centre) @ np.stack([probe.right, probe.up]).T
    half_width = float(np.max(np.abs(view[:, 0])))
    half_height = float(np.max(np.abs(view[:, 1])))
    view_height = 2.0 * max(half_height, half_width * height / width) * (1.0 + 2.0 * FRAME_MARGIN)
    eye = centre - forward * standoff_m
    return Camera(eye=tuple(eye), target=tuple(centre), up_hint=up, projection=ORTHOGRAPHIC,
                  view_height_m=view_height or 1.0, width=width, height=height)


def _container_bounds(walls, particle_bounds, lo, hi):
    container = _find_wall(walls, "container")
    if container is not None:
        return np.min(container.vertices, axis=0), np.max(container.vertices, axis=0)
    if particle_bounds is not None:
        return particle_bounds
    return lo, hi


def _ramp_camera(ramp, width: int, height: int) -> Camera:
    vertices = np.asarray(ramp.vertices, float)
    faces = np.asarray(ramp.faces, np.int64)
    corners = vertices[faces]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal = normals.sum(axis=0)
    normal = normal / np.linalg.norm(normal)
    if normal[2] < 0.0:
        normal = -normal
    downhill = np.array([0.0, 0.0, -1.0]) - normal * (-normal[2])
    if np.linalg.norm(downhill) < 1e-9:        # a horizontal "ramp": look along +x
        downhill = np.array([1.0, 0.0, 0.0])
    downhill /= np.linalg.norm(downhill)
    along = vertices @ downhill
    length = float(along.max() - along.min())
    upper = vertices[along <= along.min() + 1e-6 * max(length, 1e-12)].mean(axis=0)
    eye = upper - downhill * (RAMP_EYE_BACK * length) + normal * (RAMP_EYE_ABOVE * length)
    target = upper + downhill * (RAMP_TARGET_ALONG * length)
    return Camera(eye=tuple(eye), target=tuple(target), up_hint=tuple(normal), projection=PERSPECTIVE,
                  vertical_fov_rad=RAMP_FOV_RAD, width=width, height=height)


def view_setup(name: str, walls, particle_bounds, width: int, height: int) -> ViewSetup:
    """The camera (and clip plane) of view ``name`` for a scene of ``walls``
    (:class:`~tdem.render.scene.DrawnMesh` list) and particles within ``particle_bounds``
    ((lo, hi) in m, or None)."""
    if name not in VIEW_NAMES:
        raise ValueError(f"unknown view {name!r}; known: {', '.join(VIEW_NAMES)}")
    lo, hi = scene_bounds(walls, particle_bounds)
    standoff_m = ORTHO_STANDOFF * float(np.linalg.norm(hi - lo))
    if name == "ramp":
        ramp = _find_wall(walls, "ramp_floor")
        if ramp is None:
            name = "iso"
        else:
            camera = _ramp_camera(ramp, width, height)
            depth = float(np.linalg.norm(np.subtract(camera.target, camera.eye)))
            return ViewSetup("ramp", camera, scale_depth_m=depth)
    if name == "iso":
        camera = _fit_perspective(ISO_DIRECTION, lo, hi, ISO_FOV_RAD, width, height)
        depth = float(np.linalg.norm(np.subtract(camera.target, camera.eye)))
        return ViewSetup("iso", camera, scale_depth_m=depth)
    if name == "top":
        return ViewSetup("top", _fit_orthographic((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), lo, hi, width, height, standoff_m))
    if name == "side":
        return ViewSetup("side", _fit_orthographic((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), lo, hi, width, height,
                                                   standoff_m))
    box_lo, box_hi = _container_bounds(walls, particle_bounds, lo, hi)
    camera = _fit_orthographic((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), box_lo, box_hi, width, height, standoff_m)
    if name == "container":
        return ViewSetup("container", camera)
    centre = 0.5 * (np.asarray(box_lo, float) + np.asarray(box_hi, float))
    return ViewSetup("section", camera, clip_point=tuple(centre), clip_normal=(0.0, 1.0, 0.0))
