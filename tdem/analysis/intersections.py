"""Exact plane-section geometry of spheres cut by boxes and vertical cylinders.

A sphere ∩ region volume (m³) is ∫ A(z) dz over the sphere's slices, where A(z) is the area of the
slice disc (radius ρ(z) = √(R² − z²)) inside the region's cross-section, computed in closed form.
A(z) is smooth between the heights where ρ(z) meets an edge, a corner or the cylinder wall; the
integral is taken piecewise between those heights with Gauss–Legendre quadrature, so it converges
to round-off (tested against the spherical-cap formula and sphere ∩ coaxial cylinder).

A sphere that reaches no edge of a box (no wall of a cylinder) is cut by planes only, in disjoint
caps: its part inside is the whole less one spherical cap per plane, in closed form (the common case:
spheres cut by one face or by a thin slab's two faces skip the quadrature).

The same slicing gives the fraction of a sphere *surface* inside a region: by Archimedes' hat-box
theorem the surface area between two heights is 2πR Δz, so the fraction is the z-average of the
fraction of each slice *circle's* arc inside the cross-section (used by the RDF edge correction).
"""
from __future__ import annotations

import numpy as np

GAUSS_NODES = 24
_GL_X, _GL_W = np.polynomial.legendre.leggauss(GAUSS_NODES)


def _disc_quadrant_area(rho, a, b):
    """Area of {u ≤ a, v ≤ b} inside the disc u² + v² ≤ ρ² (all arrays broadcast)."""
    rho = np.asarray(rho, dtype=float)
    safe = np.where(rho > 0, rho, 1.0)

    def s_int(x):  # ∫_{-ρ}^{x} √(ρ² − t²) dt, x clipped to [-ρ, ρ]
        x = np.clip(x, -rho, rho)
        return 0.5 * (x * np.sqrt(np.maximum(rho**2 - x**2, 0.0))
                      + rho**2 * np.arcsin(np.clip(x / safe, -1, 1))) + 0.25 * np.pi * rho**2

    bb = np.clip(b, -rho, rho)
    c = np.sqrt(np.maximum(rho**2 - bb**2, 0.0))
    x = np.clip(a, -rho, rho)
    s_x, s_mc, s_c = s_int(x), s_int(-c), s_int(c)
    low = x <= -c
    mid = (x > -c) & (x <= c)
    # b ≥ 0: full chord 2s outside |u| ≤ c, b + s inside; b < 0: nothing outside, b + s inside.
    upper = np.where(low, 2 * s_x,
                     np.where(mid, 2 * s_mc + bb * (x + c) + s_x - s_mc,
                              2 * s_mc + 2 * bb * c + s_c - s_mc + 2 * (s_x - s_c)))
    lower = np.where(low, 0.0, np.where(mid, bb * (x + c) + s_x - s_mc, 2 * bb * c + s_c - s_mc))
    area = np.where(bb >= 0, upper, lower)
    return np.where(rho > 0, area, 0.0)


def disc_rectangle_area(rho, cx, cy, x0, x1, y0, y1):
    """Area (m²) of the disc of radius ρ centred (cx, cy) inside the rectangle [x0,x1]×[y0,y1]."""
    def g(a, b):
        return _disc_quadrant_area(rho, a - cx, b - cy)
    return np.maximum(g(x1, y1) - g(x0, y1) - g(x1, y0) + g(x0, y0), 0.0)


def disc_disc_area(rho, offset, big_radius):
    """Area (m²) of a disc of radius ρ, centre at distance ``offset`` from the centre of a disc of
    radius ``big_radius``, inside that disc (the circle–circle lens)."""
    rho, d, R = np.broadcast_arrays(np.asarray(rho, float), np.asarray(offset, float),
                                    np.asarray(big_radius, float))
    area = np.zeros(rho.shape)
    inside = d + rho <= R
    contains = d + R <= rho
    apart = d >= rho + R
    area = np.where(inside, np.pi * rho**2, area)
    area = np.where(contains & ~inside, np.pi * R**2, area)
    lens = ~(inside | contains | apart)
    with np.errstate(divide="ignore", invalid="ignore"):
        ca = np.clip((d**2 + rho**2 - R**2) / (2 * d * rho), -1, 1)
        cb = np.clip((d**2 + R**2 - rho**2) / (2 * d * R), -1, 1)
        k = np.sqrt(np.maximum((-d + rho + R) * (d + rho - R) * (d - rho + R) * (d + rho + R), 0.0))
        lens_area = rho**2 * np.arccos(ca) + R**2 * np.arccos(cb) - 0.5 * k
    return np.where(lens, lens_area, area)


