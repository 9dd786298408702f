"""When a bed counts as settled (``simulation.stop_when_settled``).

At least :data:`SETTLED_FRACTION` of the particles move slower than :data:`SETTLED_SPEED` and
none faster than :data:`SETTLED_MAX_SPEED`. A fraction, not "all", so that a few rattlers
cannot keep a run going (models.md); the cap, so that a straggler still rolling down a ramp or
falling into the bed (seen in Model F: a large sphere held behind the semicircle reached the
container 0.7 s after the rest had come to rest) is waited for.
"""
from __future__ import annotations

SETTLED_SPEED = 0.01  # m/s
SETTLED_FRACTION = 0.995
SETTLED_MAX_SPEED = 0.1  # m/s


def settled(slow_fraction: float, fastest: float) -> bool:
    """At least :data:`SETTLED_FRACTION` of the particles slower than :data:`SETTLED_SPEED`
    (``slow_fraction``) and none faster than :data:`SETTLED_MAX_SPEED` (``fastest``, m/s)."""
    return slow_fraction >= SETTLED_FRACTION and fastest < SETTLED_MAX_SPEED
