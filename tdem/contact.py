"""Contact laws as pure Taichi functions, composed from slots at compile time.

A law reads no fields: overlap, normal, relative velocities and spins, the pair's parameters
(a Taichi struct holding only what the chosen slots read) and the incoming contact history go
in; force, tangential force, rolling torque and the new history come out. :func:`make_contact_law`
composes the slots of a :class:`ContactSlots` with ``ti.static``, so physics that a scene does not
use is never compiled into its kernels, and :func:`pair_parameters` converts the user's
parameters, once, into exactly the struct members those slots read.

Conventions (LIGGGHTS ``surface_model_default.h``, ``normal_model_hertz.h``,
``tangential_model_history.h``): the unit normal ``normal`` points from j to i; ``overlap`` is
r_i + r_j − |x_i − x_j| (negative: a gap, seen only by non-contact forces); ``normal_speed`` is
(v_i − v_j)·n (negative while approaching); ``tangential_velocity`` is the tangential velocity of
i relative to j at the contact point, translation and rotation; ``relative_spin`` is ω_i − ω_j
(ω_i against a wall); the returned force and rolling torque act on i (j gets the opposite); the
tangential force acts at the contact point.

The slots, with their equations (all SI):

- normal ``hertz``: F_n = 4/3 Y* sqrt(R* δ) δ − γ_n v_n, γ_n = −2 sqrt(5/6) β sqrt(2 Y* sqrt(R* δ) m*)
  (LIGGGHTS ``normal_model_hertz.h``; β = ln e / sqrt(ln² e + π²)).
- normal ``hooke`` (linear spring–dashpot, Cundall & Strack 1979; thesis eq. 13–14): F_n = k_n δ − γ_n v_n
  with LIGGGHTS' ``normal_model_hooke.h`` constants k_n = 16/15 sqrt(R*) Y* (15 m* v_c² / (16 sqrt(R*) Y*))^⅕
  (the Hertz overlap at the characteristic speed v_c), k_t = k_n, γ_n = γ_t = sqrt(4 m* k_n / (1 + (π / ln e)²)).
  Contact time π/ω, ω = sqrt(k_n/m* − γ_n²/(4 m*²)); restitution e exactly.
- tangential ``history``: Mindlin spring ξ_t += v_t dt, F_t = −k_t ξ_t − γ_t v_t, capped at μ |F_n|
  (k_t = 8 G* sqrt(R* δ) for Hertz); ``none``.
- rolling ``cdt`` (constant directional torque, LIGGGHTS ``rolling_model_cdt.h``):
  M_r = −μ_r k_n δ R* ω_rel/|ω_rel|, its component along n removed;
  ``epsd`` (elastic–plastic spring–dashpot, Ai et al. 2011; LIGGGHTS ``rolling_model_epsd.h``):
  k_r = 2.25 k_n μ_r² R*², M_r,spring += −k_r ω_t dt capped at μ_r R* |F_n| (then no dashpot),
  else M_r = M_r,spring − η_r 2 sqrt(I_r k_r) ω_t with I_r = 1.4 m r² (pairs: 1.4 m_i r_i² m_j r_j² /
  (m_i r_i² + m_j r_j²)); ``none``.
- cohesion (non-contact forces along n; gap h = −δ):
  ``van_der_waals`` (Hamaker 1937; thesis eq. 6, which is this for equal spheres, R* = d_p/4):
  F = A R* / (6 h²), attractive, h never below the minimum separation h_0;
  ``electrostatic``: Coulomb's law between the particles' charges, F_i = Q_i Q_j / (4 π ε_0 d²) n
  with d the centre distance (like charges repel); against a wall marked ``conducting`` the
  image-charge attraction F = −Q² / (16 π ε_0 D²) n, D the centre-to-wall distance (the form
  of the thesis' eq. 7, which is a sphere's attraction to a conducting surface, not a pair
  law); both as ``coulomb_constant`` / d² with d = ``contact_distance`` − δ;
  ``capillary`` (Willett et al. 2000, Langmuir 16, 9396, their closed form for a pendular bridge):
  F = 2 π R γ cos θ / (1 + 1.05 ŝ + 2.5 ŝ²), ŝ = h sqrt(R/V), R = 2 R* (the harmonic mean radius),
  the bridge forms when the surfaces touch and lasts until the gap exceeds the rupture distance
  h_c = (1 + θ/2) V^⅓ (Lian et al. 1993): a flag in the contact history, so approaching grains
  feel no bridge before they touch.
  While in contact the cohesive force is its value at h_0 (van der Waals) or at 0 (capillary);
  Coulomb's at the centre distance. The Coulomb limit of the tangential spring uses the contact
  normal force alone.
"""

