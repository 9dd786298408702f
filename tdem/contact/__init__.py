"""Contact laws: which physics a scene compiles (its slots), their parameters, and the laws.

A law reads no fields: overlap, normal, relative velocities and spins, the pair's parameters
(one row of the pair's parameter table, holding only what the chosen slots read:
:class:`tdem.engine.views.TableRow`) and the incoming contact history go
in; force, tangential force, rolling torque and the new history come out. :func:`make_contact_law`
composes the slots of a :class:`ContactSlots` with ``ti.static``, so physics that a scene does not
use is never compiled into its kernels, and :func:`pair_parameters` converts the user's
parameters, once, into exactly the parameters those slots read.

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

Modules:

- :mod:`~tdem.contact.registry` — every choice of every slot, registered once (its case keys, its
  parameters, its history, its LIGGGHTS keyword);
- :mod:`~tdem.contact.slots` — the slots a scene compiles and its pair parameters, in NumPy (no
  Taichi); the Hooke spring, dashpot and contact time;
- :mod:`~tdem.contact.laws` — the law itself, one pure Taichi function composed with ``ti.static``;
- :mod:`~tdem.contact.mechanics` — effective moduli, the damping ratio, the Rayleigh time, the
  Hertz impact's duration and depth.
"""
from tdem.contact.mechanics import hooke_contact_time, hooke_damping, hooke_stiffness  # noqa: F401
# The slots and their parameters in NumPy (no Taichi: `tdem check` and `tdem export` load none);
# the Taichi law itself is tdem.contact.laws.make_contact_law.
from tdem.contact.slots import (COHESION_MODELS, EPSD_STIFFNESS_FACTOR, HISTORY_ROTATIONS, NORMAL_MODELS,  # noqa: F401
                                ROLLING_INERTIA_FACTOR, ROLLING_MODELS, SQRT_FIVE_SIXTHS, TANGENTIAL_HISTORY,
                                TANGENTIAL_MODELS, VACUUM_PERMITTIVITY, WILLETT_LINEAR, WILLETT_QUADRATIC, ContactSlots,
                                capillary_rupture_distance, cohesion_force_numpy, damping_per_root, pair_parameters)
