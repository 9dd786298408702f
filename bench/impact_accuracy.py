"""Accuracy of the single impacts of tests/test_impact.py, each beside the tolerance its test
asserts (the scenes, the hand-written Hertz reference and the tolerances are imported from the
test file, so the table cannot drift from it). Prints a markdown table.

    python bench/impact_accuracy.py
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/test_impact.py

from tdem.run.simulation import Simulation  # noqa: E402
from tdem.study.verification import impact_case, measure_impact  # noqa: E402
import test_impact as tests  # noqa: E402


def signed(measured, expected):
    return measured / expected - 1.0


def elastic_rows():
    for fraction in (tests.RESOLVING_FRACTION, tests.DEFAULT_FRACTION):
        for target in ("sphere", "wall"):
            sim = tests.elastic_impact(target, fraction)
            theory, result = tests.elastic_hertz_reference(target), measure_impact(sim)
            q2 = (sim.time_step / theory["contact_duration"]) ** 2
            cells = [f"{signed(getattr(result, key), theory[key]):+.1e} ({signed(getattr(result, key), theory[key]) / q2:+.2f} q²)"
                     for key in tests.HERTZ_TOLERANCE_IN_Q2]
            energy = signed(result.kinetic_energy_after, result.kinetic_energy_before)
            allowed = " / ".join(f"{factor:g} q²" for factor in tests.HERTZ_TOLERANCE_IN_Q2.values())
            test = ("test_elastic_head_on_impact_matches_hertz_theory" if fraction == tests.RESOLVING_FRACTION
                    else "test_elastic_impact_at_the_default_step_stays_close_to_theory")
            yield (test, f"elastic, aluminium on a steel {target}, {fraction} T_R ({result.steps_in_contact} steps, "
                   f"q² = {q2:.1e}): duration / overlap / force; energy",
                   " / ".join(cells) + f"; {energy:+.1e}",
                   f"{allowed}; {tests.ENERGY_TOLERANCE[fraction]:g}")


def restitution_rows():
    for restitution in (0.15, 0.3, 0.9):
        for target, diameter, other, speed in tests.RESTITUTION_SCENES:
            sim = Simulation(impact_case(target, diameter=diameter, other_diameter=other, speed=speed,
                                         restitution=restitution, rayleigh_fraction=tests.RESOLVING_FRACTION))
            measured = tests.normal_rebound_ratio(measure_impact(sim), target)
            sizes = f"{diameter * 1000:g}" + (f"/{other * 1000:g}" if target == "sphere" else "") + " mm"
            yield ("test_measured_restitution_matches_the_input", f"e = {restitution}, {target} {sizes} at {speed} m/s, {tests.RESOLVING_FRACTION} T_R",
                   f"{measured:.5f} ({signed(measured, restitution):+.2e})",
                   f"{tests.RESTITUTION_TOLERANCE[restitution]:g}")
    sim = Simulation(impact_case("wall", diameter=0.01, speed=1.0, restitution=0.3,
                                 rayleigh_fraction=tests.DEFAULT_FRACTION))
    measured = tests.normal_rebound_ratio(measure_impact(sim), "wall")
    yield ("test_restitution_error_at_the_default_step_is_bounded", f"e = 0.3, wall 10 mm at 1.0 m/s, {tests.DEFAULT_FRACTION} T_R",
           f"{measured:.5f} ({signed(measured, 0.3):+.2e})", f"{tests.DEFAULT_STEP_RESTITUTION_TOLERANCE:g}")


def oblique_rows():
    names = ["test_oblique_sliding_impact_matches_the_impulse_solution",
             "test_oblique_sliding_impact_with_pure_coulomb_friction_matches_the_impulse_solution"]
    scenes = [(key, tolerance, "within", name) for (key, tolerance), name in zip(tests.OBLIQUE_TOLERANCE.items(), names)]
    scenes.append(((0.5, None), tests.LIGGGHTS_DEFAULT_DEVIATION, "at",
                   "test_strongly_damped_oblique_impact_with_liggghts_defaults_spins_16_percent_beyond_the_impulse_solution"))
    for (restitution, contact), tolerance, kind, test in scenes:
        measured, expected = tests.oblique_wall_impact(restitution, dict(contact or ()))
        errors = [signed(measured[key], expected[key]) for key in expected]
        if kind == "within":
            allowed = " / ".join(f"{tolerance[key]:g}" for key in expected)
        else:
            allowed = " / ".join(f"{tolerance[key][0]:+.4f} ± {tolerance[key][1]:g}" for key in expected)
        law = ", ".join(f"{name} = {str(value).lower()}" for name, value in contact) if contact else "LIGGGHTS' law as it is"
        yield (test, f"oblique 70° sliding, e = {restitution}, {law}, {tests.RESOLVING_FRACTION} T_R: v_t' / ω' vs impulse theory",
               " / ".join(f"{value:+.2e}" for value in errors), allowed)


def main():
    print("| check | measured (relative error) | the test allows | test |")
    print("|---|---|---|---|")
    for rows in (elastic_rows(), restitution_rows(), oblique_rows()):
        for test, check, measured, allowed in rows:
            print(f"| {check} | {measured} | {allowed} | `{test}` |")


if __name__ == "__main__":
    main()
