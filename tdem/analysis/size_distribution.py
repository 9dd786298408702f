"""The size distribution of what settled against what was asked: for each type whose case gives a
distribution, the sieve curve of its particles beside the one its distribution gives.

A sieve curve is the fraction by mass passing a diameter, F(d) = (mass of the particles of
diameter ≤ d) / (their whole mass); within one type (one density) a particle's mass is ∝ d³, so
no density enters. Asked curves:

- discrete: a step at each listed diameter, of its share by mass (given ``by = "mass"``, or the
  number share × d³ renormalised);
- a continuous law on [min, max]: F(d) = ∫_min^d m(x) dx / ∫_min^max m(x) dx, m the law's density
  of mass: the law's density itself when it is given by mass, its density × x³ when given by
  number (the convention of :mod:`tdem.case.sizes`). The integrals are taken piecewise by
  Gauss–Legendre quadrature over :data:`LAW_INTERVALS` intervals: to round-off for these smooth
  densities.

d10, d50, d90 are the diameters at which 10, 50 and 90 % of the mass passes (for a step curve
the smallest diameter at which F reaches the share), and ``max_passing_difference`` the largest
|F_settled − F_asked| over all diameters (the Kolmogorov–Smirnov distance by mass).
"""
from __future__ import annotations

import math

import numpy as np

from tdem.case.sizes import SizeDistribution
from tdem.io.packing import Packing

LAW_INTERVALS = 256  # intervals of [min, max] each integrated by Gauss–Legendre
LAW_GAUSS_NODES = 8
_GL_X, _GL_W = np.polynomial.legendre.leggauss(LAW_GAUSS_NODES)
CURVE_POINTS = 101  # diameters at which analysis.json holds a continuous law's curves
CHARACTERISTIC_SHARES = {"d10_m": 0.1, "d50_m": 0.5, "d90_m": 0.9}  # passing shares by mass
BISECTION_STEPS = 60  # halvings of [min, max] that find a law's diameter at a share (2⁻⁶⁰: round-off)


class StepCurve:
    """The sieve curve of diameters ``diameter_m`` (m) carrying masses ∝ ``weight``: a step of
    each one's share at its diameter."""

    def __init__(self, diameter_m, weight):
        order = np.argsort(diameter_m, kind="stable")
        self.diameter_m = np.asarray(diameter_m, float)[order]
        cumulative = np.cumsum(np.asarray(weight, float)[order])
        self.cumulative = cumulative / cumulative[-1]

    def passing(self, d_m, below: bool = False) -> np.ndarray:
        """F(d): the share by mass of diameters ≤ d (``below``: < d, the curve's left limit)."""
        count = np.searchsorted(self.diameter_m, d_m, side="left" if below else "right")
        return np.where(count > 0, self.cumulative[np.maximum(count - 1, 0)], 0.0)

    def diameter_at(self, share: float) -> float:
        """The smallest diameter (m) at which F reaches ``share``."""
        index = min(int(np.searchsorted(self.cumulative, share, side="left")), len(self.diameter_m) - 1)
        return float(self.diameter_m[index])

    @property
    def steps_m(self) -> np.ndarray:
        """The diameters (m) where the curve steps."""
        return np.unique(self.diameter_m)


def _law_density(sizes: SizeDistribution, x: np.ndarray) -> np.ndarray:
    """The continuous law's probability density at diameters x (m), up to a constant factor."""
    if sizes.kind == "uniform":
        return np.ones_like(x)
    if sizes.kind == "normal":
        return np.exp(-0.5 * ((x - sizes["mean"]) / sizes["sd"]) ** 2)
    return np.exp(-0.5 * ((np.log(x) - math.log(sizes["median"])) / sizes["sigma"]) ** 2) / x


