"""The Zhang et al. (2001) validation container (thesis 3.2.1; ``shared/spec/models.md``).

A vertical cylinder of diameter 24 d = 240 mm (T, d = 10 mm), height 400 mm (R), axis z through
the origin, floor at z = 0 (R), open top. Inserted from a disc of diameter 0.8 × 240 mm = 192 mm
(T) at dropping height 20 d: the slab z ∈ [200, 220] mm (R).
"""

from __future__ import annotations

import trimesh

from .primitives import DEFAULT_MAX_ASPECT_RATIO, vertical_cylinder

#: Particle diameter of the Zhang (2001) pour (T), m.
ZHANG_PARTICLE_DIAMETER_M = 0.010
#: Container diameter 24 d (T), m.
ZHANG_CONTAINER_DIAMETER_M = 24 * ZHANG_PARTICLE_DIAMETER_M
#: Container height (R), m.
ZHANG_CONTAINER_HEIGHT_M = 0.400
#: Insertion opening diameter: 0.8 × the container diameter (T), m.
ZHANG_OPENING_DIAMETER_M = 0.8 * ZHANG_CONTAINER_DIAMETER_M
#: Bottom of the insertion slab: the dropping height 20 d (T) above the floor, m.
ZHANG_INSERTION_BASE_Z_M = 20 * ZHANG_PARTICLE_DIAMETER_M
#: Thickness of the insertion slab (R), m.
ZHANG_INSERTION_SLAB_HEIGHT_M = 0.020
#: Default number of side segments: the panel mid-lines sit 0.14 mm inside the 120 mm radius.
ZHANG_DEFAULT_SEGMENTS = 64


def zhang2001_container_mesh(
    segments: int = ZHANG_DEFAULT_SEGMENTS, max_aspect_ratio: float | None = DEFAULT_MAX_ASPECT_RATIO,
    diameter: float = ZHANG_CONTAINER_DIAMETER_M,
) -> trimesh.Trimesh:
    """The open-top cylindrical container (``diameter`` m; the quick variant's is smaller) with
    its floor, normals facing inside."""
    if not diameter > 0.0:
        raise ValueError(f"diameter must be > 0 m, got {diameter!r}")
    mesh = vertical_cylinder(
        radius=diameter / 2,
        height=ZHANG_CONTAINER_HEIGHT_M,
        segments=segments,
        base_center=(0.0, 0.0, 0.0),
        cap_bottom=True,
        cap_top=False,
        normals_inward=True,
        max_aspect_ratio=max_aspect_ratio,
    )
    mesh.metadata["name"] = "zhang2001_container"
    return mesh


def zhang2001_meshes(
    segments: int = ZHANG_DEFAULT_SEGMENTS, max_aspect_ratio: float | None = DEFAULT_MAX_ASPECT_RATIO,
    diameter: float = ZHANG_CONTAINER_DIAMETER_M,
) -> dict[str, trimesh.Trimesh]:
    """The walls of the Zhang (2001) scene by name: just ``container`` (``diameter`` m)."""
    return {"container": zhang2001_container_mesh(segments, max_aspect_ratio, diameter)}


def zhang2001_insertion_region() -> dict[str, object]:
    """The insertion disc as a case file's cylinder region: axis_point, radius, height (m)."""
    return {
        "axis_point": [0.0, 0.0, ZHANG_INSERTION_BASE_Z_M],
        "radius": ZHANG_OPENING_DIAMETER_M / 2,
        "height": ZHANG_INSERTION_SLAB_HEIGHT_M,
    }
