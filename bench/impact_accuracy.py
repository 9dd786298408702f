"""Accuracy of single impacts against theory at a resolving step and at the default step
(the scenes of tests/test_impact.py). Prints a markdown table.

    python bench/impact_accuracy.py
"""
import math

from tdem.simulation import Simulation
from tdem.verification import hertz_impact_theory, impact_case, measure_impact

FRACTIONS = (0.02, 0.2)
RESTITUTION_SCENES = [("sphere", 0.01, 0.01, 0.1), ("sphere", 0.01, 0.02, 2.0), ("wall", 0.02, None, 5.0)]


def percent(measured, expected):
    return 100.0 * (measured - expected) / expected


def main():
    print("| check | " + " | ".join(f"{f} T_R" for f in FRACTIONS) + " |")
    print("|---|" + "---|" * len(FRACTIONS))
    for target in ("sphere", "wall"):
        cells = []
        for fraction in FRACTIONS:
            sim = Simulation(impact_case(target, speed=1.0, restitution=1.0, rayleigh_fraction=fraction))
            theory, result = hertz_impact_theory(sim), measure_impact(sim)
            cells.append(f"{percent(result.contact_duration, theory['contact_duration']):+.3f} / "
                         f"{percent(result.max_overlap, theory['max_overlap']):+.4f} / "
                         f"{percent(result.max_force, theory['max_force']):+.4f} %, energy "
                         f"{percent(result.kinetic_energy_after, result.kinetic_energy_before):+.1e} % "
                         f"({result.steps_in_contact} steps)")
        print(f"| elastic impact on a {target}: duration / overlap / force | " + " | ".join(cells) + " |")
    for restitution in (0.15, 0.3, 0.9):
        for target, diameter, other, speed in RESTITUTION_SCENES:
            cells = []
            for fraction in FRACTIONS:
                sim = Simulation(impact_case(target, diameter=diameter, other_diameter=other, speed=speed,
                                             restitution=restitution, rayleigh_fraction=fraction))
                result = measure_impact(sim)
                if target == "wall":
                    measured = result.velocity_after[0, 2] / -result.velocity_before[0, 2]
                else:
                    measured = -((result.velocity_after[1, 0] - result.velocity_after[0, 0])
                                 / (result.velocity_before[1, 0] - result.velocity_before[0, 0]))
                cells.append(f"{measured:.4f} ({percent(measured, restitution):+.2f} %)")
            sizes = f"{diameter * 1000:g}" + (f"/{other * 1000:g}" if target == "sphere" else "") + " mm"
            print(f"| e = {restitution}, {target} {sizes} at {speed} m/s | " + " | ".join(cells) + " |")
    for damping, limit, restitution in ((True, False, 0.9), (True, False, 0.5), (False, True, 0.5)):
        cells = []
        for fraction in FRACTIONS:
            sim = Simulation(impact_case("wall", diameter=0.01, speed=2.0, restitution=restitution, friction=0.3,
                                         angle_deg=70.0, rayleigh_fraction=fraction,
                                         contact={"tangential_damping": damping, "limit_force": limit}))
            result = measure_impact(sim)
            normal, tangential = 2.0 * math.cos(math.radians(70)), 2.0 * math.sin(math.radians(70))
            e = result.velocity_after[0, 2] / normal
            impulse = 0.3 * (1 + e) * normal
            cells.append(f"{percent(result.velocity_after[0, 0], tangential - impulse):+.2f} / "
                         f"{percent(result.angular_velocity_after[0, 1], 5 * impulse / 0.01):+.2f} %")
        print(f"| oblique 70° sliding, e = {restitution}, tangential damping {damping}, limit_force {limit}: "
              "v_t' / ω' vs impulse theory | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
