"""A domain's periodic sides (NumPy; SciPy only in the callers' k-d trees): the box, the minimum
image, wrapping, the frame for SciPy's periodic k-d tree and the image spheres that hold the
parts of spheres reaching across a periodic face. One owner for the insertion, the case's
checks, the LIGGGHTS import, the analysis and the renderer. Lengths in m.

Along a periodic axis of a :class:`PeriodicBox` two points are as far apart as their nearest
images (the minimum image). SciPy's ``cKDTree(boxsize=...)`` measures distances so along every
axis; along an axis that is not periodic the tree is given a box wider than the points' span by
twice the largest distance asked for, so that no image is ever within reach there and the
distances are the direct ones.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

AXIS_NAMES = "xyz"


@dataclass(frozen=True)
class PeriodicBox:
    """The periodic sides of a run's domain: the box ``lo``–``hi`` (m, the case's
    ``[simulation].domain_min``/``domain_max``) repeats along ``axes`` (0, 1, 2 for x, y, z), with
    period hi − lo (m) along each; along the other axes it is an ordinary bounded box. Positions
    along a periodic axis are stored wrapped into [lo, hi], and two spheres interact through
    their nearest images (the minimum image, exact while every period exceeds twice the widest
    contact distance)."""

    lo: np.ndarray
    hi: np.ndarray
    axes: tuple[int, ...]

    @property
    def period(self) -> np.ndarray:
        """The box's extent hi − lo along x, y, z (m): the period along each periodic axis."""
        return np.subtract(self.hi, self.lo)

    @property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(AXIS_NAMES[axis] for axis in self.axes)

    @property
    def mask(self) -> np.ndarray:
        """(3,) bool: True along the periodic axes."""
        mask = np.zeros(3, dtype=bool)
        mask[list(self.axes)] = True
        return mask

    def minimum_image(self, separation: np.ndarray) -> np.ndarray:
        """Separations (…, 3) in m, each periodic component moved by whole periods into
        [−L/2, L/2]: the separation of the nearest images."""
        separation = np.asarray(separation, dtype=float)
        return separation - np.where(self.mask, self.period * np.round(separation / self.period), 0.0)

    def wrap(self, points: np.ndarray) -> np.ndarray:
        """``points`` (m) brought into the box along the periodic axes (the others as they are)."""
        points = np.asarray(points, dtype=float)
        return np.where(self.mask, self.lo + np.mod(points - self.lo, self.period), points)

    def describe(self) -> str:
        return ", ".join(f"{AXIS_NAMES[axis]} (period {self.period[axis]:.4g} m from {self.lo[axis]:.4g} m)"
                         for axis in self.axes)


@dataclass(frozen=True)
class TreeFrame:
    """How points enter a k-d tree: shifted by ``origin`` (m) and, where ``boxsize`` (m, per axis)
    is given, wrapped into [0, boxsize) (``boxsize`` None: a plain tree, the points as they are)."""

    origin: np.ndarray
    boxsize: np.ndarray | None

    def coordinates(self, points: np.ndarray) -> np.ndarray:
        """The points (N, 3) in the tree's frame (m)."""
        if self.boxsize is None:
            return points
        shifted = np.mod(np.asarray(points, float) - self.origin, self.boxsize)
        return np.where(shifted >= self.boxsize, 0.0, shifted)  # round-off of mod can give the box size itself


def tree_frame(points: np.ndarray, periodic: PeriodicBox | None, reach_m: float,
               axes: tuple[int, ...] | None = None) -> TreeFrame:
    """The frame in which a k-d tree of ``points`` (N, 3; every point any tree of this frame will
    hold) measures distances up to ``reach_m`` (m) by the minimum image along the periodic axes
    ``axes`` (default: all of ``periodic``'s) and directly along the others."""
    axes = (periodic.axes if axes is None else tuple(axes)) if periodic is not None else ()
    if not axes:
        return TreeFrame(np.zeros(3), None)
    points = np.asarray(points, float).reshape(-1, 3)
    low = points.min(axis=0) if len(points) else np.zeros(3)
    span = np.ptp(points, axis=0) if len(points) else np.zeros(3)
    # away from the periodic axes: the images lie 2 reach beyond the farthest point, out of reach
    boxsize = span + 2.0 * reach_m
    boxsize = np.where(boxsize > 0, boxsize, 1.0)  # a single point and no reach: any positive box
    origin = low.copy()
    for axis in axes:
        origin[axis], boxsize[axis] = periodic.lo[axis], periodic.period[axis]
    return TreeFrame(origin, boxsize)


def periodic_images(position: np.ndarray, radius: np.ndarray, periodic: PeriodicBox | None,
                    axes: tuple[int, ...] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The spheres (centres (N, 3), radii (N,), m) with the images of those reaching across a
    periodic face along ``axes`` (default: all of ``periodic``'s): a sphere within r of the low
    face along an axis also appears one period up, within r of the high face one period down, and
    within r of the faces of an edge or a corner along each combination of those axes. Returns
    (centres, radii, index of each one's original), the originals first. The centres are taken
    wrapped into the period (as run.h5 stores them) and the spheres narrower than half a period
    (one image per side)."""
    position = np.asarray(position, float).reshape(-1, 3)
    radius = np.asarray(radius, float).reshape(-1)
    original = np.arange(len(radius))
    axes = (periodic.axes if axes is None else tuple(axes)) if periodic is not None else ()
    if not axes or len(radius) == 0:
        return position, radius, original
    lo, hi = np.asarray(periodic.lo, float), np.asarray(periodic.hi, float)
    # +1: the image one period up (the sphere reaches across the low face), −1: one period down
    reaches = {+1: position - lo < radius[:, None], -1: hi - position < radius[:, None]}
    centres, radii, index = [position], [radius], [original]
    for shifts in product((-1, 0, 1), repeat=len(axes)):
        if not any(shifts):
            continue
        needed = np.ones(len(radius), dtype=bool)
        offset = np.zeros(3)
        for axis, shift in zip(axes, shifts):
            if shift:
                needed &= reaches[shift][:, axis]
                offset[axis] = shift * periodic.period[axis]
        centres.append(position[needed] + offset)
        radii.append(radius[needed])
        index.append(original[needed])
    return np.concatenate(centres), np.concatenate(radii), np.concatenate(index)
