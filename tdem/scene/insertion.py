"""Rate-based insertion: particles placed at seeded random positions inside a region, never
overlapping existing particles, each other or walls (host side, NumPy/SciPy).

A stream falls due one particle every 1/rate from its start. Each particle gets at most
:data:`MAX_ATTEMPTS_PER_PARTICLE` random positions; when one of them finds no room, the region is
crowded, and the ``[[insertion]]`` block's ``shortfall`` rule says what happens to the particles
that were due:

- ``"make_up"`` (tdem's default): they are a *deficit*, placed as soon as there is room (the next
  try one period later) and reported; the stream owes min(count, ⌊rate · (t − start)⌋) particles
  at time t and keeps its rate as far as the region allows.
- ``"skip"`` (LIGGGHTS' ``fix insert``: an event's particles that fail are not inserted later):
  they are left out, the stream goes on at its stated rate until ``count`` are in, and so lasts
  longer. In a region too small for the rate the two deliver the stream at different rates, and
  the order in which the sizes arrive downstream differs (docs/reproduce/README.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tdem.case.periodic import PeriodicBox, tree_frame
from tdem.case.wall_mesh import closest_points_on_triangles

# Random positions tried for one particle; if none fits, the rest of the stream's due particles
# wait for the next insertion (the region is crowded).
MAX_ATTEMPTS_PER_PARTICLE = 50
# Random positions drawn and tested at once.
CANDIDATE_BATCH = 64
# The random stream of a size distribution's draws is seeded [seed, stream index, this]: apart
# from the positions' stream [seed, stream index]: a one-size stream draws the positions it drew before.
SIZE_STREAM = 1


@dataclass
class Stream:
    """One [[insertion]] block and how far it has got."""

    type_index: int
    radius: float  # m: the particle to be placed next (with a size distribution, drawn once per particle)
    region: dict
    rate: float  # particles/s
    count: int
    velocity: np.ndarray  # m/s
    start: float  # s
    rng: np.random.Generator
    make_up: bool = True  # shortfall rule: True "make_up", False "skip"
    inserted: int = 0
    deficit: int = 0  # owed but not placed at the last attempt ("make_up")
    skipped: int = 0  # fell due, found no room and left out for good ("skip")
    failed_attempts: int = field(default=0)
    retry_after: float = 0.0  # s: after a deficit, the next attempt waits one period 1/rate
    completed_at: float | None = None  # s: when the last particle was placed
    sizes: object = None  # the type's tdem.case.sizes.SizeDistribution when it is not one diameter
    size_rng: np.random.Generator | None = None
    largest_radius: float = 0.0  # m: the largest this stream can draw
    periodic: np.ndarray | None = None  # (3,) bool: the domain's periodic axes, along which the region wraps

    def __post_init__(self):
        self.largest_radius = max(self.largest_radius, self.radius)

    def next_size(self):
        """The particle just placed is in: draw the next one's radius (a size distribution)."""
        if self.sizes is not None:
            self.radius = 0.5 * float(self.sizes.draw(self.size_rng, 1)[0])

    def delivered_rate(self) -> float | None:
        """Particles/s the stream delivered from its start to its last particle (None until it
        is complete): its stated rate unless its region was crowded."""
        if self.completed_at is None or self.completed_at <= self.start:
            return None
        return self.count / (self.completed_at - self.start)

    def owed(self, time: float) -> int:
        """Particles this stream should have inserted by ``time`` (s): those fallen due, less
        the ones skipped, at most ``count``."""
        if time < self.start:
            return 0
        return min(self.count, int(math.floor(self.rate * (time - self.start) + 1e-9)) - self.skipped)

    def next_time(self) -> float:
        """When the next particle falls due (s); inf when the stream is complete."""
        if self.inserted >= self.count:
            return math.inf
        return max(self.start + (self.inserted + self.skipped + 1) / self.rate, self.retry_after)

    def candidates(self, number: int) -> np.ndarray:
        """Random centres that keep the whole sphere inside the region where it is wide enough
        (otherwise on the region's mid-plane along that axis); along a periodic axis anywhere in
        a box region (its positions wrap)."""
        region, radius = self.region, self.radius
        if "box_min" in region:
            low, high = np.asarray(region["box_min"]), np.asarray(region["box_max"])
            low_inner, high_inner = low + radius, high - radius
            if self.periodic is not None:  # a periodic face is no wall: centres anywhere along it
                low_inner = np.where(self.periodic, low, low_inner)
                high_inner = np.where(self.periodic, high, high_inner)
            middle = 0.5 * (low + high)
            low_inner = np.where(low_inner <= high_inner, low_inner, middle)
            high_inner = np.where(low_inner <= high_inner, high_inner, middle)
            return self.rng.uniform(low_inner, high_inner, size=(number, 3))
        centre = np.asarray(region["axis_point"])
        reach = max(region["radius"] - radius, 0.0)
        distance = reach * np.sqrt(self.rng.uniform(0.0, 1.0, number))
        angle = self.rng.uniform(0.0, 2.0 * math.pi, number)
        bottom, top = centre[2] + radius, centre[2] + region["height"] - radius
        if top < bottom:
            bottom = top = centre[2] + 0.5 * region["height"]
        heights = self.rng.uniform(bottom, top, number)
        return np.stack([centre[0] + distance * np.cos(angle), centre[1] + distance * np.sin(angle), heights], axis=1)


