"""Contact laws as pure Taichi functions, composed from slots at compile time.

A law reads no fields: overlap, normal, relative velocities, effective radius and mass, pair
parameters and the incoming tangential history go in; force, tangential force and the new
history come out. :func:`make_contact_law` composes the slots of a :class:`ContactSlots` with
``ti.static``, so physics that a scene does not use is never compiled into its kernels.

Conventions (LIGGGHTS ``surface_model_default.h``, ``normal_model_hertz.h``,
``tangential_model_history.h``): the unit normal ``normal`` points from j to i; ``normal_speed``
is (v_i − v_j)·n (negative while approaching); ``tangential_velocity`` is the tangential
velocity of i relative to j at the contact point, translation and rotation; the returned force
acts on i (j gets the opposite); the tangential force acts at the contact point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import taichi as ti

# γ = −2 sqrt(5/6) β sqrt(S m*): the factor of LIGGGHTS' Hertz damping (Tsuji et al. 1992 form).
SQRT_FIVE_SIXTHS = math.sqrt(5.0 / 6.0)

NORMAL_MODELS = ("hertz",)
TANGENTIAL_MODELS = ("history", "none")
ROLLING_MODELS = ("none",)
HISTORY_ROTATIONS = ("rescale", "project")


@dataclass(frozen=True)
class ContactSlots:
    """Which physics the contact kernels contain; fixed when a scene is built.

    - ``normal``: ``hertz`` (k_n = 4/3 Y* sqrt(R* δ), damped).
    - ``tangential``: ``history`` (Mindlin spring with Coulomb cap) or ``none``.
    - ``rolling``: ``none`` (the only choice of this version; a case with rolling friction > 0
      is refused).
    - ``limit_force``: clamp an attractive normal force to 0 (LIGGGHTS ``limitForce``, default
      off like LIGGGHTS).
    - ``tangential_damping``: the γ_t v_t term while sticking (LIGGGHTS default on).
    - ``history_rotation``: how ξ_t is brought onto the current tangent plane every step:
      ``rescale`` rotates it (normal part removed, length kept: the spec's definition),
      ``project`` only removes the normal part (LIGGGHTS 3.8 ``tangential_model_history.h``).
    """

    normal: str = "hertz"
    tangential: str = "history"
    rolling: str = "none"
    limit_force: bool = False
    tangential_damping: bool = True
    history_rotation: str = "rescale"

    def __post_init__(self):
        for value, allowed in ((self.normal, NORMAL_MODELS), (self.tangential, TANGENTIAL_MODELS),
                               (self.rolling, ROLLING_MODELS),
                               (self.history_rotation, HISTORY_ROTATIONS)):
            if value not in allowed:
                raise ValueError(f"unknown contact slot {value!r} (allowed: {allowed})")

    @property
    def compiled(self) -> tuple[str, ...]:
        """The slots present in the compiled kernels, e.g. ``('normal:hertz', 'tangential:history')``."""
        parts = [f"normal:{self.normal}"]
        if self.tangential != "none":
            parts.append(f"tangential:{self.tangential}:{self.history_rotation}")
        if self.rolling != "none":
            parts.append(f"rolling:{self.rolling}")
        return tuple(parts)


def damping_per_root(stiffness_per_root, damping_ratio, effective_mass):
    """Viscous damping coefficient per fourth root of (R* δ), so that γ = this · (R* δ)^¼:
    LIGGGHTS' γ = −2 sqrt(5/6) β sqrt(S m*) with the contact stiffness S = ``stiffness_per_root``
    · sqrt(R* δ) (S_n = 2 Y* sqrt(R* δ), S_t = 8 G* sqrt(R* δ)). N·s/m / m^½. Floats or
    NumPy arrays."""
    return -2.0 * SQRT_FIVE_SIXTHS * damping_ratio * (stiffness_per_root * effective_mass) ** 0.5


def make_contact_law(slots: ContactSlots):
    """Return the pure ``@ti.func`` contact law for ``slots``.

    Signature of the returned function (all SI)::

        law(overlap δ [m], normal [unit, j→i], normal_speed [m/s], tangential_velocity [m/s],
            effective_radius R* [m], effective_youngs Y* [Pa], effective_shear G* [Pa],
            normal_damping, tangential_damping [N·s/m/m^½: damping_per_root of 2 Y*, 8 G*],
            friction μ [1], tangential_displacement ξ_t [m], time_step [s])
          -> (force_on_i [N], tangential_force_on_i [N], new_tangential_displacement [m])

    The damping coefficients come per pair of particle kinds (types have one mass each), so
    that a contact costs four square roots and two divisions while it sticks (square roots
    and divisions dominate the cost of a contact).
    """
    use_history = slots.tangential == "history"
    rescale_history = slots.history_rotation == "rescale"
    limit_force = slots.limit_force
    tangential_damping = slots.tangential_damping

    @ti.func
    def law(overlap, normal, normal_speed, tangential_velocity, effective_radius,
            effective_youngs, effective_shear, normal_damping, tangential_damping_per_root,
            friction, tangential_displacement, time_step):
        contact_radius_term = ti.sqrt(effective_radius * overlap)  # sqrt(R* δ), m
        damping_root = ti.sqrt(contact_radius_term)  # (R* δ)^¼
        normal_stiffness = 4.0 / 3.0 * effective_youngs * contact_radius_term
        normal_force = normal_stiffness * overlap - normal_damping * damping_root * normal_speed
        if ti.static(limit_force):
            normal_force = ti.max(normal_force, 0.0)
        tangential_force = ti.Vector([0.0, 0.0, 0.0], dt=ti.f64)
        new_displacement = ti.Vector([0.0, 0.0, 0.0], dt=ti.f64)
        if ti.static(use_history):
            tangential_stiffness = 8.0 * effective_shear * contact_radius_term
            displacement = tangential_displacement
            if ti.static(rescale_history):
                # rotate the old spring onto the current tangent plane, keeping its length
                length_squared = displacement.norm_sqr()
                displacement -= displacement.dot(normal) * normal
                projected_squared = displacement.norm_sqr()
                if projected_squared > 0.0:
                    displacement *= ti.sqrt(length_squared / projected_squared)
                displacement += tangential_velocity * time_step
            else:
                displacement += tangential_velocity * time_step
                displacement -= displacement.dot(normal) * normal
            tangential_force = -tangential_stiffness * displacement
            spring_force_squared = tangential_stiffness * tangential_stiffness * displacement.norm_sqr()
            coulomb_limit = friction * ti.abs(normal_force)
            if spring_force_squared > coulomb_limit * coulomb_limit:
                # sliding: cap the spring at the Coulomb limit, no damping
                cap = coulomb_limit / ti.sqrt(spring_force_squared)
                tangential_force *= cap
                displacement *= cap
            else:
                if ti.static(tangential_damping):
                    tangential_force -= tangential_damping_per_root * damping_root * tangential_velocity
            new_displacement = displacement
        return normal_force * normal + tangential_force, tangential_force, new_displacement

    return law