import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

# γ = −2 sqrt(5/6) β sqrt(S m*): the factor of LIGGGHTS' Hertz damping (Tsuji et al. 1992 form).
SQRT_FIVE_SIXTHS = math.sqrt(5.0 / 6.0)
# The permittivity of free space ε_0, F/m (CODATA 2018).
VACUUM_PERMITTIVITY = 8.8541878128e-12
# The EPSD rolling stiffness k_r = 2.25 k_n μ_r² R*² (Ai et al. 2011; LIGGGHTS rolling_model_epsd.h).
EPSD_STIFFNESS_FACTOR = 2.25
# The rolling moment of inertia about the contact point, 7/5 m r² (LIGGGHTS rolling_model_epsd.h, 3D).
ROLLING_INERTIA_FACTOR = 1.4
# Willett et al. (2000): F = 2πRγcosθ / (1 + 1.05 ŝ + 2.5 ŝ²).
WILLETT_LINEAR = 1.05
WILLETT_QUADRATIC = 2.5

NORMAL_MODELS = ("hertz", "hooke")
TANGENTIAL_MODELS = ("history", "none")
ROLLING_MODELS = ("none", "cdt", "epsd")
COHESION_MODELS = ("none", "van_der_waals", "electrostatic", "capillary")
HISTORY_ROTATIONS = ("rescale", "project")
# Components of the contact history: the tangential spring ξ_t (m), with EPSD its rolling
# spring torque (N·m), with capillary bridges whether the bridge has formed (1) or not (0).
# Name → (first, last + 1) column; the bridge flag follows whatever comes before it.
TANGENTIAL_HISTORY = ("tangential_displacement", 0, 3)
ROLLING_HISTORY = ("rolling_torque", 3, 6)
LIQUID_BRIDGE_HISTORY = "liquid_bridge"


@dataclass(frozen=True)
class ContactSlots:
    """Which physics the contact kernels contain; fixed when a scene is built.

    - ``normal``: ``hertz`` | ``hooke``.
    - ``tangential``: ``history`` (Mindlin spring with Coulomb cap) | ``none``.
    - ``rolling``: ``none`` | ``cdt`` | ``epsd``.
    - ``cohesion``: ``none`` | ``van_der_waals`` | ``electrostatic`` | ``capillary``.
    - ``limit_force``: clamp an attractive contact normal force to 0 (LIGGGHTS ``limitForce``,
      default off like LIGGGHTS).
    - ``tangential_damping``: the γ_t v_t term while sticking (LIGGGHTS default on).
    - ``history_rotation``: how ξ_t is brought onto the current tangent plane every step:
      ``rescale`` rotates it (normal part removed, length kept: the spec's definition),
      ``project`` only removes the normal part (LIGGGHTS 3.8 ``tangential_model_history.h``).
    - ``reach``: how far beyond contact the cohesion acts, m (0 without cohesion).

    See the module docstring for the equations.
    """

    normal: str = "hertz"
    tangential: str = "history"
    rolling: str = "none"
    cohesion: str = "none"
    limit_force: bool = False
    tangential_damping: bool = True
    history_rotation: str = "rescale"
    reach: float = 0.0

    def __post_init__(self):
        for value, allowed in ((self.normal, NORMAL_MODELS), (self.tangential, TANGENTIAL_MODELS),
                               (self.rolling, ROLLING_MODELS), (self.cohesion, COHESION_MODELS),
                               (self.history_rotation, HISTORY_ROTATIONS)):
            if value not in allowed:
                raise ValueError(f"unknown contact slot {value!r} (allowed: {allowed})")
        if (self.reach > 0.0) != (self.cohesion != "none"):
            raise ValueError("a cohesion slot needs a reach > 0 m, and only a cohesion slot has one")

    @property
    def compiled(self) -> tuple[str, ...]:
        """The slots present in the compiled kernels, e.g. ``('normal:hertz', 'tangential:history:rescale')``."""
        parts = [f"normal:{self.normal}"]
        if self.tangential != "none":
            parts.append(f"tangential:{self.tangential}:{self.history_rotation}")
        if self.rolling != "none":
            parts.append(f"rolling:{self.rolling}")
        if self.cohesion != "none":
            parts.append(f"cohesion:{self.cohesion}")
        return tuple(parts)

    @property
    def history_parts(self) -> tuple[tuple[str, int, int], ...]:
        """What each contact remembers: (name, first column, end column)."""
        parts = [TANGENTIAL_HISTORY] + ([ROLLING_HISTORY] if self.rolling == "epsd" else [])
        if self.cohesion == "capillary":
            end = parts[-1][2]
            parts.append((LIQUID_BRIDGE_HISTORY, end, end + 1))
        return tuple(parts)

    @property
    def history_size(self) -> int:
        """Numbers per contact history (3: ξ_t; 6 with EPSD: and the rolling spring torque; one
        more with capillary bridges: the bridge flag)."""
        return self.history_parts[-1][2]

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The pair parameters the compiled law reads (the members of its parameter struct)."""
        names = ["effective_radius", "normal_stiffness", "normal_damping"]
        if self.tangential == "history":
            names += ["tangential_stiffness", "tangential_damping", "friction"]
        if self.rolling != "none":
            names.append("rolling_friction")
        if self.rolling == "epsd":
            names.append("rolling_damping")
        names += {"none": [], "van_der_waals": ["hamaker_constant", "minimum_separation"],
                  "electrostatic": ["coulomb_constant", "contact_distance"],
                  "capillary": ["capillary_force", "bridge_scale", "rupture_distance"]}[self.cohesion]
        return tuple(names)


def damping_per_root(stiffness_per_root, damping_ratio, effective_mass):
    """Viscous damping coefficient per fourth root of (R* δ), so that γ = this · (R* δ)^¼:
    LIGGGHTS' γ = −2 sqrt(5/6) β sqrt(S m*) with the contact stiffness S = ``stiffness_per_root``
    · sqrt(R* δ) (S_n = 2 Y* sqrt(R* δ), S_t = 8 G* sqrt(R* δ)). N·s/m / m^½. Floats or
    NumPy arrays."""
    return -2.0 * SQRT_FIVE_SIXTHS * damping_ratio * (stiffness_per_root * effective_mass) ** 0.5


def hooke_stiffness(effective_radius, effective_youngs, effective_mass, characteristic_speed):
    """LIGGGHTS' Hooke spring k_n = 16/15 sqrt(R*) Y* (15 m* v_c² / (16 sqrt(R*) Y*))^⅕, N/m."""
    root_radius = np.sqrt(effective_radius)
    return (16.0 / 15.0 * root_radius * effective_youngs
            * (15.0 * effective_mass * characteristic_speed ** 2 / (16.0 * root_radius * effective_youngs)) ** 0.2)


