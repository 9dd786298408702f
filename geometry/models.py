"""The thesis Models A–F: container, ramp and disruptor elements (``shared/spec/models.md``).

Each model is the same container and ramp with a different set of disruptor elements (R):
47.1 mm = π × 15 mm is one semi-circle barrier, 50 mm a slanted pair of 2 × 25 mm, and an edge
pair of 2 × 25 mm completes E and F. A model's *disruptor complexity* (T: A 0, B 50, C 47.1,
D 97.1, E 97.1, F 147.1 mm) is computed here from its disruptor mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import trimesh

from .disruptors import (
    SEMICIRCLE_MIN_SEGMENTS,
    disruptor_element,
    disruptor_mesh,
    floor_length_of_plate_mesh,
)
from .primitives import open_top_box
from .ramp import THESIS_RAMP, Ramp, ramp_back_wall_mesh, ramp_floor_mesh, ramp_side_walls_mesh

#: The disruptor elements of each model (R, from the complexities the thesis states).
MODEL_ELEMENTS: dict[str, tuple[str, ...]] = {
    "A": (),
    "B": ("slanted",),
    "C": ("semicircle",),
    "D": ("slanted", "semicircle"),
    "E": ("semicircle", "edge"),
    "F": ("slanted", "semicircle", "edge"),
}
MODEL_NAMES = tuple(MODEL_ELEMENTS)

#: Disruptor complexity as the thesis states it (T), mm (the only quantity in mm in this package).
THESIS_COMPLEXITY_MM: dict[str, float] = {"A": 0.0, "B": 50.0, "C": 47.1, "D": 97.1, "E": 97.1, "F": 147.1}

# Container (R): open-top box, inner x ∈ [0, 300] mm, y ∈ [−100, 100] mm, floor at z = 0.
CONTAINER_X_MIN_M = 0.0
CONTAINER_X_MAX_M = 0.300
CONTAINER_HALF_WIDTH_M = 0.100
CONTAINER_FLOOR_Z_M = 0.0
#: Upstream wall x = 0 (the ramp floor passes 357 mm above it) (R).
CONTAINER_UPSTREAM_WALL_HEIGHT_M = 0.300
#: Side walls y = ±100 mm and far wall x = 300 mm: 400 mm, since with 300 mm a particle leaving
#: the ramp near its side cleared the y = +100 mm wall in a LIGGGHTS run (R).
CONTAINER_OTHER_WALL_HEIGHT_M = 0.400

# Insertion openings (R for the positions): horizontal rectangles over s ∈ [20, 100] mm of the
# ramp, large particles over y ∈ [−65, −10] mm, small over y ∈ [10, 65] mm; particles are placed
# in the slab z ∈ [570, 600] mm beneath each opening.
INSERTION_S_RANGE_M = (0.020, 0.100)
INSERTION_Y_RANGE_M = {"large": (-0.065, -0.010), "small": (0.010, 0.065)}
INSERTION_Z_RANGE_M = (0.570, 0.600)

#: The simulation domain (R): a particle leaving it is removed and counted.
DOMAIN_MIN_M = (-0.400, -0.150, -0.050)
DOMAIN_MAX_M = (0.400, 0.150, 0.700)


@dataclass(frozen=True)
class InsertionBox:
    """An axis-aligned box (m) in which particles of one type are placed."""

    box_min: tuple[float, float, float]
    box_max: tuple[float, float, float]


#: The container's inner length along the flow (x), m.
CONTAINER_LENGTH_M = CONTAINER_X_MAX_M - CONTAINER_X_MIN_M


def container_mesh(length: float = CONTAINER_LENGTH_M) -> trimesh.Trimesh:
    """The thesis container: open-top box, upstream wall 300 mm, the other walls 400 mm;
    ``length`` (m, along x from the upstream wall) moves the far wall (the quick variants:
    ``docs/guide/thesis-scenes.md``)."""
    if not length > 0.0:
        raise ValueError(f"container_length must be > 0 m, got {length!r}")
    return open_top_box(
        CONTAINER_X_MIN_M,
        CONTAINER_X_MIN_M + length,
        -CONTAINER_HALF_WIDTH_M,
        CONTAINER_HALF_WIDTH_M,
        wall_heights={
            "x_min": CONTAINER_UPSTREAM_WALL_HEIGHT_M,
            "x_max": CONTAINER_OTHER_WALL_HEIGHT_M,
            "y_min": CONTAINER_OTHER_WALL_HEIGHT_M,
            "y_max": CONTAINER_OTHER_WALL_HEIGHT_M,
        },
        floor_z=CONTAINER_FLOOR_Z_M,
    )


def _check_model(model: str) -> str:
    name = model.upper() if isinstance(model, str) else model
    if name not in MODEL_ELEMENTS:
        raise ValueError(f"unknown model {model!r}; known: {', '.join(MODEL_NAMES)}")
    return name


def model_disruptor_mesh(
    model: str, ramp: Ramp = THESIS_RAMP, semicircle_segments: int = SEMICIRCLE_MIN_SEGMENTS
) -> trimesh.Trimesh | None:
    """The disruptor plates of ``model`` as one mesh, or None for Model A (it has none)."""
    names = MODEL_ELEMENTS[_check_model(model)]
    if not names:
        return None
    elements = [disruptor_element(n, ramp, semicircle_segments) for n in names]
    return disruptor_mesh(elements, ramp)


def model_meshes(model: str, semicircle_segments: int = SEMICIRCLE_MIN_SEGMENTS,
                 container_length: float = CONTAINER_LENGTH_M) -> dict[str, trimesh.Trimesh]:
    """The walls of ``model`` (A–F) by name: ``container`` (inner length ``container_length`` m
    along the flow), ``ramp_floor``, ``ramp_side_walls``, ``ramp_back_wall`` and, for B–F,
    ``disruptors``."""
    meshes = {
        "container": container_mesh(container_length),
        "ramp_floor": ramp_floor_mesh(THESIS_RAMP),
        "ramp_side_walls": ramp_side_walls_mesh(THESIS_RAMP),
        "ramp_back_wall": ramp_back_wall_mesh(THESIS_RAMP),
    }
    disruptors = model_disruptor_mesh(model, THESIS_RAMP, semicircle_segments)
    if disruptors is not None:
        meshes["disruptors"] = disruptors
    for name, mesh in meshes.items():
        mesh.metadata["name"] = f"model_{_check_model(model)}_{name}"
    return meshes


def model_A(**params) -> dict[str, trimesh.Trimesh]:
    """Model A: no disruptors."""
    return model_meshes("A", **params)


def model_B(**params) -> dict[str, trimesh.Trimesh]:
    """Model B: the slanted pair."""
    return model_meshes("B", **params)


def model_C(**params) -> dict[str, trimesh.Trimesh]:
    """Model C: one semi-circle barrier."""
    return model_meshes("C", **params)


def model_D(**params) -> dict[str, trimesh.Trimesh]:
    """Model D: slanted pair + semi-circle."""
    return model_meshes("D", **params)


def model_E(**params) -> dict[str, trimesh.Trimesh]:
    """Model E: semi-circle + edge pair."""
    return model_meshes("E", **params)


def model_F(**params) -> dict[str, trimesh.Trimesh]:
    """Model F: slanted pair + semi-circle + edge pair."""
    return model_meshes("F", **params)


def disruptor_complexity_mm(model: str, semicircle_segments: int = SEMICIRCLE_MIN_SEGMENTS) -> float:
    """Total length of ``model``'s disruptor plates in the ramp floor plane, in mm, measured
    on its disruptor mesh (the edges on which the plates stand)."""
    mesh = model_disruptor_mesh(model, THESIS_RAMP, semicircle_segments)
    if mesh is None:
        return 0.0
    return 1e3 * floor_length_of_plate_mesh(mesh, THESIS_RAMP)


def builder_wall_complexity_mm(builder: str, builder_params: dict | None = None) -> float | None:
    """Disruptor complexity (mm) of a case's ``builder = "model_X"`` wall with its
    ``builder_params`` (only the semicircle's segments change the disruptors, the container's
    length does not); None for any other builder."""
    if not builder.startswith("model_"):
        return None
    params = builder_params or {}
    segments = params.get("semicircle_segments", SEMICIRCLE_MIN_SEGMENTS)
    return disruptor_complexity_mm(builder[len("model_"):], semicircle_segments=segments)


def insertion_boxes(ramp: Ramp = THESIS_RAMP) -> dict[str, InsertionBox]:
    """The two insertion slabs (m) by particle type (``large``, ``small``): s ∈ [20, 100] mm of
    the ramp projected onto x (x ∈ [−299.09, −229.81] mm), z ∈ [570, 600] mm."""
    x_lo, x_hi = (float(ramp.floor_point(s, 0.0)[0]) for s in INSERTION_S_RANGE_M)
    z_lo, z_hi = INSERTION_Z_RANGE_M
    return {
        kind: InsertionBox((x_lo, y_lo, z_lo), (x_hi, y_hi, z_hi))
        for kind, (y_lo, y_hi) in INSERTION_Y_RANGE_M.items()
    }


def model_summary(model: str) -> dict[str, object]:
    """Elements, computed complexity (mm) and the thesis' stated complexity (mm) of ``model``."""
    name = _check_model(model)
    return {
        "model": name,
        "elements": list(MODEL_ELEMENTS[name]),
        "complexity_mm": round(disruptor_complexity_mm(name), 1),
        "thesis_complexity_mm": THESIS_COMPLEXITY_MM[name],
    }


__all__ = [
    "MODEL_ELEMENTS",
    "MODEL_NAMES",
    "THESIS_COMPLEXITY_MM",
    "InsertionBox",
    "CONTAINER_LENGTH_M",
    "container_mesh",
    "model_meshes",
    "model_disruptor_mesh",
    "disruptor_complexity_mm",
    "builder_wall_complexity_mm",
    "insertion_boxes",
    "model_summary",
    "model_A",
    "model_B",
    "model_C",
    "model_D",
    "model_E",
    "model_F",
    "DOMAIN_MIN_M",
    "DOMAIN_MAX_M",
]
