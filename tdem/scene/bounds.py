"""Bounds a sound run stays within: the largest impact speed to expect (it sets the Hertz contact
time the step is measured against), the fastest a particle can move when no energy is created
and the most energy the non-contact forces can supply (the guard against instability)."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from tdem.case import CaseSpec
from tdem.contact.slots import cohesion_work_bound, pair_parameters

if TYPE_CHECKING:
    from tdem.scene.build import Scene

# A scene where nothing moves (no gravity, every particle at rest) still needs an impact speed
# for its Hertz contact time: this one, m/s.
RESTING_SCENE_IMPACT_SPEED = 1e-3


def expected_impact_speed(case: CaseSpec) -> float:
    """Largest impact speed to expect, m/s: ``simulation.max_impact_speed``, or when "auto"
    :func:`fastest_possible_speed`."""
    if case.simulation["max_impact_speed"] != "auto":
        return case.simulation["max_impact_speed"]
    return fastest_possible_speed(case)


def fastest_possible_speed(case: CaseSpec, scene: "Scene | None" = None) -> float:
    """The fastest a particle of the scene can move, m/s, when no energy is created: the
    fastest initial or inserted particle plus free fall across the domain's height along
    gravity (the walls do not move, contacts only dissipate) and, given the built ``scene``,
    the energy its non-contact forces can supply (:func:`non_contact_energy_bound`), all of it
    given to the lightest particle."""
    simulation = case.simulation
    speeds = [0.0]
    for block in case.particles:
        speeds.extend(float(np.linalg.norm(velocity)) for velocity in block.velocities)
    speeds.extend(float(np.linalg.norm(insertion.velocity)) for insertion in case.insertions)
    gravity = np.asarray(simulation["gravity"])
    g = float(np.linalg.norm(gravity))
    squared = max(speeds) ** 2
    if g > 0:
        extent = np.asarray(simulation["domain_max"]) - np.asarray(simulation["domain_min"])
        squared += 2.0 * g * float(abs(extent @ gravity) / g)
    else:
        squared = max(squared, RESTING_SCENE_IMPACT_SPEED ** 2)
    if scene is not None and scene.slots.cohesion != "none":
        squared += 2.0 * non_contact_energy_bound(scene) / float(scene.type_mass.min())
    return math.sqrt(squared)


def non_contact_energy_bound(scene: "Scene") -> float:
    """The most kinetic energy the scene's compiled-in non-contact force (van der Waals,
    Coulomb's, a liquid bridge; also toward a wall) can supply, J: every pair that can interact
    at once doing the most work its law can (:func:`tdem.contact.slots.cohesion_work_bound`),
    counted per pair of types — all pairs of a long-range force, at most as many neighbours as fit
    around a sphere within the reach for a short one — and every particle against every wall."""
    case, slots = scene.case, scene.slots
    overlap = case.simulation["max_overlap_ratio"] * 2.0 * float(scene.type_radius_max.max())
    counts = scene.type_counts
    # the largest sizes do the most work; the smallest fit the most neighbours in a shell
    pair_work = cohesion_work_bound(slots, pair_parameters(slots, scene.type_pairs_largest), overlap)
    wall_work = cohesion_work_bound(slots, pair_parameters(slots, scene.wall_pairs_largest), overlap)
    radius, smallest = scene.type_radius_max, scene.type_radius
    energy = 0.0
    for a in range(len(counts)):
        for b in range(a, len(counts)):
            pairs = counts[a] * (counts[a] - 1.0) / 2.0 if a == b else counts[a] * counts[b]
            # spheres b whose centres fit in the shell around a within the reach (volume bound)
            outer = radius[a] + 2.0 * radius[b] + slots.reach
            fit = (outer ** 3 - max(smallest[a] - overlap, 0.0) ** 3) / smallest[b] ** 3
            pairs = min(pairs, counts[a] * fit, counts[b] * fit)
            energy += pairs * float(pair_work[a, b])
    if wall_work.size:
        energy += float((wall_work * counts[None, :]).sum())
    return energy
