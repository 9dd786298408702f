"""Pinhole (perspective) and orthographic cameras: where a point of the scene lands in the image.

Conventions, shared by the NumPy code here and the Taichi kernels of :mod:`tdem.render.raster`:
pixel (column, row) = (0, 0) is the top-left pixel and its centre is at (0.5, 0.5); the image x
axis runs right, the image y axis runs down. The camera looks along ``forward`` from ``eye``;
``right`` and ``up`` span the image plane. Lengths in m, angles in rad, image sizes in pixels.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PERSPECTIVE = "perspective"
ORTHOGRAPHIC = "orthographic"

#: Layout of :meth:`Camera.kernel_parameters` (one float64 vector handed to the kernels).
PARAM_EYE = 0            # 3 values, m
PARAM_RIGHT = 3          # 3 values, unit vector
PARAM_UP = 6             # 3 values, unit vector
PARAM_FORWARD = 9        # 3 values, unit vector
PARAM_FOCAL_PX = 12      # perspective: focal length in pixels
PARAM_PIXEL_M = 13       # orthographic: size of one pixel in the image plane, m
PARAM_IS_ORTHO = 14      # 1.0 orthographic, 0.0 perspective
PARAM_WIDTH = 15         # image width, pixels
PARAM_HEIGHT = 16        # image height, pixels
PARAM_COUNT = 17

#: Image size (width, height) in px when none is given.
DEFAULT_IMAGE_SIZE = (1920, 1080)
#: Smallest image side accepted from the command line, px.
MIN_IMAGE_SIDE_PX = 16


def parse_size(text: str) -> tuple[int, int]:
    """``"1920x1080"`` → (1920, 1080) (width, height in px)."""
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"size must be WIDTHxHEIGHT in pixels, e.g. 1920x1080, got {text!r}") from None
    if width < MIN_IMAGE_SIDE_PX or height < MIN_IMAGE_SIDE_PX:
        raise ValueError(f"size must be at least {MIN_IMAGE_SIDE_PX}x{MIN_IMAGE_SIDE_PX} pixels, got {text!r}")
    return width, height


def _unit(vector) -> np.ndarray:
    vector = np.asarray(vector, dtype=np.float64)
    norm = np.linalg.norm(vector)
    if not norm > 0.0:
        raise ValueError("camera direction vectors must be non-zero")
    return vector / norm


@dataclass(frozen=True)
class Camera:
    """A camera at ``eye`` (m) looking at ``target`` (m).

    ``projection`` is ``"perspective"`` (then ``vertical_fov_rad`` is the full vertical angle of
    view) or ``"orthographic"`` (then ``view_height_m`` is the height of the scene the image
    spans). ``width``/``height`` are the image size in pixels.
    """

    eye: tuple
    target: tuple
    up_hint: tuple = (0.0, 0.0, 1.0)
    projection: str = PERSPECTIVE
    vertical_fov_rad: float = math.radians(35.0)
    view_height_m: float = 1.0
    width: int = 1920
    height: int = 1080

    def __post_init__(self):
        if self.projection not in (PERSPECTIVE, ORTHOGRAPHIC):
            raise ValueError(f"camera projection must be {PERSPECTIVE!r} or {ORTHOGRAPHIC!r}, got {self.projection!r}")
        if self.width < 1 or self.height < 1:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        if self.projection == PERSPECTIVE and not 0.0 < self.vertical_fov_rad < math.pi:
            raise ValueError("vertical_fov_rad must be in (0, pi)")
        if self.projection == ORTHOGRAPHIC and not self.view_height_m > 0.0:
            raise ValueError("view_height_m must be positive")
        forward = _unit(np.subtract(self.target, self.eye))
        if abs(float(np.dot(forward, _unit(self.up_hint)))) > 1.0 - 1e-9:
            raise ValueError("up_hint must not be parallel to the viewing direction")

    # -- basis -------------------------------------------------------------------------------
    @property
    def forward(self) -> np.ndarray:
        return _unit(np.subtract(self.target, self.eye))

    @property
    def right(self) -> np.ndarray:
        return _unit(np.cross(self.forward, _unit(self.up_hint)))

    @property
    def up(self) -> np.ndarray:
        return np.cross(self.right, self.forward)

    @property
    def is_orthographic(self) -> bool:
        return self.projection == ORTHOGRAPHIC

    @property
    def focal_px(self) -> float:
        """Perspective: distance of the image plane in pixels, (H/2)/tan(fov/2)."""
        return 0.5 * self.height / math.tan(0.5 * self.vertical_fov_rad)

    @property
    def pixel_m(self) -> float:
        """Orthographic: the size of one pixel in the scene, m."""
        return self.view_height_m / self.height

    # -- projection --------------------------------------------------------------------------
    def view_coordinates(self, points) -> np.ndarray:
        """Points (N, 3) in m → camera coordinates (N, 3): along right, up, forward (depth)."""
        offset = np.atleast_2d(np.asarray(points, dtype=np.float64)) - np.asarray(self.eye, dtype=np.float64)
        return np.stack([offset @ self.right, offset @ self.up, offset @ self.forward], axis=-1)

    def project(self, points) -> np.ndarray:
        """Points (N, 3) in m → pixel coordinates (N, 2) (column, row; continuous, pixel centres at
        half-integers). Perspective points must lie in front of the eye."""
        view = self.view_coordinates(points)
        if self.is_orthographic:
            scale = np.full(len(view), 1.0 / self.pixel_m)
        else:
            scale = self.focal_px / view[:, 2]
        column = 0.5 * self.width + view[:, 0] * scale
        row = 0.5 * self.height - view[:, 1] * scale
        return np.stack([column, row], axis=-1)

    def project_sphere(self, centre, radius_m: float) -> tuple[float, float, float]:
        """The disc a sphere (centre in m, radius in m) covers in the image: (column, row) of the
        centre of its outline and the radius in pixels of the disc of equal area.

        Orthographic: the projected centre and r / pixel size. Perspective: the outline is an
        ellipse; with d the distance to the centre, α = asin(r/d) the half-angle of the tangent
        cone and β the angle of its axis to ``forward``, the semi-axes are
        a = f sinα cosα / (cos²β − sin²α) (radial) and b = f sinα / √(cos²β − sin²α), and its
        centre lies f (tan(β+α) + tan(β−α)) / 2 from the image centre along the radial line.
        """
        if self.is_orthographic:
            column, row = self.project(centre)[0]
            return float(column), float(row), radius_m / self.pixel_m
        view = self.view_coordinates(centre)[0]
        distance = float(np.linalg.norm(view))
        if distance <= radius_m or view[2] <= radius_m:
            raise ValueError("the sphere is not wholly in front of the eye")
        half_angle = math.asin(radius_m / distance)
        axis_angle = math.acos(min(1.0, view[2] / distance))
        denominator = math.cos(axis_angle) ** 2 - math.sin(half_angle) ** 2
        focal = self.focal_px
        semi_major = focal * math.sin(half_angle) * math.cos(half_angle) / denominator
        semi_minor = focal * math.sin(half_angle) / math.sqrt(denominator)
        offset_px = 0.5 * focal * (math.tan(axis_angle + half_angle) + math.tan(axis_angle - half_angle))
        lateral = np.hypot(view[0], view[1])
        direction = view[:2] / lateral if lateral > 0.0 else np.zeros(2)
        column = 0.5 * self.width + offset_px * direction[0]
        row = 0.5 * self.height - offset_px * direction[1]
        return float(column), float(row), math.sqrt(semi_major * semi_minor)

    def ray(self, column: float, row: float) -> tuple[np.ndarray, np.ndarray]:
        """Origin (m) and unit direction of the ray through image point (column, row)."""
        x = column - 0.5 * self.width
        y = 0.5 * self.height - row
        eye = np.asarray(self.eye, dtype=np.float64)
        if self.is_orthographic:
            return eye + (self.right * x + self.up * y) * self.pixel_m, self.forward
        direction = self.forward * self.focal_px + self.right * x + self.up * y
        return eye, direction / np.linalg.norm(direction)

    def scale_m_per_px(self, depth_m: float) -> float:
        """Size in m of one pixel at depth ``depth_m`` along ``forward`` (for the scale bar)."""
        return self.pixel_m if self.is_orthographic else depth_m / self.focal_px

    def kernel_parameters(self) -> np.ndarray:
        """The camera as one float64 vector for the kernels (layout: the ``PARAM_*`` offsets)."""
        params = np.zeros(PARAM_COUNT, dtype=np.float64)
        params[PARAM_EYE:PARAM_EYE + 3] = self.eye
        params[PARAM_RIGHT:PARAM_RIGHT + 3] = self.right
        params[PARAM_UP:PARAM_UP + 3] = self.up
        params[PARAM_FORWARD:PARAM_FORWARD + 3] = self.forward
        params[PARAM_FOCAL_PX] = self.focal_px
        params[PARAM_PIXEL_M] = self.pixel_m
        params[PARAM_IS_ORTHO] = 1.0 if self.is_orthographic else 0.0
        params[PARAM_WIDTH] = self.width
        params[PARAM_HEIGHT] = self.height
        return params