def circle_rectangle_arc_fraction(rho, cx, cy, x0, x1, y0, y1):
    """Fraction of the circle of radius ρ centred (cx, cy) that lies inside [x0,x1]×[y0,y1].

    Each rectangle side cuts out an arc centred on one of the directions 0, π/2, π, 3π/2 with
    half-width α = arccos(distance/ρ). Inside each quarter of the circle every such arc is anchored
    at one end of the quarter, so the excluded measure in a quarter is min(π/2, A + B).
    """
    rho = np.asarray(rho, dtype=float)
    safe = np.where(rho > 0, rho, 1.0)

    def half_width(distance):  # distance from centre to the side, positive when the centre is inside
        return np.arccos(np.clip(distance / safe, -1.0, 1.0))

    ax1, ax0 = half_width(x1 - cx), half_width(cx - x0)
    ay1, ay0 = half_width(y1 - cy), half_width(cy - y0)
    q = 0.5 * np.pi
    excluded = 0.0
    # quarter [0, π/2] is bounded by directions +x (side x1) and +y (side y1), etc.
    for a_start, a_across_start, a_end, a_across_end in (
            (ax1, ay0, ay1, ax0), (ay1, ax1, ax0, ay0), (ax0, ay1, ay0, ax1), (ay0, ax0, ax1, ay1)):
        a = np.maximum(a_start, a_across_start - q)
        b = np.maximum(a_end, a_across_end - q)
        excluded = excluded + np.minimum(q, np.clip(a, 0, q) + np.clip(b, 0, q))
    inside_point = (cx >= x0) & (cx <= x1) & (cy >= y0) & (cy <= y1)
    frac = 1.0 - excluded / (2 * np.pi)
    return np.where(rho > 0, frac, inside_point.astype(float))


