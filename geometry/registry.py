"""Geometry builders by name, so a case file can ask for a scene's walls by builder name.

``build_scene_meshes("model_F")`` → {"container": mesh, "ramp_floor": mesh, ...}. Parameters come
as keyword arguments (from a case file: TOML numbers, lists and inline tables); unknown or
missing parameters raise ``ValueError`` naming the builder and the parameters it takes.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from . import models, primitives, zhang
from .disruptors import SEMICIRCLE_MIN_SEGMENTS
from .primitives import DEFAULT_MAX_ASPECT_RATIO


def _box(
    x_min: float,
    x_max: float,
    y_min: float,
    y_max: float,
    wall_heights: Mapping[str, float] | float,
    floor_z: float = 0.0,
) -> dict[str, trimesh.Trimesh]:
    return {"box": primitives.open_top_box(x_min, x_max, y_min, y_max, wall_heights, floor_z)}


def _closed_box(bounds_min: Sequence[float], bounds_max: Sequence[float]) -> dict[str, trimesh.Trimesh]:
    return {"closed_box": primitives.closed_box(bounds_min, bounds_max)}


def _plate(corners: Sequence[Sequence[float]]) -> dict[str, trimesh.Trimesh]:
    return {"plate": primitives.quad_plate(corners)}


def _cylinder(
    radius: float,
    height: float,
    segments: int = 64,
    base_center: Sequence[float] = (0.0, 0.0, 0.0),
    cap_bottom: bool = True,
    cap_top: bool = False,
    normals_inward: bool = True,
    max_aspect_ratio: float | None = DEFAULT_MAX_ASPECT_RATIO,
) -> dict[str, trimesh.Trimesh]:
    return {
        "cylinder": primitives.vertical_cylinder(
            radius, height, segments, base_center, cap_bottom, cap_top, normals_inward, max_aspect_ratio
        )
    }


def _polyline_plate(
    points: Sequence[Sequence[float]],
    base_z: float,
    height: float,
    max_aspect_ratio: float | None = DEFAULT_MAX_ASPECT_RATIO,
) -> dict[str, trimesh.Trimesh]:
    return {"polyline_plate": primitives.horizontal_polyline_plate(points, base_z, height, max_aspect_ratio)}


def _model_builder(model: str) -> Callable[..., dict[str, trimesh.Trimesh]]:
    def build(semicircle_segments: int = SEMICIRCLE_MIN_SEGMENTS,
              container_length: float = models.CONTAINER_LENGTH_M) -> dict[str, trimesh.Trimesh]:
        return models.model_meshes(model, semicircle_segments, container_length)

    build.__name__ = f"model_{model}"
    return build


@dataclass(frozen=True)
class SceneBuilder:
    """A named geometry builder: keyword parameters in, wall meshes by name out."""

    name: str
    build: Callable[..., dict[str, trimesh.Trimesh]]
    description: str


_ENTRIES = [
    *(
        SceneBuilder(
            f"model_{m}",
            _model_builder(m),
            f"thesis Model {m}: container, ramp_floor, ramp_side_walls, ramp_back_wall"
            + (", disruptors" if models.MODEL_ELEMENTS[m] else "")
            + f" (elements: {', '.join(models.MODEL_ELEMENTS[m]) or 'none'})",
        )
        for m in models.MODEL_NAMES
    ),
    SceneBuilder("zhang2001", zhang.zhang2001_meshes, "Zhang (2001) cylinder, 240 mm × 400 mm, open top: container"),
    SceneBuilder("box", _box, "open-top box container, per-wall heights: box"),
    SceneBuilder("closed_box", _closed_box, "closed axis-aligned box, outward normals: closed_box"),
    SceneBuilder("plate", _plate, "flat convex quadrilateral from 4 corners: plate"),
    SceneBuilder("cylinder", _cylinder, "vertical cylinder, capped or open: cylinder"),
    SceneBuilder(
        "polyline_plate", _polyline_plate, "vertical two-sided plate along an (x, y) polyline: polyline_plate"
    ),
]

#: Every builder by name.
BUILDERS: dict[str, SceneBuilder] = {entry.name: entry for entry in _ENTRIES}


def builder_names() -> tuple[str, ...]:
    """The registered builder names."""
    return tuple(BUILDERS)


def builder_parameters(builder_name: str) -> dict[str, object]:
    """The parameters of a builder: name → default, or ``inspect.Parameter.empty`` if required."""
    builder = _lookup(builder_name)
    return {name: p.default for name, p in inspect.signature(builder.build).parameters.items()}


def _lookup(builder_name: str) -> SceneBuilder:
    try:
        return BUILDERS[builder_name]
    except KeyError:
        raise ValueError(
            f"unknown geometry builder {builder_name!r}; known: {', '.join(BUILDERS)}"
        ) from None


def _describe_parameters(builder: SceneBuilder) -> str:
    parts = []
    for name, p in inspect.signature(builder.build).parameters.items():
        parts.append(name if p.default is inspect.Parameter.empty else f"{name}={p.default!r}")
    return ", ".join(parts) or "none"


def _numeric(value) -> bool:
    """Whether ``value`` is a number or a (nested) list of numbers."""
    try:
        return np.asarray(value).dtype.kind in "fiu"
    except (ValueError, TypeError):  # ragged lists
        return False


def build_scene_meshes(builder_name: str, **params) -> dict[str, trimesh.Trimesh]:
    """The wall meshes (name → ``trimesh.Trimesh``, SI metres) made by builder ``builder_name``."""
    builder = _lookup(builder_name)
    for name, value in params.items():
        if _numeric(value) and not np.all(np.isfinite(np.asarray(value, dtype=float))):
            raise ValueError(f"geometry builder {builder_name!r}: parameter {name} must be finite, got {value!r}")
    try:
        inspect.signature(builder.build).bind(**params)
    except TypeError as error:
        raise ValueError(
            f"geometry builder {builder_name!r}: {error}; its parameters: {_describe_parameters(builder)}"
        ) from None
    try:
        return builder.build(**params)
    except (TypeError, ValueError, IndexError, KeyError, AttributeError, ArithmeticError) as error:
        # parameters of the wrong shape or type fail somewhere inside the builder
        raise ValueError(f"geometry builder {builder_name!r}: {type(error).__name__}: {error}; "
                         f"its parameters: {_describe_parameters(builder)}") from None
