"""Contact mechanics beside the laws (as LAMMPS keeps a sub-model's coefficients beside its
force): effective moduli of a pair, the damping ratio of a restitution coefficient, the
Rayleigh time of a sphere, the duration and depth of an elastic Hertz impact, and the Hooke law's
spring, dashpot and contact time. SI units."""
from __future__ import annotations

import math

import numpy as np

# Rayleigh-wave speed approximation c_R ≈ (0.1631 ν + 0.8766) c_S (Ning & Ghadiri 1994 /
# Thornton 1991; as in LIGGGHTS fix check/timestep/gran and EDEM's Rayleigh time).
RAYLEIGH_SLOPE = 0.1631
RAYLEIGH_INTERCEPT = 0.8766

# Hertz elastic contact duration t_c = HERTZ_TIME_FACTOR (m*² / (R* Y*² v))^(1/5): from
# m* δ'' = −4/3 Y* √R* δ^(3/2), t_c = 2 (δ_max / v) ∫₀¹ dx / √(1 − x^(5/2)) with
# δ_max = (15 m* v² / (16 Y* √R*))^(2/5) (Johnson, Contact Mechanics 1985, §11.4), and the
# integral is a Beta function, (2/5) B(2/5, 1/2) = √π Γ(7/5) / Γ(9/10) = 1.47164: the factor is
# 2 (15/16)^(2/5) √π Γ(7/5) / Γ(9/10) = 2.868266 (it was rounded to 2.87 before, 6e-4 high).
HERTZ_TIME_FACTOR = 2.0 * (15.0 / 16.0) ** 0.4 * math.sqrt(math.pi) * math.gamma(1.4) / math.gamma(0.9)


def effective_youngs_modulus(youngs_a, poisson_a, youngs_b, poisson_b):
    """Y* = 1 / ((1 − νa²)/Ya + (1 − νb²)/Yb), Pa."""
    return 1.0 / ((1.0 - poisson_a ** 2) / youngs_a + (1.0 - poisson_b ** 2) / youngs_b)


def effective_shear_modulus(youngs_a, poisson_a, youngs_b, poisson_b):
    """G* = 1 / (2(2 − νa)(1 + νa)/Ya + 2(2 − νb)(1 + νb)/Yb), Pa (LIGGGHTS' definition)."""
    return 1.0 / (2.0 * (2.0 - poisson_a) * (1.0 + poisson_a) / youngs_a
                  + 2.0 * (2.0 - poisson_b) * (1.0 + poisson_b) / youngs_b)


def damping_ratio(restitution):
    """β = ln e / sqrt(ln² e + π²) (≤ 0; 0 for e = 1)."""
    log_e = math.log(restitution)
    return log_e / math.sqrt(log_e ** 2 + math.pi ** 2)


def rayleigh_time(radius, density, youngs_modulus, poisson_ratio):
    """T_R = π R sqrt(ρ/G) / (0.1631 ν + 0.8766), s, with G = Y / (2(1 + ν))."""
    shear_modulus = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
    return (math.pi * radius * math.sqrt(density / shear_modulus)
            / (RAYLEIGH_SLOPE * poisson_ratio + RAYLEIGH_INTERCEPT))


def hertz_contact_time(effective_mass, effective_radius, effective_youngs, impact_speed):
    """Elastic Hertz contact duration t_c = 2.8683 (m*² / (R* Y*² v))^(1/5), s (HERTZ_TIME_FACTOR)."""
    return HERTZ_TIME_FACTOR * (effective_mass ** 2
                                / (effective_radius * effective_youngs ** 2 * impact_speed)) ** 0.2


def hertz_max_overlap(effective_mass, effective_radius, effective_youngs, impact_speed):
    """Maximum overlap of an elastic head-on Hertz impact δ = (15 m* v² / (16 Y* √R*))^(2/5), m."""
    return (15.0 * effective_mass * impact_speed ** 2
            / (16.0 * effective_youngs * math.sqrt(effective_radius))) ** 0.4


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
