"""Control regions (an axis-aligned box or a vertical cylinder), the bed surface, and the default
region of each thesis scene; regions along the periodic sides of a domain. Lengths in m, volumes in m³.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tdem.analysis import intersections as cut
from tdem.io.packing import AXIS_NAMES, Packing, PeriodicBox

# The thesis scenes' containers as shipped, for a run folder that holds no container wall (a run
# holding one is measured on it: see scene_container). Binary Models A–F (shared/spec/models.md,
# reconstructed geometry R):
THESIS_CONTAINER_MIN_XY_M = (0.0, -0.100)
THESIS_CONTAINER_MAX_XY_M = (0.300, 0.100)
THESIS_CONTAINER_FLOOR_Z_M = 0.0
THESIS_CONTAINER_HEIGHT_M = 0.400
# Zhang et al. (2001) pour: cylinder of diameter 24 d = 0.240 m, axis through the origin, floor z = 0.
ZHANG_CYLINDER_RADIUS_M = 0.120
ZHANG_FLOOR_Z_M = 0.0
ZHANG_CYLINDER_HEIGHT_M = 0.400
CONTAINER_WALL_NAME = "container"  # a thesis builder's container mesh: "<wall name>.container"
ZHANG_SECTION_MARGIN_DIAMETERS = 3.0  # thesis 3.2.1: "three sphere diameters away from the bottom and top"
# Binary models: control region top = bed surface less this many of the largest diameters (our choice).
BED_SURFACE_MARGIN_DIAMETERS = 2.0
# Bed surface: median over xy columns (side = this many largest diameters) of the highest particle top.
SURFACE_COLUMN_DIAMETERS = 2.0
# Gauss–Legendre nodes per slice interval when a shell of the RDF's edge correction crosses an
# edge or corner of the region: its fraction inside to 2e-4 (8 nodes: 4e-4, 24: 4e-5; largest
# error over 2000 shells at a box corner against 64 nodes).
SHELL_FRACTION_NODES = 12
# A region covers a whole period along an axis when its faces lie within this fraction of the
# period of the domain's periodic faces (round-off of lengths read from decimal files).
PERIOD_SPAN_TOLERANCE = 1e-9


@dataclass(frozen=True)
class BoxRegion:
    """Axis-aligned box [lo, hi] (m)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    @property
    def volume(self) -> float:
        return float(np.prod(np.subtract(self.hi, self.lo)))

    @property
    def z_range(self) -> tuple[float, float]:
        return self.lo[2], self.hi[2]

    def contains(self, points: np.ndarray) -> np.ndarray:
        return np.all((points >= self.lo) & (points <= self.hi), axis=1)

    def distance_to_boundary(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from points inside to the nearest face (negative outside)."""
        return np.minimum(points - self.lo, np.subtract(self.hi, points)).min(axis=1)

    def sphere_volume_inside(self, centre: np.ndarray, radius: np.ndarray) -> np.ndarray:
        return cut.sphere_box_volume(centre, radius, self.lo, self.hi)

    def surface_fraction_inside(self, centre, shell_radius) -> np.ndarray:
        return cut.surface_fraction_in_box(centre, shell_radius, self.lo, self.hi, nodes=SHELL_FRACTION_NODES)

    def with_z(self, z0: float, z1: float) -> "BoxRegion":
        return BoxRegion((self.lo[0], self.lo[1], z0), (self.hi[0], self.hi[1], z1))

    def describe(self) -> str:
        return (f"box x∈[{self.lo[0]:.4g}, {self.hi[0]:.4g}] m, y∈[{self.lo[1]:.4g}, {self.hi[1]:.4g}] m, "
                f"z∈[{self.lo[2]:.4g}, {self.hi[2]:.4g}] m")


@dataclass(frozen=True)
class CylinderRegion:
    """Vertical cylinder of ``radius`` (m) around the axis through ``axis_xy``, z ∈ [z0, z1]."""

    axis_xy: tuple[float, float]
    radius: float
    z0: float
    z1: float

    @property
    def volume(self) -> float:
        return float(np.pi * self.radius**2 * (self.z1 - self.z0))

    @property
    def z_range(self) -> tuple[float, float]:
        return self.z0, self.z1

    def _offset(self, points):
        return np.linalg.norm(points[:, :2] - np.asarray(self.axis_xy), axis=1)

    def contains(self, points: np.ndarray) -> np.ndarray:
        return (self._offset(points) <= self.radius) & (points[:, 2] >= self.z0) & (points[:, 2] <= self.z1)

    def distance_to_boundary(self, points: np.ndarray) -> np.ndarray:
        return np.minimum.reduce([self.radius - self._offset(points), points[:, 2] - self.z0, self.z1 - points[:, 2]])

    def sphere_volume_inside(self, centre, radius) -> np.ndarray:
        return cut.sphere_cylinder_volume(centre, radius, self.axis_xy, self.radius, self.z0, self.z1)

    def surface_fraction_inside(self, centre, shell_radius) -> np.ndarray:
        return cut.surface_fraction_in_cylinder(centre, shell_radius, self.axis_xy, self.radius,
                                                self.z0, self.z1, nodes=SHELL_FRACTION_NODES)

    def with_z(self, z0: float, z1: float) -> "CylinderRegion":
        return CylinderRegion(self.axis_xy, self.radius, z0, z1)

    def describe(self) -> str:
        return (f"cylinder axis ({self.axis_xy[0]:.4g}, {self.axis_xy[1]:.4g}) m, radius {self.radius:.4g} m, "
                f"z∈[{self.z0:.4g}, {self.z1:.4g}] m")


Region = BoxRegion | CylinderRegion


def period_spanned_axes(region: Region, periodic: PeriodicBox | None) -> tuple[int, ...]:
    """The periodic axes along which ``region`` covers the whole period: there it has no faces, for
    what leaves through one face re-enters through the other (a box along x, y or z; a cylinder
    along z)."""
    if periodic is None:
        return ()
    if isinstance(region, BoxRegion):
        lo, hi = np.asarray(region.lo, float), np.asarray(region.hi, float)
    else:
        lo, hi = np.array([np.inf, np.inf, region.z0]), np.array([-np.inf, -np.inf, region.z1])
    slack = PERIOD_SPAN_TOLERANCE * periodic.period
    return tuple(axis for axis in periodic.axes
                 if lo[axis] <= periodic.lo[axis] + slack[axis] and hi[axis] >= periodic.hi[axis] - slack[axis])


def without_faces_along(region: Region, axes: tuple[int, ...], margin_m: float) -> Region:
    """``region`` with its faces along ``axes`` moved ``margin_m`` (m) outwards: out of reach of
    anything within ``margin_m`` of the region, so that shells and cells there meet no face (its
    volume is no longer the region's: use it for boundary distances, not for densities)."""
    if not axes:
        return region
    if isinstance(region, CylinderRegion):
        if set(axes) - {2}:
            raise ValueError(f"a cylinder region has no faces along {', '.join(AXIS_NAMES[a] for a in axes if a != 2)}"
                             " to open: it cannot cover a period across its axis")
        return region.with_z(region.z0 - margin_m, region.z1 + margin_m)
    lo, hi = np.array(region.lo, float), np.array(region.hi, float)
    for axis in axes:
        lo[axis] -= margin_m
        hi[axis] += margin_m
    return BoxRegion(tuple(map(float, lo)), tuple(map(float, hi)))


def clipped_to_period(region: Region, periodic: PeriodicBox | None) -> Region:
    """``region`` spanning exactly one period along each periodic axis of the domain (a box along
    x, y, z; a cylinder along z; a cylinder is left as it is across its axis, where no wall of a
    periodic domain can cross a face): the region a packing's whole periodic extent fills."""
    if periodic is None:
        return region
    if isinstance(region, CylinderRegion):
        return region.with_z(float(periodic.lo[2]), float(periodic.hi[2])) if 2 in periodic.axes else region
    lo, hi = np.array(region.lo, float), np.array(region.hi, float)
    for axis in periodic.axes:
        lo[axis], hi[axis] = periodic.lo[axis], periodic.hi[axis]
    return BoxRegion(tuple(map(float, lo)), tuple(map(float, hi)))


def bed_surface_height(packing: Packing, column_m: float | None = None) -> float:
    """Height (m) of the bed surface: the median, over square xy columns of side ``column_m``
    (default 2 × the largest diameter), of the highest particle top (z + r) in each column.

    The median ignores a few heaped columns, rattlers and empty corner columns; a column maximum
    (unlike a global percentile of all particle heights) does not depend on how the bed is mixed.
    """
    if packing.n == 0:
        return float("nan")
    column = column_m or SURFACE_COLUMN_DIAMETERS * 2.0 * float(packing.radius.max())
    tops = packing.position[:, 2] + packing.radius
    cells = np.floor(packing.position[:, :2] / column).astype(np.int64)
    _, inverse = np.unique(cells, axis=0, return_inverse=True)
    highest = np.full(inverse.max() + 1, -np.inf)
    np.maximum.at(highest, inverse.reshape(-1), tops)
    return float(np.median(highest))


def particle_extent_box(packing: Packing) -> BoxRegion:
    """The smallest box holding every sphere whole."""
    lo = (packing.position - packing.radius[:, None]).min(axis=0)
    hi = (packing.position + packing.radius[:, None]).max(axis=0)
    return BoxRegion(tuple(map(float, lo)), tuple(map(float, hi)))


def _thesis_scene(case_name: str) -> str | None:
    name = case_name.lower()
    return "zhang" if name.startswith("zhang") else "model" if name.startswith("model_") else None


def scene_container(case_name: str, mesh_walls=()) -> Region | None:
    """The container interior (floor to rim) of a thesis scene: measured on the run's container
    mesh when it holds one (so that a quick variant's smaller container is the one measured),
    else the shipped container; None for any other case. ``mesh_walls``: the run's
    :class:`~tdem.io.packing.StoredMesh` s."""
    scene = _thesis_scene(case_name)
    if scene is None:
        return None
    mesh = next((m for m in mesh_walls if m.name.split(".")[-1] == CONTAINER_WALL_NAME), None)
    if mesh is None:
        if scene == "zhang":
            return CylinderRegion((0.0, 0.0), ZHANG_CYLINDER_RADIUS_M, ZHANG_FLOOR_Z_M,
                                  ZHANG_FLOOR_Z_M + ZHANG_CYLINDER_HEIGHT_M)
        return BoxRegion((*THESIS_CONTAINER_MIN_XY_M, THESIS_CONTAINER_FLOOR_Z_M),
                         (*THESIS_CONTAINER_MAX_XY_M, THESIS_CONTAINER_FLOOR_Z_M + THESIS_CONTAINER_HEIGHT_M))
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    if scene == "zhang":
        axis = (lo[:2] + hi[:2]) / 2.0
        radius = float(np.linalg.norm(mesh.vertices[:, :2] - axis, axis=1).max())
        return CylinderRegion((float(axis[0]), float(axis[1])), radius, float(lo[2]), float(hi[2]))
    return BoxRegion(tuple(map(float, lo)), tuple(map(float, hi)))


def default_control_region(case_name: str, packing: Packing,
                           container: Region | None = None) -> tuple[Region, str]:
    """The control region for the global packing density, and a sentence saying how it was chosen.

    - ``model_A`` … ``model_F``: the container interior (shipped: x∈[0, 0.3], y∈[−0.1, 0.1] m) from
      the floor to the bed surface less 2 largest diameters.
    - ``zhang2001``: the container cylinder (shipped: radius 0.12 m) between 3 d above the floor
      and 3 d below the bed surface (thesis 3.2.1).
    - any other case: the box spanned by the particles in x and y, from the lowest particle bottom to
      the bed surface less 2 largest diameters.

    ``container``: the thesis scene's container interior (:func:`scene_container`; the shipped
    one if not given). Along a periodic side of the domain the region spans the whole period
    (:func:`clipped_to_period`).
    """
    d_max = 2.0 * float(packing.radius.max())
    surface = bed_surface_height(packing)
    scene = _thesis_scene(case_name)
    container = container or scene_container(case_name)
    if scene == "zhang":
        margin = ZHANG_SECTION_MARGIN_DIAMETERS * d_max
        region = container.with_z(container.z_range[0] + margin, surface - margin)
        why = (f"Zhang (2001) section: container cylinder, more than 3 d = {margin:.4g} m from the floor and "
               f"from the bed surface at {surface:.4g} m")
    elif scene == "model":
        top = surface - BED_SURFACE_MARGIN_DIAMETERS * d_max
        region = container.with_z(container.z_range[0], top)
        why = (f"container interior from the floor to the bed surface ({surface:.4g} m) less "
               f"{BED_SURFACE_MARGIN_DIAMETERS:g} largest diameters")
    else:
        extent = particle_extent_box(packing)
        top = surface - BED_SURFACE_MARGIN_DIAMETERS * d_max
        region = extent.with_z(extent.lo[2], top)
        why = (f"box spanned by the particles, from the lowest particle bottom to the bed surface "
               f"({surface:.4g} m) less {BED_SURFACE_MARGIN_DIAMETERS:g} largest diameters")
    if packing.periodic is not None:
        region = clipped_to_period(region, packing.periodic)
        why += f"; along the periodic {', '.join(packing.periodic.axis_names)}: the whole period"
    return region, why
