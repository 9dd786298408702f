"""Particle colours: by type (a fixed palette) or by a quantity on a colour map (speed in m/s,
height in m, diameter in m, coordination number CN), with the legend that explains them.

Colours are RGB in [0, 1] as they appear in the image (sRGB, no gamma conversion).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

COLOR_KEYS = ("type", "speed", "height", "diameter", "cn")

#: Per-type colours (Okabe & Ito 2008, a palette that colour-blind readers can tell apart):
#: blue, vermilion, bluish green, yellow, sky blue, reddish purple, orange, black.
TYPE_PALETTE = np.array([
    (0.000, 0.447, 0.698),
    (0.835, 0.369, 0.000),
    (0.000, 0.620, 0.451),
    (0.941, 0.894, 0.259),
    (0.337, 0.706, 0.914),
    (0.800, 0.475, 0.655),
    (0.902, 0.624, 0.000),
    (0.200, 0.200, 0.200),
])
#: The colour map of the continuous quantities (matplotlib's perceptually uniform map).
CONTINUOUS_COLORMAP = "viridis"
#: CN colour range: 0 to the kissing number of equal spheres.
CN_RANGE = (0.0, 12.0)
#: Samples of the colour map's lookup table.
COLORMAP_SAMPLES = 256


@dataclass(frozen=True)
class Legend:
    """What the colours mean: ``entries`` (label, rgb) for types, or a colour bar from ``low``
    to ``high`` in ``unit`` for a quantity."""

    title: str
    entries: tuple = ()
    colormap: str = ""
    low: float = 0.0
    high: float = 1.0
    unit: str = ""

    @property
    def is_colorbar(self) -> bool:
        return bool(self.colormap)


def type_colour(type_id: int) -> np.ndarray:
    """The colour of particle type ``type_id`` (the palette repeats after 8 types)."""
    return TYPE_PALETTE[int(type_id) % len(TYPE_PALETTE)]


def colormap_table(name: str = CONTINUOUS_COLORMAP) -> np.ndarray:
    """(COLORMAP_SAMPLES, 3) RGB lookup table of a matplotlib colour map."""
    import matplotlib

    return np.asarray(matplotlib.colormaps[name](np.linspace(0.0, 1.0, COLORMAP_SAMPLES))[:, :3])


def map_values(values: np.ndarray, low: float, high: float, name: str = CONTINUOUS_COLORMAP) -> np.ndarray:
    """Values → (N, 3) colours; values outside [low, high] get the end colours."""
    table = colormap_table(name)
    span = high - low if high > low else 1.0
    index = np.clip((np.asarray(values, dtype=np.float64) - low) / span, 0.0, 1.0) * (COLORMAP_SAMPLES - 1)
    return table[np.rint(index).astype(np.int64)]


def coordination_numbers(position: np.ndarray, radius: np.ndarray, tolerance: float = 0.0,
                         periodic=None) -> np.ndarray:
    """Number of spheres each sphere touches (|x_i − x_j| ≤ (r_i + r_j)(1 + tolerance); along
    the periodic axes of ``periodic``, a :class:`tdem.io.packing.PeriodicBox`, |x_i − x_j| is
    the nearest images' distance), with :mod:`tdem.analysis` where it is installed, else (no
    periodic sides) a SciPy k-d tree."""
    position = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    radius = np.asarray(radius, dtype=np.float64).reshape(-1)
    try:
        from tdem.analysis.contacts import contact_pairs, contacts_per_particle

        return contacts_per_particle(len(radius), contact_pairs(position, radius, tolerance, periodic=periodic))
    except ImportError:
        if periodic is not None:
            raise
        from scipy.spatial import cKDTree

        if len(radius) < 2:
            return np.zeros(len(radius), dtype=np.int64)
        pairs = cKDTree(position).query_pairs(2.0 * radius.max() * (1.0 + tolerance), output_type="ndarray")
        gap = np.linalg.norm(position[pairs[:, 0]] - position[pairs[:, 1]], axis=1)
        pairs = pairs[gap <= (radius[pairs[:, 0]] + radius[pairs[:, 1]]) * (1.0 + tolerance)]
        return np.bincount(pairs.reshape(-1), minlength=len(radius))


def particle_values(frame, key: str, periodic=None) -> np.ndarray:
    """The quantity ``key`` per particle: speed (m/s), height z (m), diameter (m) or CN (with
    the contacts across the periodic faces of ``periodic``, a :class:`tdem.io.packing.PeriodicBox`)."""
    if key == "speed":
        return np.linalg.norm(frame.velocity, axis=1)
    if key == "height":
        return frame.position[:, 2].copy()
    if key == "diameter":
        return 2.0 * frame.radius
    if key == "cn":
        return coordination_numbers(frame.position, frame.radius, periodic=periodic).astype(np.float64)
    raise ValueError(f"unknown colour key {key!r}; known: {', '.join(COLOR_KEYS)}")


def particle_colours(frame, key: str, types, value_range: tuple | None = None, periodic=None):
    """Colours (N, 3) float32 of the particles of ``frame`` and their :class:`Legend`.

    ``types`` is a :class:`tdem.render.scene.TypeTable`; ``value_range`` (low, high) fixes the
    colour bar of a quantity (so the frames of a video agree); by default it is the frame's own
    range (CN: 0–12). ``periodic`` (a :class:`tdem.io.packing.PeriodicBox`, or None) is the
    scene's periodic sides, across which CN counts contacts."""
    if key not in COLOR_KEYS:
        raise ValueError(f"unknown colour key {key!r}; known: {', '.join(COLOR_KEYS)}")
    if key == "type":
        colours = TYPE_PALETTE[np.asarray(frame.type, dtype=np.int64) % len(TYPE_PALETTE)]
        # every type of the table, and any other id the frame holds
        present = sorted({int(t) for t in np.unique(frame.type)} | set(range(len(types.names))))
        entries = tuple((_type_label(types, t), tuple(type_colour(t))) for t in present)
        return colours.astype(np.float32), Legend("particle type", entries=entries)
    values = particle_values(frame, key, periodic)
    if value_range is None:
        if key == "cn":
            value_range = CN_RANGE
        elif len(values):
            value_range = (float(values.min()), float(values.max()))
        else:
            value_range = (0.0, 1.0)
    low, high = value_range
    titles = {"speed": ("speed", "m/s"), "height": ("height z", "m"), "diameter": ("diameter", "m"),
              "cn": ("coordination number", "")}
    title, unit = titles[key]
    legend = Legend(title, colormap=CONTINUOUS_COLORMAP, low=float(low), high=float(high), unit=unit)
    return map_values(values, low, high).astype(np.float32), legend


#: Millimetres per metre (the legend gives diameters in mm).
MM_PER_M = 1e3


def _type_label(types, type_id: int) -> str:
    """A type's name and its diameter, or the range of its diameters, in mm."""
    name = types.name(type_id)
    if 0 <= type_id < len(types.diameters):
        smallest, largest = types.sizes(type_id)
        if smallest < largest:
            return f"{name} (d = {smallest * MM_PER_M:g}–{largest * MM_PER_M:g} mm)"
        return f"{name} (d = {largest * MM_PER_M:g} mm)"
    return name
