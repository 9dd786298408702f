"""A particle type's sizes: one diameter, or a distribution drawn with the case's seed.

``[[particle_type]] diameter`` is a number (m) or a table, every length in metres:

- ``{ distribution = "uniform", min, max }``
- ``{ distribution = "normal", mean, sd, min, max }`` — truncated to [min, max]
- ``{ distribution = "lognormal", median, sigma, min, max }`` — sigma of ln d, truncated
- ``{ distribution = "discrete", diameters = [...], fractions = [...] }``

each with ``by = "number"`` (default: the table is the distribution of particle counts) or
``"mass"`` (the distribution of mass: a diameter's number share is its mass share / d³, the
convention of a sieve analysis). Drawing by mass from a continuous law rejects each draw d from
the law with probability 1 − (d_min / d)³ (exact: the number density is the mass density / d³).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tdem.case.schema import CaseError, Key, _non_negative, _positive, _table

SIZE_DISTRIBUTIONS = ("uniform", "normal", "lognormal", "discrete")
SIZE_WEIGHTS = ("number", "mass")
# Fractions of a discrete distribution must sum to 1 within this (they are read from a decimal file).
FRACTION_SUM_TOLERANCE = 1e-9
# A truncated continuous law whose [min, max] holds less than this share of its probability is
# refused: its draws would come from a tail the law hardly describes (and rejection would crawl).
SMALLEST_KEPT_PROBABILITY = 1e-6
# Draws per batch of the truncation's (and, by mass, the weighting's) rejection loop: this many
# times the draws still wanted over the share a draw is kept with (a retry is rare), at least
# REJECTION_BATCH_MIN and at most REJECTION_BATCH_MAX (a law that keeps few draws loops instead).
REJECTION_BATCH_MARGIN = 1.2
REJECTION_BATCH_MIN = 16
REJECTION_BATCH_MAX = 1 << 16
# Points of the log-spaced grid on which a by-mass law's acceptance E[(min/d)³] is integrated.
ACCEPTANCE_GRID_POINTS = 2049

_COMMON = {"distribution": Key(SIZE_DISTRIBUTIONS), "by": Key(SIZE_WEIGHTS, "number")}
DISTRIBUTION_KEYS = {
    "uniform": {**_COMMON, "min": Key("float", check=_positive), "max": Key("float", check=_positive)},
    "normal": {**_COMMON, "mean": Key("float", check=_positive), "sd": Key("float", check=_positive),
               "min": Key("float", check=_positive), "max": Key("float", check=_positive)},
    "lognormal": {**_COMMON, "median": Key("float", check=_positive), "sigma": Key("float", check=_positive),
                  "min": Key("float", check=_positive), "max": Key("float", check=_positive)},
    "discrete": {**_COMMON, "diameters": Key("float_list"), "fractions": Key("float_list")},
}


@dataclass(frozen=True)
class SizeDistribution:
    """The diameters (m) a particle type draws. ``kind`` is ``fixed`` (one diameter) or one of
    :data:`SIZE_DISTRIBUTIONS`; ``parameters`` its keys (m, or 1 for sigma and fractions);
    ``smallest``/``largest`` the bounds any draw lies in (m)."""

    kind: str
    parameters: tuple  # ((key, value), ...) in the table's order
    by: str = "number"

    @classmethod
    def fixed(cls, diameter: float) -> "SizeDistribution":
        return cls("fixed", (("diameter", float(diameter)),))

    def __getitem__(self, key: str):
        return dict(self.parameters)[key]

    @property
    def is_fixed(self) -> bool:
        return self.kind == "fixed"

    @property
    def smallest(self) -> float:
        """The smallest diameter a draw can have, m."""
        if self.kind == "fixed":
            return self["diameter"]
        if self.kind == "discrete":
            return min(d for d, f in zip(self["diameters"], self["fractions"]) if f > 0.0)
        return self["min"]

    @property
    def largest(self) -> float:
        """The largest diameter a draw can have, m."""
        if self.kind == "fixed":
            return self["diameter"]
        if self.kind == "discrete":
            return max(d for d, f in zip(self["diameters"], self["fractions"]) if f > 0.0)
        return self["max"]

    def number_fractions(self) -> tuple[np.ndarray, np.ndarray]:
        """A discrete distribution's diameters (m) and their shares by number."""
        diameters, fractions = np.asarray(self["diameters"], float), np.asarray(self["fractions"], float)
        if self.by == "mass":
            fractions = fractions / diameters ** 3
        return diameters, fractions / fractions.sum()

    def draw(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` diameters (m), independent draws by number."""
        if self.kind == "fixed":
            return np.full(count, self["diameter"])
        if self.kind == "discrete":
            diameters, fractions = self.number_fractions()
            return diameters[rng.choice(len(diameters), size=count, p=fractions)]
        drawn = np.empty(0)
        while drawn.size < count:
            wanted = count - drawn.size
            batch_size = int(REJECTION_BATCH_MARGIN * wanted / (self._law_share() * self._acceptance())) + 1
            batch = self._law_draws(rng, min(REJECTION_BATCH_MAX, max(REJECTION_BATCH_MIN, batch_size)))
            batch = batch[(batch >= self["min"]) & (batch <= self["max"])]
            if self.by == "mass":
                batch = batch[rng.random(batch.size) < (self["min"] / batch) ** 3]
            drawn = np.concatenate([drawn, batch])
        return drawn[:count]

    def _law_draws(self, rng, count):
        if self.kind == "uniform":
            return rng.uniform(self["min"], self["max"], count)
        if self.kind == "normal":
            return rng.normal(self["mean"], self["sd"], count)
        return np.exp(rng.normal(math.log(self["median"]), self["sigma"], count))

    def _law_share(self) -> float:
        """The law's probability inside [min, max]."""
        low, high = self["min"], self["max"]
        if self.kind == "uniform":
            return 1.0
        if self.kind == "normal":
            return _normal_cdf((high - self["mean"]) / self["sd"]) - _normal_cdf((low - self["mean"]) / self["sd"])
        centre, sigma = math.log(self["median"]), self["sigma"]
        return _normal_cdf((math.log(high) - centre) / sigma) - _normal_cdf((math.log(low) - centre) / sigma)

    def _acceptance(self) -> float:
        """The share of the truncated law's draws that the by-mass weighting keeps, E[(min/d)³]
        (1 by number), integrated on a log grid of [min, max]."""
        if self.by != "mass":
            return 1.0
        diameters = np.geomspace(self["min"], self["max"], ACCEPTANCE_GRID_POINTS)
        if self.kind == "uniform":
            density = np.ones_like(diameters)
        elif self.kind == "normal":
            density = np.exp(-0.5 * ((diameters - self["mean"]) / self["sd"]) ** 2)
        else:
            density = np.exp(-0.5 * (np.log(diameters / self["median"]) / self["sigma"]) ** 2) / diameters
        kept = density * (self["min"] / diameters) ** 3
        widths = np.diff(diameters)  # the trapezoid rule, written out (numpy < 2 names it trapz)
        return float(np.sum(widths * (kept[1:] + kept[:-1])) / np.sum(widths * (density[1:] + density[:-1])))

    def as_case_value(self):
        """The ``diameter`` value a resolved case writes back: the number, or the table."""
        if self.kind == "fixed":
            return self["diameter"]
        return {"distribution": self.kind, **{key: value for key, value in self.parameters}, "by": self.by}


def _normal_cdf(x: float) -> float:
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


def size_distribution(file: str, where: str, value) -> SizeDistribution:
    """``diameter`` (``where`` names it) as a :class:`SizeDistribution`, every key checked."""
    if not isinstance(value, dict):
        return SizeDistribution.fixed(value)  # a number, checked > 0 by the schema
    kind = value.get("distribution")
    if kind not in SIZE_DISTRIBUTIONS:
        raise CaseError(file, f"{where}.distribution",
                        f"must be one of {', '.join(repr(k) for k in SIZE_DISTRIBUTIONS)}, got {kind!r}")
    table = _table(file, where, value, DISTRIBUTION_KEYS[kind])
    parameters = tuple((key, table[key]) for key in DISTRIBUTION_KEYS[kind] if key not in _COMMON)
    distribution = SizeDistribution(kind, parameters, table["by"])
    if kind == "discrete":
        _check_discrete(file, where, table)
    else:
        _check_bounds(file, where, distribution)
    return distribution


def _check_discrete(file, where, table):
    diameters, fractions = table["diameters"], table["fractions"]
    if len(diameters) != len(fractions):
        raise CaseError(file, f"{where}.fractions",
                        f"has {len(fractions)} entries but diameters has {len(diameters)}")
    for index, diameter in enumerate(diameters):
        if diameter <= 0.0:
            raise CaseError(file, f"{where}.diameters[{index}]", f"must be > 0 m, got {diameter!r}")
    for index, fraction in enumerate(fractions):
        reason = _non_negative(fraction)
        if reason:
            raise CaseError(file, f"{where}.fractions[{index}]", reason)
    if len(set(diameters)) != len(diameters):
        raise CaseError(file, f"{where}.diameters", "lists a diameter twice")
    if abs(sum(fractions) - 1.0) > FRACTION_SUM_TOLERANCE:
        raise CaseError(file, f"{where}.fractions", f"must sum to 1, got {sum(fractions)!r}")


def _check_bounds(file, where, distribution):
    low, high = distribution["min"], distribution["max"]
    if low >= high:
        raise CaseError(file, f"{where}.min", f"must be below max ({low!r} m >= {high!r} m)")
    share = distribution._law_share()
    if share < SMALLEST_KEPT_PROBABILITY:
        raise CaseError(file, where, f"[min, max] = [{low:g}, {high:g}] m keeps only {share:.3g} of the "
                        f"{distribution.kind} law's draws (< {SMALLEST_KEPT_PROBABILITY:g}): the truncation leaves the "
                        "tail empty; widen [min, max] or move the law into it")