def hooke_damping(stiffness, damping_ratio, effective_mass):
    """LIGGGHTS' Hooke dashpot γ_n = sqrt(4 m* k_n / (1 + (π / ln e)²)) = −2 β sqrt(m* k_n),
    N·s/m, with the damping ratio β = ln e / sqrt(ln² e + π²) (0 for e = 1)."""
    return -2.0 * damping_ratio * np.sqrt(effective_mass * stiffness)


def hooke_contact_time(stiffness, damping, effective_mass):
    """Duration of a Hooke contact π/ω, ω = sqrt(k_n/m* − γ_n²/(4 m*²)), s."""
    return math.pi / math.sqrt(stiffness / effective_mass - damping ** 2 / (4.0 * effective_mass ** 2))


def pair_parameters(slots: ContactSlots, table) -> dict[str, np.ndarray]:
    """The law's parameters per pair [a, b], from a :class:`tdem.model.PairTable`: exactly the
    members of ``slots.parameter_names``, in SI (Hertz stiffnesses per sqrt(R* δ), Pa, and
    dampings per (R* δ)^¼; Hooke's in N/m and N·s/m)."""
    values = {"effective_radius": table.effective_radius, "friction": table.friction}
    if slots.normal == "hertz":
        values["normal_stiffness"] = 4.0 / 3.0 * table.effective_youngs
        values["normal_damping"] = damping_per_root(2.0 * table.effective_youngs, table.damping_ratio,
                                                    table.effective_mass)
        values["tangential_stiffness"] = 8.0 * table.effective_shear
        values["tangential_damping"] = damping_per_root(8.0 * table.effective_shear, table.damping_ratio,
                                                        table.effective_mass)
    else:
        values["normal_stiffness"] = table.hooke_stiffness
        values["normal_damping"] = hooke_damping(table.hooke_stiffness, table.damping_ratio, table.effective_mass)
        values["tangential_stiffness"] = table.hooke_stiffness
        values["tangential_damping"] = values["normal_damping"]
    values["rolling_friction"] = table.rolling_friction
    values["rolling_damping"] = table.rolling_viscous_damping * 2.0 * np.sqrt(table.rolling_inertia)
    values["hamaker_constant"] = table.hamaker_constant
    values["minimum_separation"] = table.minimum_separation
    values["coulomb_constant"] = table.coulomb_constant
    values["contact_distance"] = table.contact_distance
    bridge_radius = 2.0 * table.effective_radius
    contact_angle = np.radians(table.contact_angle)
    values["capillary_force"] = 2.0 * math.pi * bridge_radius * table.surface_tension * np.cos(contact_angle)
    with np.errstate(divide="ignore", invalid="ignore"):
        values["bridge_scale"] = np.where(table.liquid_bridge_volume > 0.0,
                                          np.sqrt(bridge_radius / np.maximum(table.liquid_bridge_volume, 1e-300)),
                                          0.0)
    values["rupture_distance"] = capillary_rupture_distance(table.contact_angle, table.liquid_bridge_volume)
    return {name: np.ascontiguousarray(values[name], dtype=np.float64) for name in slots.parameter_names}


