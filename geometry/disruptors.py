"""Disruptor elements: thin vertical plates standing on the ramp floor (models.md, R).

Each element is one or more polylines in floor coordinates (s, y) (m; see ``ramp.py``),
extruded from F(s, y) straight up (vertically, not along the floor normal) by 60 mm.
Two-sided, zero thickness. An element's length is measured in the floor plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from .primitives import DEFAULT_MAX_ASPECT_RATIO, merge_meshes, vertical_extrusion
from .ramp import THESIS_RAMP, Ramp

#: Height of the disruptor plates, measured vertically (m); models.md (R): the Model F stream
#: runs up to ~55 mm deep behind them, 40 mm plates were overtopped.
DISRUPTOR_HEIGHT_M = 0.060

#: Fewest segments allowed for the semi-circle barrier; models.md (R).
SEMICIRCLE_MIN_SEGMENTS = 24

# Slanted pair (R): from each side wall at s = 140 mm, 45° inward and downstream, 25 mm long.
SLANTED_START_S_M = 0.140
SLANTED_PLATE_LENGTH_M = 0.025
# Edge pair at the bottom of the ramp (R): the same shape starting at s = 350 mm.
EDGE_START_S_M = 0.350
EDGE_PLATE_LENGTH_M = 0.025
# Semi-circle barrier (R): 47.1 mm = π × 15 mm, centre (255, 0) mm, apex facing upstream.
SEMICIRCLE_CENTRE_S_M = 0.255
SEMICIRCLE_RADIUS_M = 0.015


@dataclass(frozen=True)
class DisruptorElement:
    """A named disruptor element: polylines in floor coordinates (s, y), each an (N, 2) array (m)."""

    name: str
    polylines: tuple[np.ndarray, ...]

    @property
    def floor_length(self) -> float:
        """Total length of the element's polylines in the floor plane (m)."""
        return float(sum(np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in self.polylines))


def _wall_pair_at_45_degrees(start_s: float, plate_length: float, half_width: float) -> tuple[np.ndarray, ...]:
    """Two straight plates from the side walls y = ±half_width at s = start_s, each running 45°
    inward and downstream for ``plate_length``."""
    step = plate_length / math.sqrt(2.0)
    return tuple(
        np.array([(start_s, side * half_width), (start_s + step, side * (half_width - step))])
        for side in (1.0, -1.0)
    )


def slanted_element(ramp: Ramp = THESIS_RAMP) -> DisruptorElement:
    """The upper slanted pair (2 × 25 mm): (140, ±75) → (157.68, ±57.32) mm; pushes particles
    toward the centre line."""
    return DisruptorElement(
        "slanted", _wall_pair_at_45_degrees(SLANTED_START_S_M, SLANTED_PLATE_LENGTH_M, ramp.half_width)
    )


def edge_element(ramp: Ramp = THESIS_RAMP) -> DisruptorElement:
    """The edge pair at the bottom of the ramp (2 × 25 mm): (350, ±75) → (367.68, ±57.32) mm."""
    return DisruptorElement(
        "edge", _wall_pair_at_45_degrees(EDGE_START_S_M, EDGE_PLATE_LENGTH_M, ramp.half_width)
    )


def semicircle_element(segments: int = SEMICIRCLE_MIN_SEGMENTS) -> DisruptorElement:
    """The semi-circle barrier: points (255 − 15·cos φ, 15·sin φ) mm, φ ∈ [−90°, 90°] in
    ``segments`` equal steps; apex (240, 0) facing upstream, ends (255, ±15). Pushes particles
    toward the side walls. Its polyline length is 2·r·segments·sin(π / (2·segments))."""
    if segments < SEMICIRCLE_MIN_SEGMENTS:
        raise ValueError(f"semicircle needs at least {SEMICIRCLE_MIN_SEGMENTS} segments, got {segments}")
    phi = np.linspace(-math.pi / 2, math.pi / 2, segments + 1)
    points = np.column_stack(
        [SEMICIRCLE_CENTRE_S_M - SEMICIRCLE_RADIUS_M * np.cos(phi), SEMICIRCLE_RADIUS_M * np.sin(phi)]
    )
    points[[0, -1], 0] = SEMICIRCLE_CENTRE_S_M  # exact ends (cos ±90° is not exactly 0)
    points[len(points) // 2] = (SEMICIRCLE_CENTRE_S_M - SEMICIRCLE_RADIUS_M, 0.0)  # exact apex
    return DisruptorElement("semicircle", (points,))


def disruptor_element(
    name: str, ramp: Ramp = THESIS_RAMP, semicircle_segments: int = SEMICIRCLE_MIN_SEGMENTS
) -> DisruptorElement:
    """The element called ``name``: ``slanted``, ``semicircle`` or ``edge``."""
    if name == "slanted":
        return slanted_element(ramp)
    if name == "semicircle":
        return semicircle_element(semicircle_segments)
    if name == "edge":
        return edge_element(ramp)
    raise ValueError(f"unknown disruptor element {name!r}; known: slanted, semicircle, edge")


DISRUPTOR_ELEMENT_NAMES = ("slanted", "semicircle", "edge")


def disruptor_mesh(
    elements: tuple[DisruptorElement, ...] | list[DisruptorElement],
    ramp: Ramp = THESIS_RAMP,
    height: float = DISRUPTOR_HEIGHT_M,
    max_aspect_ratio: float | None = DEFAULT_MAX_ASPECT_RATIO,
) -> trimesh.Trimesh:
    """All polylines of ``elements`` mapped through F(s, y) and extruded vertically by ``height``."""
    plates = [
        vertical_extrusion(ramp.floor_points(polyline), height, max_aspect_ratio)
        for element in elements
        for polyline in element.polylines
    ]
    if not plates:
        raise ValueError("no disruptor elements to mesh")
    return merge_meshes(plates)


def floor_length_of_plate_mesh(mesh: trimesh.Trimesh, ramp: Ramp = THESIS_RAMP, tolerance: float = 1e-9) -> float:
    """Total length (m) of the edges along which a plate mesh stands on the ramp floor: the
    boundary edges whose two vertices both lie on the floor plane. F is an isometry, so this is
    the length in floor coordinates."""
    vertices = np.asarray(mesh.vertices)
    on_floor = np.abs(vertices[:, 2] - ramp.floor_height_at_x(vertices[:, 0])) < tolerance
    edges = mesh.edges_sorted
    unique_edges, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = unique_edges[counts == 1]
    standing = boundary[on_floor[boundary[:, 0]] & on_floor[boundary[:, 1]]]
    return float(np.linalg.norm(vertices[standing[:, 0]] - vertices[standing[:, 1]], axis=1).sum())