def closest_points_on_triangles_grid(points, corners):
    """Closest point of each triangle (T, 3, 3) to each of ``points`` (C, 3): (C, T, 3)."""
    points = np.asarray(points, dtype=np.float64)[:, None, :]
    return closest_points_on_triangles(points, corners[None, :, 0], corners[None, :, 1], corners[None, :, 2])[0]


class Inserter:
    """All insertion streams of a scene; places particles for :class:`tdem.run.simulation.Simulation`."""

    def __init__(self, scene, triangle_corners: np.ndarray | None):
        case = scene.case
        seed = case.simulation["seed"]
        self.streams = []
        for index, insertion in enumerate(case.insertions):
            type_index = scene.type_names.index(insertion.particle_type)
            sizes = scene.type_sizes[type_index]
            stream = Stream(type_index, float(scene.type_radius[type_index]), insertion.region, insertion.rate,
                            insertion.count, np.asarray(insertion.velocity, float), insertion.start,
                            np.random.default_rng([seed, index]), make_up=insertion.shortfall == "make_up",
                            largest_radius=0.5 * sizes.largest)
            if not sizes.is_fixed:
                stream.sizes, stream.size_rng = sizes, np.random.default_rng([seed, index, SIZE_STREAM])
                stream.next_size()
            self.streams.append(stream)
        self.scene = scene
        self.triangle_corners = triangle_corners if triangle_corners is not None else np.zeros((0, 3, 3))
        self.images = (PeriodicBox(scene.domain_min, scene.domain_max, scene.periodic_axes)
                       if scene.periodic_axes else None)
        # one frame for the periodic k-d trees of the scene and of the candidates (both in the domain)
        self.tree_frame = (tree_frame(np.stack([scene.domain_min, scene.domain_max]), self.images,
                                      float(np.max(scene.period))) if self.images is not None else None)
        for stream in self.streams:
            stream.periodic = self.images.mask if self.images is not None else None

    @property
    def total(self) -> int:
        return sum(stream.count for stream in self.streams)

    @property
    def finished(self) -> bool:
        return all(stream.inserted >= stream.count for stream in self.streams)

    @property
    def deficit(self) -> int:
        return sum(stream.deficit for stream in self.streams)

    def next_time(self) -> float:
        return min((stream.next_time() for stream in self.streams), default=math.inf)

    def _clear(self, centres, radius, tree, tree_radii, nearby_triangles) -> np.ndarray:
        """Which candidate centres (C, 3) keep a sphere of ``radius`` (m) off the particles
        already in the scene and off every wall."""
        clear = np.ones(len(centres), dtype=bool)
        if tree is not None:
            query = self._tree(centres)
            pairs = query.sparse_distance_matrix(tree, radius + tree_radii.max(), output_type="ndarray")
            touching = pairs["v"] < radius + tree_radii[pairs["j"]]
            clear[pairs["i"][touching]] = False
        if self.scene.n_plane_walls:
            clear &= np.all(self.scene.plane_distances(centres) >= radius, axis=1)
        if len(nearby_triangles):
            # a sphere touches the mesh iff its closest surface point (always one of its mesh
            # contacts, tdem.case.wall_mesh.mesh_contacts) is nearer than its radius
            offsets = closest_points_on_triangles_grid(centres, nearby_triangles) - centres[:, None, :]
            clear &= np.all(np.sum(offsets * offsets, axis=-1) >= radius * radius, axis=1)
        return clear

    def place(self, time: float, positions: np.ndarray, radii: np.ndarray):
        """Particles due by ``time`` (s) that fit: returns (type, position, velocity, radius) arrays.
        Candidates are tested in batches against the scene and the walls at once; the ones that
        pass are then accepted in order unless they touch one accepted before them."""
        from scipy.spatial import cKDTree  # here: SciPy takes 0.6 s to import, and scenes without insertion need none

        placed_types, placed_positions, placed_velocities, placed_radii = [], [], [], []
        for stream in self.streams:
            wanted = stream.owed(time) - stream.inserted
            if wanted <= 0:
                continue
            largest = stream.largest_radius
            low, high = self._region_bounds(stream)
            reach = largest + (radii.max() if len(radii) else largest)
            if self.images is not None:  # a region may wrap round a periodic axis: every particle is near
                near = np.ones(len(positions), dtype=bool)
                tree = self._tree(positions) if len(positions) else None
            else:
                near = (np.all((positions >= low - reach) & (positions <= high + reach), axis=1)
                        if len(positions) else [])
                tree = cKDTree(positions[near]) if np.any(near) else None
            near_radii = radii[near] if np.any(near) else None
            nearby_triangles = self._triangles_near(low - largest, high + largest)
            placed_now = 0
            attempts = 0
            misses = 0  # candidates rejected since the last one placed
            while placed_now < wanted and misses < MAX_ATTEMPTS_PER_PARTICLE:
                radius = stream.radius
                batch = stream.candidates(min(CANDIDATE_BATCH, MAX_ATTEMPTS_PER_PARTICLE - misses))
                if self.images is not None:
                    batch = self.images.wrap(batch)
                clear = self._clear(batch, radius, tree, near_radii, nearby_triangles)
                for centre, fits in zip(batch, clear):
                    attempts += 1
                    if fits and placed_positions:
                        offsets = np.asarray(placed_positions) - centre
                        if self.images is not None:
                            offsets = self.images.minimum_image(offsets)
                        fits = not np.any(np.sum(offsets * offsets, axis=1)
                                          < (radius + np.asarray(placed_radii)) ** 2)
                    if not fits:
                        misses += 1
                        continue
                    misses = 0
                    placed_types.append(stream.type_index)
                    placed_positions.append(centre)
                    placed_velocities.append(stream.velocity)
                    placed_radii.append(radius)
                    placed_now += 1
                    stream.next_size()
                    if placed_now == wanted or stream.radius != radius:
                        break  # (a new size: the batch was drawn and tested for the last one)
            stream.inserted += placed_now
            if stream.inserted >= stream.count and placed_now:
                stream.completed_at = time
            if stream.make_up:
                stream.deficit = wanted - placed_now
                if stream.deficit:
                    stream.retry_after = time + 1.0 / stream.rate
            else:
                stream.skipped += wanted - placed_now
            stream.failed_attempts += attempts - placed_now
        as_array = lambda values, shape: np.asarray(values, dtype=np.float64).reshape(shape)
        return (np.asarray(placed_types, dtype=np.int32), as_array(placed_positions, (-1, 3)),
                as_array(placed_velocities, (-1, 3)), as_array(placed_radii, (-1,)))

    def _tree(self, points):
        """A k-d tree of ``points`` (m): by the minimum image in a periodic scene."""
        from scipy.spatial import cKDTree

        if self.tree_frame is None:
            return cKDTree(points)
        return cKDTree(self.tree_frame.coordinates(points), boxsize=self.tree_frame.boxsize)

    @staticmethod
    def _region_bounds(stream):
        region = stream.region
        if "box_min" in region:
            return np.asarray(region["box_min"]), np.asarray(region["box_max"])
        centre, reach = np.asarray(region["axis_point"]), region["radius"]
        return (centre - [reach, reach, 0.0], centre + [reach, reach, region["height"]])

    def _triangles_near(self, low, high):
        if not len(self.triangle_corners):
            return self.triangle_corners
        corners = self.triangle_corners
        overlaps = np.all((corners.max(axis=1) >= low) & (corners.min(axis=1) <= high), axis=1)
        return corners[overlaps]