def capillary_rupture_distance(contact_angle_deg, liquid_volume):
    """Rupture distance of a liquid bridge h_c = (1 + θ/2) V^⅓ (Lian et al. 1993), m."""
    return (1.0 + 0.5 * np.radians(contact_angle_deg)) * np.cbrt(liquid_volume)


def cohesion_force_numpy(slots: ContactSlots, parameters: dict, gap):
    """The cohesive force at ``gap`` h (m, ≥ 0), attractive positive (Coulomb's between like
    charges is negative), for one pair whose ``parameters`` are scalars of
    :func:`pair_parameters`: the same law the kernels compile, in NumPy (for reach estimates
    and reports), N."""
    gap = np.asarray(gap, dtype=np.float64)
    if slots.cohesion == "van_der_waals":
        h = np.maximum(gap, parameters["minimum_separation"])
        return parameters["hamaker_constant"] * parameters["effective_radius"] / (6.0 * h ** 2)
    if slots.cohesion == "electrostatic":
        return -parameters["coulomb_constant"] / (parameters["contact_distance"] + gap) ** 2
    if slots.cohesion == "capillary":
        scaled = np.maximum(gap, 0.0) * parameters["bridge_scale"]
        force = parameters["capillary_force"] / (1.0 + WILLETT_LINEAR * scaled + WILLETT_QUADRATIC * scaled ** 2)
        return np.where(gap < parameters["rupture_distance"], force, 0.0)
    return np.zeros_like(gap)


