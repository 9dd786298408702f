"""The contact slots a scene compiles and the conversion of its parameters into what they read
(NumPy only; the equations are in :mod:`tdem.contact`)."""

import math
from dataclasses import dataclass

import numpy as np

from tdem.contact import registry
from tdem.contact.mechanics import hooke_damping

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

NORMAL_MODELS = tuple(entry.name for entry in registry.choices("normal"))
TANGENTIAL_MODELS = tuple(entry.name for entry in registry.choices("tangential"))
ROLLING_MODELS = tuple(entry.name for entry in registry.choices("rolling"))
COHESION_MODELS = tuple(entry.name for entry in registry.choices("cohesion"))
HISTORY_ROTATIONS = ("rescale", "project")
# The first component of every contact history (name, first column, end column): the tangential
# spring ξ_t (m); what the chosen slots add follows it (ContactSlots.history_parts: with EPSD the
# rolling spring torque, N·m, with capillary bridges whether the bridge has formed, 1, or not, 0).
TANGENTIAL_HISTORY = (registry.TANGENTIAL_SPRING[0], 0, registry.TANGENTIAL_SPRING[1])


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
        for slot in registry.SLOTS:
            registry.choice(slot, getattr(self, slot))  # raises naming the allowed choices
        if self.history_rotation not in HISTORY_ROTATIONS:
            raise ValueError(f"unknown history rotation {self.history_rotation!r} (allowed: {HISTORY_ROTATIONS})")
        if (self.reach > 0.0) != (self.cohesion != "none"):
            raise ValueError("a cohesion slot needs a reach > 0 m, and only a cohesion slot has one")

    @property
    def choices(self) -> tuple:
        """The registry entries of the four slots (normal, tangential, rolling, cohesion)."""
        return tuple(registry.choice(slot, getattr(self, slot)) for slot in registry.SLOTS)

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
        """What each contact remembers: (name, first column, end column) — the tangential spring,
        then what each chosen slot adds, in slot order."""
        parts = [TANGENTIAL_HISTORY]
        for entry in self.choices:
            for name, size in entry.history:
                end = parts[-1][2]
                parts.append((name, end, end + size))
        return tuple(parts)

    @property
    def history_size(self) -> int:
        """Numbers per contact history (3: ξ_t; 6 with EPSD: and the rolling spring torque; one
        more with capillary bridges: the bridge flag)."""
        return self.history_parts[-1][2]

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The pair parameters the compiled law reads (the columns of its parameter table)."""
        names = []
        for entry in self.choices:
            names += [name for name in entry.parameters if name not in names]
        return tuple(names)


def damping_per_root(stiffness_per_root, damping_ratio, effective_mass):
    """Viscous damping coefficient per fourth root of (R* δ), so that γ = this · (R* δ)^¼:
    LIGGGHTS' γ = −2 sqrt(5/6) β sqrt(S m*) with the contact stiffness S = ``stiffness_per_root``
    · sqrt(R* δ) (S_n = 2 Y* sqrt(R* δ), S_t = 8 G* sqrt(R* δ)). N·s/m / m^½. Floats or
    NumPy arrays."""
    return -2.0 * SQRT_FIVE_SIXTHS * damping_ratio * (stiffness_per_root * effective_mass) ** 0.5


def pair_parameters(slots: ContactSlots, table) -> dict[str, np.ndarray]:
    """The law's parameters per pair [a, b], from a :class:`tdem.scene.PairTable`: exactly the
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


# How each of the law's parameters follows the sizes of the two spheres in contact, for scenes
# whose particles draw their sizes (tdem.case.sizes): (exponent of R*, of m*, of the rolling
# inertia I_r), so that the value for a contact is the table's (computed at R* = 1 m, m* = 1 kg,
# I_r = 1 kg·m²) times R*^a m*^b I_r^c. Hertz: k_n = 4/3 Y* sqrt(R* δ) needs none, the dashpots
# sqrt(m*); Hooke's spring at its characteristic speed k ∝ R*^⅖ m*^⅕, its dashpot
# sqrt(m* k) ∝ R*^⅕ m*^⅗; EPSD's dashpot sqrt(I_r); Willett's bridge 2πR γ cos θ and its
# scale sqrt(2R*/V). contact_distance (r_a + r_b) is not a product: the kernel sums the radii.
UNSCALED = (0.0, 0.0, 0.0)
SIZE_SCALING = {"effective_radius": (1.0, 0.0, 0.0), "rolling_damping": (0.0, 0.0, 0.5),
                "capillary_force": (1.0, 0.0, 0.0), "bridge_scale": (0.5, 0.0, 0.0)}
HERTZ_SIZE_SCALING = {"normal_damping": (0.0, 0.5, 0.0), "tangential_damping": (0.0, 0.5, 0.0)}
HOOKE_SIZE_SCALING = {"normal_stiffness": (0.4, 0.2, 0.0), "tangential_stiffness": (0.4, 0.2, 0.0),
                      "normal_damping": (0.2, 0.6, 0.0), "tangential_damping": (0.2, 0.6, 0.0)}
CONTACT_DISTANCE = "contact_distance"


def size_scaling(slots: ContactSlots) -> tuple[tuple[float, float, float], ...]:
    """Per parameter of ``slots.parameter_names``, its exponents (R*, m*, I_r): see SIZE_SCALING."""
    by_law = HERTZ_SIZE_SCALING if slots.normal == "hertz" else HOOKE_SIZE_SCALING
    return tuple({**SIZE_SCALING, **by_law}.get(name, UNSCALED) for name in slots.parameter_names)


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


def cohesion_work_bound(slots: ContactSlots, parameters: dict, overlap: float) -> np.ndarray:
    """The most work the cohesion slot's force can do on one pair between any two gaps from
    ``-overlap`` (m, the deepest overlap a sound run has) out to the slot's reach, J, per pair of
    :func:`pair_parameters` (arrays): ∫|F| over that range, in closed form for each law (van der
    Waals saturating below its minimum separation, Coulomb's 1/r², a liquid bridge at most its
    contact force until it ruptures). It bounds the kinetic energy that the pair's potential can
    give its particles whatever their initial positions."""
    reach = slots.reach
    if slots.cohesion == "van_der_waals":
        strength = parameters["hamaker_constant"] * parameters["effective_radius"] / 6.0  # F = strength / h²
        separation = parameters["minimum_separation"]
        with np.errstate(divide="ignore", invalid="ignore"):
            saturated = np.where(separation > 0.0, strength / separation ** 2 * (overlap + np.minimum(separation, reach)),
                                 0.0)
            beyond = np.where(reach > separation, strength * (1.0 / np.maximum(separation, 1e-300) - 1.0 / reach), 0.0)
        return np.abs(saturated + beyond)
    if slots.cohesion == "electrostatic":
        distance = parameters["contact_distance"]
        closest = np.maximum(distance - overlap, 0.5 * distance)
        return np.abs(parameters["coulomb_constant"]) * (1.0 / closest - 1.0 / (distance + reach))
    if slots.cohesion == "capillary":
        return np.abs(parameters["capillary_force"]) * (overlap + np.minimum(parameters["rupture_distance"], reach))
    return np.zeros(np.shape(parameters["effective_radius"]))
