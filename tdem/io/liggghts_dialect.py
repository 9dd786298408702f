"""What LIGGGHTS-PUBLIC 3.8 can express as tdem does, for its decks (:mod:`tdem.io.liggghts_export`):
its sanity limits (Young's moduli, restitution), the coefficients it wants for pairs that never
touch, its primitive walls along an axis, its mesh precision, its model keywords and its
insertion seeds; what it cannot express is refused (:class:`LiggghtsExportError`, naming the
case key), what it expresses with other numbers is a warning."""
from __future__ import annotations

import math
import re

import numpy as np

from tdem.case import CaseError, CaseSpec
from tdem.contact import registry

# LIGGGHTS' sanity checks (src/global_properties.cpp, SI units): Young's moduli outside
# [5e6, 1e9] Pa need `soft_particles yes` / `hard_particles yes`; restitution must lie in
# (0.05, 1].
LIGGGHTS_SOFT_YOUNGS_LIMIT = 5e6  # Pa
LIGGGHTS_HARD_YOUNGS_LIMIT = 1e9  # Pa
LIGGGHTS_MIN_RESTITUTION = 0.05  # exclusive

# Coefficients LIGGGHTS requires for every pair of atom types, also for pairs that never touch
# (wall material against wall material); they are never used. 0.5 passes the restitution check.
UNUSED_PAIR_RESTITUTION = 0.5
UNUSED_PAIR_FRICTION = 0.0

# fix mesh/surface `precision` default (m): mesh nodes closer than this count as one node.
LIGGGHTS_MESH_PRECISION = 1e-8

# A plane normal counts as axis-aligned when its largest component is within this of 1.
AXIS_TOLERANCE = 1e-12

# LIGGGHTS seeds must be primes > 10000 and all different (fix insert checks); they are drawn
# from the primes above this base plus SEED_STRIDE · simulation.seed.
SEED_BASE = 15485863  # the first seed of LIGGGHTS' own examples
SEED_STRIDE = 1000


class LiggghtsExportError(CaseError):
    """The case holds something LIGGGHTS cannot express as tdem means it (key and reason)."""


class LiggghtsExportWarning(UserWarning):
    """The deck runs, but LIGGGHTS will not give exactly tdem's numbers (the message says why)."""


def refuse(case: CaseSpec, key: str, reason: str):
    raise LiggghtsExportError(case.source, key, reason)


def deck_number(value: float) -> str:
    """A float as LIGGGHTS reads it back exactly (shortest round-trip repr)."""
    return repr(float(value))


def identifier(text: str) -> str:
    """A LIGGGHTS fix/region id (letters, digits, underscores) made from a name."""
    return re.sub(r"[^A-Za-z0-9_]", "_", text)


def is_prime(number: int) -> bool:
    if number < 2:
        return False
    for divisor in range(2, int(math.isqrt(number)) + 1):
        if number % divisor == 0:
            return False
    return True


def insertion_seeds(case_seed: int, count: int) -> list[int]:
    """``count`` different primes > 10000, reproducible from the case's seed."""
    seeds, candidate = [], SEED_BASE + SEED_STRIDE * max(int(case_seed), 0)
    while len(seeds) < count:
        if is_prime(candidate):
            seeds.append(candidate)
        candidate += 1
    return seeds


def check_supported(case: CaseSpec) -> list[str]:
    """Refuse what LIGGGHTS cannot express as tdem does; return the warnings for the rest."""
    found = []
    contact = case.contact
    if contact["cohesion"] != "none":
        refuse(case, "[contact].cohesion",
              f"cohesion {contact['cohesion']!r} has no LIGGGHTS 3.8 counterpart (its cohesion sjkr is "
              'a different law); set [contact].cohesion = "none" for the side-by-side deck')
    for index, interaction in enumerate(case.interactions):
        where = f"[[interaction]] #{index + 1} ({'-'.join(interaction.materials)})"
        if interaction.restitution <= LIGGGHTS_MIN_RESTITUTION:
            refuse(case, f"{where}.restitution",
                  f"restitution {interaction.restitution} is below LIGGGHTS' limit: it requires "
                  f"{LIGGGHTS_MIN_RESTITUTION} < coefficientRestitution <= 1")
    if contact["tangential"] == "history" and contact["history_rotation"] == "rescale":
        found.append('contact.history_rotation = "rescale" (tdem\'s default) rotates the tangential spring '
                     "onto the new tangent plane keeping its length; LIGGGHTS 3.8 only removes its normal "
                     'part (tdem\'s "project"), so trajectories differ slightly while contacts roll or '
                     'turn; set contact.history_rotation = "project" for the same numbers')
    for index, wall in enumerate(case.plane_walls):
        plane_axis(case, index, wall)
    return found


def plane_axis(case: CaseSpec, index: int, wall) -> int:
    normal = np.asarray(wall.normal)
    axis = int(np.argmax(np.abs(normal)))
    if abs(abs(normal[axis]) - 1.0) > AXIS_TOLERANCE:
        refuse(case, f"[[wall]] ({wall.name!r}).plane.normal",
              f"normal {list(wall.normal)} is not along x, y or z: LIGGGHTS primitive walls are "
              "xplane/yplane/zplane only; give this wall as a mesh (e.g. builder = \"plate\")")
    return axis


def mesh_precision(mesh) -> float | None:
    """A `precision` for fix mesh/surface when the mesh has distinct nodes closer than LIGGGHTS'
    default (they would be merged); None when the default is fine."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(mesh.vertices).query_pairs(LIGGGHTS_MESH_PRECISION, output_type="ndarray")
    if not len(pairs):
        return None
    closest = float(np.min(np.linalg.norm(mesh.vertices[pairs[:, 0]] - mesh.vertices[pairs[:, 1]], axis=1)))
    return 0.5 * closest


def model_keywords(case: CaseSpec) -> tuple[str, str]:
    """(`model hertz|hooke tangential ... [rolling_friction cdt|epsd]`, the model options) shared
    by pair_style and wall/gran."""
    contact = case.contact
    normal, tangential, rolling = (registry.from_case_value(slot, contact[registry.CASE_KEY[slot]]).liggghts
                                   for slot in ("normal", "tangential", "rolling"))
    rolling = f" rolling_friction {rolling}" if rolling is not None else ""
    options = []
    if contact["limit_force"]:
        options.append("limitForce on")
    if not contact["tangential_damping"]:
        options.append("tangential_damping off")
    return f"model {normal} tangential {tangential}{rolling}", " ".join(options)
