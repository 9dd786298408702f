"""The inclined chute of the thesis scenes: floor, side walls, back wall, and floor coordinates.

Geometry reconstructed in ``shared/spec/models.md`` (R): a flat floor inclined 30° to the
horizontal, descending toward +x, 150 mm wide, 400 mm long along the slope. Floor coordinates
(s, y): s is the distance along the slope from the upper edge (s = 0) to the exit (s = length),
y the horizontal distance across. A floor point is

    F(s, y) = (x_top + s·cos θ, y, z_top − s·sin θ).

F is an isometry from the (s, y) plane onto the floor plane, so lengths measured in floor
coordinates are true lengths on the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from .primitives import merge_meshes, quad_plate

#: Slope of the ramp floor to the horizontal (rad); models.md (R).
THESIS_RAMP_SLOPE_RAD = math.radians(30.0)
#: Length of the ramp floor along the slope (m); models.md (R).
THESIS_RAMP_LENGTH_M = 0.400
#: Width of the ramp, side wall to side wall (m): y ∈ [−75, 75] mm; models.md (R).
THESIS_RAMP_WIDTH_M = 0.150
#: Upper edge of the ramp floor (m); models.md (R). Chosen so the exit edge is at x = 30 mm,
#: z = 340 mm: x_top = 0.030 − 0.400·cos 30° = −0.31641 m.
THESIS_RAMP_X_TOP_M = 0.030 - THESIS_RAMP_LENGTH_M * math.cos(THESIS_RAMP_SLOPE_RAD)
THESIS_RAMP_Z_TOP_M = 0.540
#: Height of the ramp side walls, measured vertically above the floor line (m); models.md (R).
THESIS_RAMP_SIDE_WALL_HEIGHT_M = 0.150
#: Height of the back wall above the floor's upper edge (m): z ∈ [540, 690] mm; models.md (R).
THESIS_RAMP_BACK_WALL_HEIGHT_M = 0.150


@dataclass(frozen=True)
class Ramp:
    """An inclined flat chute descending toward +x, symmetric about y = 0. Lengths in m."""

    x_top: float = THESIS_RAMP_X_TOP_M
    z_top: float = THESIS_RAMP_Z_TOP_M
    slope_rad: float = THESIS_RAMP_SLOPE_RAD
    length: float = THESIS_RAMP_LENGTH_M
    width: float = THESIS_RAMP_WIDTH_M
    side_wall_height: float = THESIS_RAMP_SIDE_WALL_HEIGHT_M
    back_wall_height: float = THESIS_RAMP_BACK_WALL_HEIGHT_M

    def __post_init__(self) -> None:
        if not 0.0 < self.slope_rad < math.pi / 2:
            raise ValueError("ramp slope must be between 0 and 90 degrees")
        for name in ("length", "width", "side_wall_height", "back_wall_height"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"ramp {name} must be positive")

    @property
    def half_width(self) -> float:
        return self.width / 2.0

    @property
    def floor_normal(self) -> np.ndarray:
        """Unit normal of the floor, pointing up (to the side the particles are on)."""
        return np.array([math.sin(self.slope_rad), 0.0, math.cos(self.slope_rad)])

    def floor_point(self, s, y) -> np.ndarray:
        """F(s, y): the 3-D point (m) of floor coordinates s (along the slope) and y (across).

        ``s`` and ``y`` may be arrays of one shape; the result has that shape plus (3,).
        """
        s, y = np.broadcast_arrays(np.asarray(s, dtype=np.float64), np.asarray(y, dtype=np.float64))
        return np.stack(
            [
                self.x_top + s * math.cos(self.slope_rad),
                y,
                self.z_top - s * math.sin(self.slope_rad),
            ],
            axis=-1,
        )

    def floor_points(self, sy_points) -> np.ndarray:
        """F applied to an (N, 2) array of floor coordinates (s, y): an (N, 3) array."""
        sy = np.asarray(sy_points, dtype=np.float64).reshape(-1, 2)
        return self.floor_point(sy[:, 0], sy[:, 1])

    def floor_height_at_x(self, x) -> np.ndarray:
        """z of the floor plane above horizontal position x (m), over the whole plane."""
        x = np.asarray(x, dtype=np.float64)
        return self.z_top - (x - self.x_top) * math.tan(self.slope_rad)

    def s_at_x(self, x) -> np.ndarray:
        """The slope coordinate s of the floor point above horizontal position x (m)."""
        return (np.asarray(x, dtype=np.float64) - self.x_top) / math.cos(self.slope_rad)

    @property
    def exit_edge(self) -> np.ndarray:
        """The two end points (2, 3) of the floor's lower (exit) edge, s = length."""
        return self.floor_point(self.length, [-self.half_width, self.half_width])

    @property
    def upper_edge(self) -> np.ndarray:
        """The two end points (2, 3) of the floor's upper edge, s = 0."""
        return self.floor_point(0.0, [-self.half_width, self.half_width])


THESIS_RAMP = Ramp()


def ramp_floor_mesh(ramp: Ramp = THESIS_RAMP) -> trimesh.Trimesh:
    """The chute floor: one flat rectangle (2 triangles), normal pointing up."""
    s0, s1, w = 0.0, ramp.length, ramp.half_width
    corners = ramp.floor_points([(s0, -w), (s1, -w), (s1, w), (s0, w)])
    return quad_plate(corners, facing=ramp.floor_normal)


def ramp_side_walls_mesh(ramp: Ramp = THESIS_RAMP) -> trimesh.Trimesh:
    """The two side walls y = ±width/2 over the ramp's length, reaching ``side_wall_height``
    vertically above the floor line (parallelograms, 2 triangles each), normals facing in."""
    lift = np.array([0.0, 0.0, ramp.side_wall_height])
    walls = []
    for side in (-1.0, 1.0):
        upper, lower = ramp.floor_points([(0.0, side * ramp.half_width), (ramp.length, side * ramp.half_width)])
        walls.append(quad_plate([upper, lower, lower + lift, upper + lift], facing=(0.0, -side, 0.0)))
    return merge_meshes(walls)


def ramp_back_wall_mesh(ramp: Ramp = THESIS_RAMP) -> trimesh.Trimesh:
    """The back wall: the vertical rectangle x = x_top, |y| ≤ width/2, from the floor's upper
    edge up ``back_wall_height`` (2 triangles), normal facing downstream (+x)."""
    left, right = ramp.upper_edge
    lift = np.array([0.0, 0.0, ramp.back_wall_height])
    return quad_plate([left, right, right + lift, left + lift], facing=(1.0, 0.0, 0.0))