class LawCurve:
    """The sieve curve of a continuous law (uniform, normal, lognormal) truncated to [min, max]."""

    def __init__(self, sizes: SizeDistribution):
        self.sizes = sizes
        self.grid_m = np.linspace(sizes["min"], sizes["max"], LAW_INTERVALS + 1)
        pieces = self._mass_between(self.grid_m[:-1], self.grid_m[1:])
        self.cumulative = np.concatenate([[0.0], np.cumsum(pieces)])

    def _mass_density(self, x: np.ndarray) -> np.ndarray:
        density = _law_density(self.sizes, x)
        return density if self.sizes.by == "mass" else density * x**3

    def _mass_between(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        half = 0.5 * (np.asarray(b, float) - a)
        x = (0.5 * (a + np.asarray(b, float)))[..., None] + half[..., None] * _GL_X
        return half * (self._mass_density(x) @ _GL_W)

    def passing(self, d_m, below: bool = False) -> np.ndarray:
        """F(d), the share by mass of diameters ≤ d (continuous: ``below`` changes nothing)."""
        d = np.clip(np.asarray(d_m, float), self.sizes["min"], self.sizes["max"])
        piece = np.clip(np.searchsorted(self.grid_m, d, side="right") - 1, 0, LAW_INTERVALS - 1)
        return (self.cumulative[piece] + self._mass_between(self.grid_m[piece], d)) / self.cumulative[-1]

    def diameter_at(self, share: float) -> float:
        """The diameter (m) at which F = ``share`` (bisection)."""
        low, high = self.sizes["min"], self.sizes["max"]
        for _ in range(BISECTION_STEPS):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if self.passing(middle) < share else (low, middle)
        return 0.5 * (low + high)

    @property
    def steps_m(self) -> np.ndarray:
        return np.zeros(0)


def asked_curve(sizes: SizeDistribution) -> StepCurve | LawCurve:
    """The sieve curve a type's size distribution asks for (a step curve for a discrete one)."""
    if sizes.kind == "discrete":
        diameters, number = sizes.number_fractions()
        return StepCurve(diameters, number * diameters**3)
    return LawCurve(sizes)


def settled_curve(diameter_m: np.ndarray) -> StepCurve:
    """The sieve curve of particles of these diameters (m), one density: mass ∝ d³."""
    diameter_m = np.asarray(diameter_m, float)
    return StepCurve(diameter_m, diameter_m**3)


def max_passing_difference(settled: StepCurve, asked: StepCurve | LawCurve) -> float:
    """sup over d of |F_settled(d) − F_asked(d)|: attained at a step of either curve, on one side
    of it (between steps one curve is constant and the other monotone)."""
    at = np.union1d(settled.steps_m, asked.steps_m)
    return float(max(np.abs(settled.passing(at, below) - asked.passing(at, below)).max() for below in (False, True)))


def _curve_diameters(sizes: SizeDistribution, settled: StepCurve) -> np.ndarray:
    """Where analysis.json gives both curves: every step of a discrete distribution and of what
    settled of it; :data:`CURVE_POINTS` diameters across a continuous law's [min, max]."""
    if sizes.kind == "discrete":
        return np.union1d(sizes["diameters"], settled.steps_m)
    return np.linspace(sizes["min"], sizes["max"], CURVE_POINTS)


def size_distribution_comparison(packing: Packing, type_sizes: dict[str, SizeDistribution]) -> dict:
    """For each present type with a size distribution: its sieve curves (settled and asked) at
    ``diameter_m``, d10/d50/d90 (m) of each and their largest difference (module docstring)."""
    out = {}
    for name in packing.present_types():
        sizes = type_sizes.get(name)
        if sizes is None or sizes.is_fixed:
            continue
        settled = settled_curve(2.0 * packing.radius[packing.mask_of(name)])
        asked = asked_curve(sizes)
        at = _curve_diameters(sizes, settled)
        out[name] = {"distribution": sizes.as_case_value(), "n_particles": int(packing.mask_of(name).sum()),
                     "diameter_m": at.tolist(),
                     "passing_by_mass": {"settled": settled.passing(at).tolist(), "asked": asked.passing(at).tolist()},
                     **{key: {"settled": settled.diameter_at(share), "asked": asked.diameter_at(share)}
                        for key, share in CHARACTERISTIC_SHARES.items()},
                     "max_passing_difference": max_passing_difference(settled, asked)}
    return out