def make_contact_law(slots: ContactSlots):
    """Return the pure ``@ti.func`` contact law for ``slots``.

    Signature of the returned function (all SI)::

        law(overlap δ [m; < 0 a gap, only with cohesion], normal [unit, j→i], normal_speed [m/s],
            tangential_velocity [m/s], relative_spin ω_i − ω_j [rad/s],
            pair [pair.<name>: the names of pair_parameters], history [slots.history_size numbers],
            time_step [s])
          -> (force_on_i [N], tangential_force_on_i [N], rolling_torque_on_i [N·m], new_history)

    Parameters come per pair of particle kinds (types have one mass each), so that a Hertz
    contact costs four square roots and two divisions while it sticks (square roots and
    divisions dominate the cost of a contact).
    """
    hertz = slots.normal == "hertz"
    use_history = slots.tangential == "history"
    rescale_history = slots.history_rotation == "rescale"
    limit_force = slots.limit_force
    tangential_damping = slots.tangential_damping
    rolling = slots.rolling
    cohesion = slots.cohesion
    history_size = slots.history_size
    epsd = rolling == "epsd"
    bridges = cohesion == "capillary"
    zero3 = ti.Vector([0.0, 0.0, 0.0], dt=ti.f64)

    @ti.func
    def history_vector(displacement, rolling_spring, bridge):
        """The contact history in the layout of ``slots.history_parts``."""
        result = ti.Vector([0.0] * history_size, dt=ti.f64)
        for k in ti.static(range(3)):
            result[k] = displacement[k]
        if ti.static(epsd):
            for k in ti.static(range(3)):
                result[3 + k] = rolling_spring[k]
        if ti.static(bridges):
            result[history_size - 1] = bridge
        return result

    @ti.func
    def cohesive_force(overlap, pair: ti.template()):
        """The force of the cohesion slot along −n at overlap δ (gap −δ), N: attractive
        positive."""
        magnitude = 0.0
        if ti.static(cohesion == "van_der_waals"):
            gap = ti.max(-overlap, pair.minimum_separation)
            magnitude = pair.hamaker_constant * pair.effective_radius / (6.0 * gap * gap)
        elif ti.static(cohesion == "electrostatic"):
            centre_distance = pair.contact_distance - overlap
            magnitude = -pair.coulomb_constant / (centre_distance * centre_distance)
        elif ti.static(cohesion == "capillary"):
            if -overlap < pair.rupture_distance:
                scaled = ti.max(-overlap, 0.0) * pair.bridge_scale
                magnitude = pair.capillary_force / (1.0 + WILLETT_LINEAR * scaled + WILLETT_QUADRATIC * scaled * scaled)
        return magnitude

    @ti.func
    def contact(overlap, normal, normal_speed, tangential_velocity, relative_spin, pair: ti.template(), history,
                time_step):
        """The touching part: normal, tangential and rolling."""
        stiffness_factor = 1.0  # Hertz: sqrt(R* δ), m; Hooke: 1
        damping_factor = 1.0  # Hertz: (R* δ)^¼; Hooke: 1
        if ti.static(hertz):
            stiffness_factor = ti.sqrt(pair.effective_radius * overlap)
            damping_factor = ti.sqrt(stiffness_factor)
        normal_stiffness = pair.normal_stiffness * stiffness_factor
        normal_force = normal_stiffness * overlap - pair.normal_damping * damping_factor * normal_speed
        if ti.static(limit_force):
            normal_force = ti.max(normal_force, 0.0)
        tangential_force = zero3
        new_displacement = zero3
        if ti.static(use_history):
            tangential_stiffness = pair.tangential_stiffness * stiffness_factor
            displacement = ti.Vector([history[0], history[1], history[2]])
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
            coulomb_limit = pair.friction * ti.abs(normal_force)
            if spring_force_squared > coulomb_limit * coulomb_limit:
                # sliding: cap the spring at the Coulomb limit, no damping
                cap = coulomb_limit / ti.sqrt(spring_force_squared)
                tangential_force *= cap
                displacement *= cap
            else:
                if ti.static(tangential_damping):
                    tangential_force -= pair.tangential_damping * damping_factor * tangential_velocity
            new_displacement = displacement
        rolling_torque = zero3
        new_rolling = zero3
        if ti.static(rolling == "cdt"):
            spin = relative_spin.norm()
            if spin > 0.0:
                resisting = (pair.rolling_friction * normal_stiffness * overlap * pair.effective_radius / spin
                             ) * relative_spin
                rolling_torque = -(resisting - resisting.dot(normal) * normal)
        elif ti.static(rolling == "epsd"):
            rolling_spin = relative_spin - relative_spin.dot(normal) * normal
            rolling_stiffness = (EPSD_STIFFNESS_FACTOR * normal_stiffness * pair.rolling_friction ** 2
                                 * pair.effective_radius ** 2)
            spring = ti.Vector([history[3], history[4], history[5]]) + rolling_stiffness * time_step * rolling_spin
            spring_magnitude = spring.norm()
            limit = ti.abs(normal_force) * pair.effective_radius * pair.rolling_friction
            resisting = spring
            if spring_magnitude > limit:
                spring *= limit / spring_magnitude  # full mobilisation: no dashpot
                resisting = spring
            else:
                resisting = spring + pair.rolling_damping * ti.sqrt(rolling_stiffness) * rolling_spin
            new_rolling = spring
            rolling_torque = -resisting
        force = normal_force * normal + tangential_force
        return force, tangential_force, rolling_torque, new_displacement, new_rolling

    @ti.func
    def law(overlap, normal, normal_speed, tangential_velocity, relative_spin, pair: ti.template(), history,
            time_step):
        force, tangential_force, rolling_torque = zero3, zero3, zero3
        displacement, rolling_spring, bridge = zero3, zero3, 0.0
        if ti.static(cohesion == "none"):
            # the caller calls only while touching
            force, tangential_force, rolling_torque, displacement, rolling_spring = contact(
                overlap, normal, normal_speed, tangential_velocity, relative_spin, pair, history, time_step)
        else:
            if overlap > 0.0:
                force, tangential_force, rolling_torque, displacement, rolling_spring = contact(
                    overlap, normal, normal_speed, tangential_velocity, relative_spin, pair, history, time_step)
            if ti.static(bridges):
                # a bridge forms at contact and lasts until the gap exceeds the rupture distance
                bridge = history[history_size - 1]
                if overlap > 0.0:
                    bridge = 1.0
                if -overlap >= pair.rupture_distance:
                    bridge = 0.0
                force -= bridge * cohesive_force(overlap, pair) * normal
            else:
                force -= cohesive_force(overlap, pair) * normal
        return force, tangential_force, rolling_torque, history_vector(displacement, rolling_spring, bridge)

    return law
