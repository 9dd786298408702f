"""The contact slots' one table: every choice of every slot, registered once, with what the rest
of tdem needs to know about it (NumPy only; no Taichi).

A new law is one :class:`SlotChoice` here, its equations in :mod:`tdem.contact.laws` (the
``ti.func`` branch named by the same choice) and its parameters in
:func:`tdem.contact.slots.pair_parameters`; the case keys, the refusal of a key the scene's
choice would ignore, the compiled parameter table, the contact history's layout and the
LIGGGHTS keyword follow from the entry.
"""
from __future__ import annotations

from dataclasses import dataclass

# The tables of a case file a slot's parameters are given in.
INTERACTION = "[[interaction]]"
PARTICLE_TYPE = "[[particle_type]]"
WALL = "[[wall]]"


@dataclass(frozen=True)
class SlotChoice:
    """One choice of one contact slot.

    - ``slot``, ``name``: e.g. ``rolling``, ``epsd`` (the value :class:`ContactSlots` holds).
    - ``case_value``: the value of ``[contact].<case key>`` that selects it (the case key of the
      normal slot is ``model``; the others are named as their slot).
    - ``case_keys``: (table, key) the user gives for it; given while another choice is selected
      they would be ignored, so the case is refused.
    - ``parameters``: the pair parameters the compiled law reads for it (in this order).
    - ``history``: (name, numbers) it adds to each contact's history.
    - ``used_if``: the pair-table column that must be non-zero for some pair, else the slot is
      compiled out (nothing would use it); None: always compiled.
    - ``liggghts``: the LIGGGHTS 3.8 keyword of the same law, None where it has none.
    """

    slot: str
    name: str
    case_value: str
    parameters: tuple[str, ...] = ()
    case_keys: tuple[tuple[str, str], ...] = ()
    history: tuple[tuple[str, int], ...] = ()
    used_if: str | None = None
    liggghts: str | None = None


# Every contact history starts with the tangential spring ξ_t (m; zero without a tangential law).
TANGENTIAL_SPRING = ("tangential_displacement", 3)
NORMAL_PARAMETERS = ("effective_radius", "normal_stiffness", "normal_damping")

CHOICES = (
    SlotChoice("normal", "hertz", "hertz_mindlin", NORMAL_PARAMETERS, liggghts="hertz"),
    SlotChoice("normal", "hooke", "hooke", NORMAL_PARAMETERS, liggghts="hooke"),
    SlotChoice("tangential", "history", "history", ("tangential_stiffness", "tangential_damping", "friction"),
               liggghts="history"),
    SlotChoice("tangential", "none", "none", liggghts="off"),
    SlotChoice("rolling", "none", "none"),
    SlotChoice("rolling", "cdt", "cdt", ("rolling_friction",), ((INTERACTION, "rolling_friction"),),
               used_if="rolling_friction", liggghts="cdt"),
    SlotChoice("rolling", "epsd", "epsd", ("rolling_friction", "rolling_damping"),
               ((INTERACTION, "rolling_friction"), (INTERACTION, "rolling_viscous_damping")),
               history=(("rolling_torque", 3),), used_if="rolling_friction", liggghts="epsd"),
    SlotChoice("cohesion", "none", "none"),
    SlotChoice("cohesion", "van_der_waals", "van_der_waals", ("hamaker_constant", "minimum_separation"),
               ((INTERACTION, "hamaker_constant"),), used_if="hamaker_constant"),
    SlotChoice("cohesion", "electrostatic", "electrostatic", ("coulomb_constant", "contact_distance"),
               ((PARTICLE_TYPE, "charge"), (WALL, "conducting")), used_if="coulomb_constant"),
    SlotChoice("cohesion", "capillary", "capillary", ("capillary_force", "bridge_scale", "rupture_distance"),
               ((INTERACTION, "surface_tension"), (INTERACTION, "liquid_bridge_volume")),
               history=(("liquid_bridge", 1),), used_if="liquid_bridge_volume"),
)
SLOTS = ("normal", "tangential", "rolling", "cohesion")
# The [contact] key that selects each slot's choice.
CASE_KEY = {"normal": "model", "tangential": "tangential", "rolling": "rolling", "cohesion": "cohesion"}


def choices(slot: str) -> tuple[SlotChoice, ...]:
    """The registered choices of ``slot``, in registration order (the first is the default)."""
    return tuple(choice for choice in CHOICES if choice.slot == slot)


def choice(slot: str, name: str) -> SlotChoice:
    """The entry of ``slot``'s choice ``name``; ValueError naming the allowed ones otherwise."""
    for entry in choices(slot):
        if entry.name == name:
            return entry
    raise ValueError(f"unknown {slot} slot {name!r} (allowed: {tuple(entry.name for entry in choices(slot))})")


def from_case_value(slot: str, case_value: str) -> SlotChoice:
    """The entry selected by ``[contact].<CASE_KEY[slot]> = case_value``."""
    for entry in choices(slot):
        if entry.case_value == case_value:
            return entry
    raise ValueError(f"unknown [contact].{CASE_KEY[slot]} {case_value!r}")


def case_values(slot: str) -> tuple[str, ...]:
    """What ``[contact].<CASE_KEY[slot]>`` may be."""
    return tuple(entry.case_value for entry in choices(slot))


def ignored_keys() -> list[tuple[str, tuple[str, ...], str, str]]:
    """(slot, the case values that read the key, table, key) for every slot parameter: a
    non-zero value while the slot's case value is another one would be ignored."""
    readers: dict[tuple[str, str, str], list[str]] = {}
    for entry in CHOICES:
        for table, key in entry.case_keys:
            readers.setdefault((entry.slot, table, key), []).append(entry.case_value)
    return [(slot, tuple(values), table, key) for (slot, table, key), values in readers.items()]