def circle_disc_arc_fraction(rho, offset, big_radius):
    """Fraction of a circle of radius ρ (centre at ``offset`` from the axis) inside a disc of radius
    ``big_radius``: a point at angle ψ from the direction to the axis is inside when
    offset² + ρ² − 2 offset ρ cos ψ ≤ R²."""
    rho, d, R = np.broadcast_arrays(np.asarray(rho, float), np.asarray(offset, float),
                                    np.asarray(big_radius, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_limit = (d**2 + rho**2 - R**2) / (2 * d * rho)
    frac = np.arccos(np.clip(cos_limit, -1.0, 1.0)) / np.pi
    degenerate = (d * rho) == 0
    return np.where(degenerate, (np.maximum(d, rho) <= R).astype(float), frac)


def _integrate_slices(slice_area, centre_z, radius, z0, z1, breaks_rho, nodes: int = GAUSS_NODES):
    """∫ slice_area(i, ρ(z), z) over the part of each sphere between z0 and z1.

    ``breaks_rho`` (N, K): slice radii at which A(z) has a kink; they map to heights ±√(R² − ρ²).
    """
    zc = np.asarray(centre_z, float)
    R = np.asarray(radius, float)
    lo = np.clip(z0 - zc, -R, R)
    hi = np.clip(z1 - zc, -R, R)
    rb = np.clip(breaks_rho, 0.0, R[:, None])
    hb = np.sqrt(np.maximum(R[:, None] ** 2 - rb**2, 0.0))
    knots = np.concatenate([lo[:, None], hi[:, None], hb, -hb], axis=1)
    knots = np.sort(np.clip(knots, lo[:, None], hi[:, None]), axis=1)  # (N, M)
    a, b = knots[:, :-1], knots[:, 1:]
    half = 0.5 * (b - a)
    gl_x, gl_w = (_GL_X, _GL_W) if nodes == GAUSS_NODES else np.polynomial.legendre.leggauss(nodes)
    z = (0.5 * (a + b))[..., None] + half[..., None] * gl_x  # (N, M-1, G) heights relative to centre
    rho = np.sqrt(np.maximum(R[:, None, None] ** 2 - z**2, 0.0))
    area = slice_area(rho)
    return np.einsum("nmg,g,nm->n", area, gl_w, half)


def _box_breaks(centre, x0, x1, y0, y1):
    """Slice radii at which a slice's overlap with the rectangle changes form: side and corner distances."""
    side = np.abs(np.stack([x0 - centre[:, 0], x1 - centre[:, 0], y0 - centre[:, 1], y1 - centre[:, 1]], 1))
    corner = np.sqrt(side[:, [0, 0, 1, 1]] ** 2 + side[:, [2, 3, 2, 3]] ** 2)
    return np.concatenate([side, corner], axis=1)


# Pairs of box faces (x0 y0 z0 x1 y1 z1 = 0..5) of different axes: the 12 edges of the box.
_BOX_EDGES = tuple((a, b) for a in range(6) for b in range(a + 1, 6) if a % 3 != b % 3)


def _box_face_distances(centre, radius, box_min, box_max):
    """Signed distances (m) from each centre to the six face planes (N, 6; positive on the inner
    side), and a mask of the spheres that reach no edge of the box.

    The parts of a sphere beyond two faces are disjoint when the faces are opposite, or when they
    are adjacent and the sphere misses the quarter-space beyond both (h_a⁺² + h_b⁺² ≥ r², with
    h⁺ = max(h, 0)). Then the part inside the box is the sphere less one cap per face, exactly."""
    lo, hi = np.asarray(box_min, float), np.asarray(box_max, float)
    to_face = np.concatenate([centre - lo, hi - centre], axis=1)
    reach = np.maximum(to_face, 0.0) ** 2
    caps_only = np.ones(len(centre), dtype=bool)
    for a, b in _BOX_EDGES:
        caps_only &= reach[:, a] + reach[:, b] >= radius**2
    return to_face, caps_only


def _cap_height_beyond(distance, radius):
    """Height (m) of the part of a sphere beyond a plane at signed ``distance`` from its centre."""
    return np.clip(radius - distance, 0.0, 2.0 * radius)


def sphere_box_volume(centre, radius, box_min, box_max):
    """Volume (m³) of each sphere (centre (N,3), radius (N,), m) inside the box [box_min, box_max].

    Spheres reaching no edge of the box: whole volume less a spherical cap per face (exact); the
    others: slices integrated piecewise."""
    centre = np.atleast_2d(np.asarray(centre, float))
    radius = np.broadcast_to(np.atleast_1d(np.asarray(radius, float)), (len(centre),))
    to_face, caps_only = _box_face_distances(centre, radius, box_min, box_max)
    volume = np.empty(len(centre))
    r = radius[caps_only, None]
    caps = spherical_cap_volume(r, _cap_height_beyond(to_face[caps_only], r)).sum(axis=1)
    volume[caps_only] = np.maximum(4.0 / 3.0 * np.pi * radius[caps_only] ** 3 - caps, 0.0)
    rest = ~caps_only
    if rest.any():
        c = centre[rest]
        (x0, y0, z0), (x1, y1, z1) = box_min, box_max
        cx, cy = c[:, 0, None, None], c[:, 1, None, None]
        breaks = _box_breaks(c, x0, x1, y0, y1)
        volume[rest] = _integrate_slices(lambda rho: disc_rectangle_area(rho, cx, cy, x0, x1, y0, y1),
                                         c[:, 2], radius[rest], z0, z1, breaks)
    return volume


def _inside_cylinder_wall(offset, radius, cylinder_radius):
    """Spheres that stay inside the cylinder's wall (offset from the axis + r ≤ R_c): only the
    floor and top planes can cut them, in two disjoint caps."""
    return offset + radius <= cylinder_radius


def sphere_cylinder_volume(centre, radius, axis_xy, cylinder_radius, z0, z1):
    """Volume (m³) of each sphere inside the vertical cylinder |xy − axis_xy| ≤ R_c, z0 ≤ z ≤ z1 (m).

    Spheres clear of the wall: whole volume less the caps below z0 and above z1 (exact); the others:
    slices integrated piecewise."""
    centre = np.atleast_2d(np.asarray(centre, float))
    radius = np.broadcast_to(np.atleast_1d(np.asarray(radius, float)), (len(centre),))
    offset = np.linalg.norm(centre[:, :2] - np.asarray(axis_xy, float), axis=1)
    caps_only = _inside_cylinder_wall(offset, radius, cylinder_radius)
    volume = np.empty(len(centre))
    r = radius[caps_only, None]
    to_plane = np.stack([centre[caps_only, 2] - z0, z1 - centre[caps_only, 2]], axis=1)
    caps = spherical_cap_volume(r, _cap_height_beyond(to_plane, r)).sum(axis=1)
    volume[caps_only] = np.maximum(4.0 / 3.0 * np.pi * radius[caps_only] ** 3 - caps, 0.0)
    rest = ~caps_only
    if rest.any():
        off = offset[rest]
        breaks = np.stack([np.abs(cylinder_radius - off), cylinder_radius + off], axis=1)
        d = off[:, None, None]
        volume[rest] = _integrate_slices(lambda rho: disc_disc_area(rho, d, cylinder_radius),
                                         centre[rest, 2], radius[rest], z0, z1, breaks)
    return volume


def spherical_cap_volume(radius, height):
    """Volume (m³) of a spherical cap of the given height (m): π h² (3R − h) / 3."""
    return np.pi * height**2 * (3 * radius - height) / 3.0


def spherical_cap_surface_fraction(distance, shell_radius):
    """Fraction of a sphere surface of radius r beyond a plane at signed ``distance`` (m, positive
    when the centre is on the inner side) from its centre: (1 − h/r)/2 (Archimedes), in [0, 1]."""
    return np.clip(0.5 * (1.0 - np.asarray(distance, float) / np.asarray(shell_radius, float)), 0.0, 1.0)


def surface_fraction_in_box(centre, shell_radius, box_min, box_max, nodes: int = 8):
    """Fraction of each sphere surface |x − centre_i| = r_i inside the box (centres (N,3), radii
    (N,), m).

    Spheres reaching no edge of the box lose one disjoint cap per face they cross, so
    f = 1 − Σ (1 − h/r)/2 exactly. The others (reaching an edge or a corner) are integrated over
    slices: by Archimedes the area is uniform in z, so f is the z-average of the slice circles'
    arc fractions inside the rectangle."""
    centre = np.atleast_2d(np.asarray(centre, float))
    r = np.broadcast_to(np.atleast_1d(np.asarray(shell_radius, float)), (len(centre),))
    to_face, caps_only = _box_face_distances(centre, r, box_min, box_max)
    fraction = np.empty(len(centre))
    beyond = spherical_cap_surface_fraction(to_face[caps_only], r[caps_only, None]).sum(axis=1)
    fraction[caps_only] = np.maximum(1.0 - beyond, 0.0)
    rest = ~caps_only
    if rest.any():
        c, rr = centre[rest], r[rest]
        (x0, y0, z0), (x1, y1, z1) = box_min, box_max
        cx, cy = c[:, 0, None, None], c[:, 1, None, None]
        breaks = _box_breaks(c, x0, x1, y0, y1)
        arc_integral = _integrate_slices(
            lambda rho: circle_rectangle_arc_fraction(rho, cx, cy, x0, x1, y0, y1),
            c[:, 2], rr, z0, z1, breaks, nodes)
        fraction[rest] = arc_integral / (2.0 * rr)
    return fraction


def surface_fraction_in_cylinder(centre, shell_radius, axis_xy, cylinder_radius, z0, z1,
                                 nodes: int = 8):
    """Like :func:`surface_fraction_in_box` for the vertical cylinder |xy − axis| ≤ R_c, z0 ≤ z ≤ z1
    (m): spheres clear of the wall lose only the caps beyond the floor and the top (exact); the
    others are integrated over slices."""
    centre = np.atleast_2d(np.asarray(centre, float))
    r = np.broadcast_to(np.atleast_1d(np.asarray(shell_radius, float)), (len(centre),))
    offset = np.linalg.norm(centre[:, :2] - np.asarray(axis_xy, float), axis=1)
    caps_only = _inside_cylinder_wall(offset, r, cylinder_radius)
    fraction = np.empty(len(centre))
    to_plane = np.stack([centre[caps_only, 2] - z0, z1 - centre[caps_only, 2]], axis=1)
    beyond = spherical_cap_surface_fraction(to_plane, r[caps_only, None]).sum(axis=1)
    fraction[caps_only] = np.maximum(1.0 - beyond, 0.0)
    rest = ~caps_only
    if rest.any():
        c, rr, off = centre[rest], r[rest], offset[rest]
        breaks = np.stack([np.abs(cylinder_radius - off), cylinder_radius + off], axis=1)
        d = off[:, None, None]
        arc_integral = _integrate_slices(lambda rho: circle_disc_arc_fraction(rho, d, cylinder_radius),
                                         c[:, 2], rr, z0, z1, breaks, nodes)
        fraction[rest] = arc_integral / (2.0 * rr)
    return fraction
