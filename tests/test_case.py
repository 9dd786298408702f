"""Case files: every invalid input is refused before anything runs, naming the key."""
import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tdem.case import CaseError, load_case, parse_case, parse_override, resolved_toml, tomllib

CASES = Path(__file__).resolve().parents[1] / "cases"

VALID = {
    "simulation": {"duration": 0.1, "domain_min": [-0.1, -0.1, -0.1], "domain_max": [0.1, 0.1, 0.1]},
    "material": [{"name": "grain", "youngs_modulus": 7e10, "poisson_ratio": 0.3, "density": 2700.0},
                 {"name": "steel", "youngs_modulus": 2e11, "poisson_ratio": 0.3, "density": 7800.0}],
    "interaction": [{"materials": ["grain", "grain"], "restitution": 0.3, "friction": 0.5},
                    {"materials": ["steel", "grain"], "restitution": 0.5, "friction": 0.3}],
    "particle_type": [{"name": "bead", "diameter": 0.01, "material": "grain"}],
    "wall": [{"name": "floor", "material": "steel",
              "plane": {"point": [0, 0, 0], "normal": [0, 0, 2]}}],
    "particles": [{"particle_type": "bead", "positions": [[0, 0, 0.01], [0.02, 0, 0.01]]}],
}


def mutated(change):
    raw = copy.deepcopy(VALID)
    change(raw)
    return raw


def refusal(raw):
    with pytest.raises(CaseError) as caught:
        parse_case(raw, source="bad.toml")
    return caught.value


def test_a_valid_case_resolves_with_defaults_filled_in():
    case = parse_case(VALID, source="good.toml")
    assert case.simulation["time_step"] == "auto"
    assert case.simulation["rayleigh_fraction"] == 0.2
    assert case.plane_walls[0].normal == (0.0, 0.0, 1.0)  # normalised
    assert case.n_explicit_particles == 2
    again = parse_case(tomllib.loads(resolved_toml(case)), source="resolved.toml")
    assert again.resolved == case.resolved


@pytest.mark.parametrize("change, key, reason", [
    (lambda raw: raw["simulation"].update(durations=1.0), "[simulation].durations", "unknown key"),
    (lambda raw: raw.update(simulations={}), "simulations", "unknown table"),
    (lambda raw: raw["material"][0].update(possion_ratio=0.3), "possion_ratio", "unknown key"),
    (lambda raw: raw["simulation"].pop("duration"), "[simulation].duration", "missing required key"),
    (lambda raw: raw["material"][1].pop("density"), "[[material]] #2 ('steel').density", "missing"),
    (lambda raw: raw["simulation"].update(duration="long"), "[simulation].duration", "must be a number"),
    (lambda raw: raw["simulation"].update(gravity=[0, -9.81]), "[simulation].gravity", "three numbers"),
    (lambda raw: raw["simulation"].update(stop_when_settled=1), "stop_when_settled", "true or false"),
    (lambda raw: raw["particle_type"][0].update(diameter=-0.01), "diameter", "must be > 0"),
    (lambda raw: raw["material"][0].update(youngs_modulus=0.0), "youngs_modulus", "must be > 0"),
    (lambda raw: raw["interaction"][0].update(restitution=0.0), "restitution", "(0.0, 1.0]"),
    (lambda raw: raw["interaction"][0].update(restitution=1.2), "restitution", "(0.0, 1.0]"),
    (lambda raw: raw["material"][0].update(poisson_ratio=0.5), "poisson_ratio", "[0.0, 0.5)"),
    (lambda raw: raw["material"][0].update(poisson_ratio=-0.1), "poisson_ratio", "[0.0, 0.5)"),
    (lambda raw: raw["interaction"][0].update(friction=-0.1), "friction", "must be >= 0"),
    (lambda raw: raw["simulation"].update(seed=-1), "[simulation].seed", "must be >= 0"),  # found by the fuzz test
    (lambda raw: raw["particle_type"][0].update(material="glass"), "material", "no [[material]] named 'glass'"),
    (lambda raw: raw["wall"][0].update(material="glass"), "material", "no [[material]] named 'glass'"),
    (lambda raw: raw["interaction"][1].update(materials=["steel", "glas"]), "materials", "'glas'"),
    (lambda raw: raw["interaction"].pop(1), "[[interaction]]", "missing interaction for materials ['grain', 'steel']"),
    (lambda raw: raw["particles"][0].update(particle_type="rock"), "particle_type", "no [[particle_type]] named 'rock'"),
    (lambda raw: raw["particles"][0]["positions"].append([0.005, 0, 0.01]), "positions[2]", "overlaps"),
    (lambda raw: raw["particles"][0]["positions"].append([0.5, 0, 0]), "positions[2]", "outside the domain"),
    (lambda raw: raw["particles"][0].update(velocities=[[0, 0, 0]]), "velocities", "has 1 vectors"),
    (lambda raw: raw["simulation"].update(domain_max=[0.1, -0.2, 0.1]), "domain_max", "must exceed domain_min"),
    (lambda raw: raw["wall"][0]["plane"].update(normal=[0, 0, 0]), "normal", "zero vector"),
    (lambda raw: raw["wall"][0].pop("plane"), "[[wall]] #1 ('floor')", "exactly one of plane"),
    (lambda raw: raw["material"].append(dict(raw["material"][0])), "name", "duplicate material name"),
    (lambda raw: raw["contact"].update(model="hook") if "contact" in raw else raw.update(contact={"model": "hook"}),
     "[contact].model", "must be one of 'hertz_mindlin'"),
    (lambda raw: raw["simulation"].update(time_step="fast"), "[simulation].time_step", "or 'auto'"),
    (lambda raw: raw["simulation"].update(duration=float("nan")), "duration", "must be finite"),
])
def test_invalid_case_is_refused_naming_the_key(change, key, reason):
    error = refusal(mutated(change))
    message = str(error)
    assert message.startswith("bad.toml: ")
    assert key in message, message
    assert reason in message, message


@pytest.mark.parametrize("change, key", [
    (lambda raw: raw["material"][0].update(density=1e300), ".diameter"),  # a mass beyond floats: the size named
    (lambda raw: raw["material"][0].update(youngs_modulus=1e200), "youngs_modulus"),  # E² in the Hertz time
], ids=["density", "youngs modulus"])
def test_values_whose_derived_quantities_overflow_are_refused_naming_the_key(change, key):
    """Found by the fuzz test: such values left RuntimeWarnings (overflow in the effective mass,
    rolling inertia, Hertz time) and a scene of infinities. Refused before anything runs, in one
    line naming the key, and without a warning."""
    import warnings

    from tdem.scene import build_scene

    case = parse_case(mutated(change), source="bad.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(CaseError) as refused:
            build_scene(case)
    message = str(refused.value)
    assert message.startswith("bad.toml: ") and key in message and "64-bit floats" in message, message
    assert "\n" not in message


def test_overrides_are_validated_like_the_file():
    case = parse_case(VALID, overrides={"simulation.duration": 0.5, "material.grain.density": 2500.0,
                                        "interaction[0].friction": 0.1})
    assert case.simulation["duration"] == 0.5
    assert case.material("grain").density == 2500.0
    assert case.interaction("grain", "grain").friction == 0.1
    with pytest.raises(CaseError, match="poisson_ratio"):
        parse_case(VALID, overrides={"material.grain.poisson_ratio": 0.7})
    with pytest.raises(CaseError, match="no \\[\\[material\\]\\] named 'sand'"):
        parse_case(VALID, overrides={"material.sand.density": 1.0})
    assert parse_override("simulation.duration=0.25") == ("simulation.duration", 0.25)
    assert parse_override("simulation.time_step=auto") == ("simulation.time_step", "auto")


def test_unreadable_and_malformed_files_are_refused(tmp_path):
    with pytest.raises(CaseError, match="cannot read"):
        load_case(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[simulation\nduration = 1\n")
    with pytest.raises(CaseError, match="not valid TOML"):
        load_case(broken)


@pytest.mark.parametrize("command", [["check"], ["export", "liggghts", "--out", "deck"]])
def test_a_case_given_twice_or_not_at_all_is_one_line_saying_how_to_give_it(command, tmp_path):
    for source, said in (([], "give a case"), (["cases/examples/box_drop.toml", "--model", "F"], "give the case once"),
                         (["cases/examples/box_drop.toml", "--case", "cases/model_A.toml"], "give the case once")):
        arguments = [str(tmp_path / "deck") if argument == "deck" else argument for argument in command + source]
        done = subprocess.run([sys.executable, "-m", "tdem.cli", *arguments], capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parents[1])
        assert done.returncode == 1 and said in done.stderr and "PATH, --case PATH or --model NAME" in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "deck").exists()


def test_tdem_check_prints_the_time_step_and_fails_cleanly_on_a_bad_case(tmp_path):
    good = subprocess.run([sys.executable, "-m", "tdem.cli", "check", "cases/examples/box_drop.toml"],
                          capture_output=True, text=True)
    assert good.returncode == 0, good.stderr
    for expected in ("Rayleigh time", "Hertz contact time", "time step", "dt/T_R = 0.200", "particles: bead 150"):
        assert expected in good.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text(open("cases/examples/box_drop.toml").read().replace("poisson_ratio = 0.25", "poisson_ratio = 0.6"))
    result = subprocess.run([sys.executable, "-m", "tdem.cli", "check", str(bad)], capture_output=True, text=True)
    assert result.returncode == 1
    assert "poisson_ratio" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_tdem_check_counts_the_steps_the_run_takes(tmp_path):
    """0.001 s at dt = 1 µs is 1000 steps, though 0.001 / 1e-6 = 1000.0000000000001 in floating point:
    the check's count is the run's."""
    settings = ["--set", "simulation.time_step=1e-6", "--set", "simulation.duration=0.001",
                "--set", "simulation.stop_when_settled=false"]
    checked = subprocess.run([sys.executable, "-m", "tdem.cli", "check", "cases/examples/box_drop.toml", *settings],
                             capture_output=True, text=True)
    assert "steps for duration 0.001 s: 1000 " in checked.stdout, checked.stdout
    ran = subprocess.run([sys.executable, "-m", "tdem.cli", "simulate", "--case", "cases/examples/box_drop.toml",
                          *settings, "--quiet", "--no-analysis", "--out", str(tmp_path / "run")],
                         capture_output=True, text=True)
    assert ran.returncode == 0, ran.stderr
    from tdem.io.run_folder import read_snapshot

    assert int(read_snapshot(tmp_path / "run")["step"]) == 1000  # the final state


def test_an_unsafe_time_step_is_warned_about():
    case = parse_case(VALID, overrides={"simulation.rayleigh_fraction": 0.5})
    from tdem.scene import build_scene

    warnings = build_scene(case).step.warnings()
    assert any("exceeds 0.3 T_R" in warning for warning in warnings)
    assert not build_scene(parse_case(VALID)).step.warnings()


def test_the_version_is_printed():
    import subprocess
    import sys

    import tdem

    result = subprocess.run([sys.executable, "-m", "tdem.cli", "--version"], capture_output=True, text=True)
    assert result.returncode == 0
    assert result.stdout.strip() == f"tdem {tdem.__version__}"


def test_the_explicit_particle_overlap_search_finds_every_close_pair_brute_force_does():
    """The NumPy cell search behind the overlap refusal against all N² distances."""
    from tdem.case.checks import _pairs_within

    rng = np.random.default_rng(7)
    for n, reach in [(400, 0.08), (300, 0.3), (2, 2.0), (1, 0.1)]:
        positions = rng.random((n, 3)) * [1.0, 0.5, 2.0]
        first, second = _pairs_within(positions, reach)
        close = np.linalg.norm(positions[first] - positions[second], axis=1) < reach
        found = set(zip(first[close].tolist(), second[close].tolist()))
        distance = np.linalg.norm(positions[:, None] - positions[None], axis=-1)
        expected = {(i, j) for i in range(n) for j in range(i + 1, n) if distance[i, j] < reach}
        assert found == expected
        assert np.all(first < second) and np.all(np.diff(first) >= 0)


def test_a_binary_file_given_as_a_case_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "bed.h5"
    path.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(range(256)))
    with pytest.raises(CaseError) as error:
        load_case(path)
    assert error.value.file == str(path) and "not a text file" in error.value.reason
    done = subprocess.run([sys.executable, "-m", "tdem.cli", "check", str(path)], capture_output=True, text=True)
    assert done.returncode == 1 and str(path) in done.stderr and "utf-8' codec" not in done.stderr


def test_a_step_beyond_one_rayleigh_time_is_refused_unless_meant():
    from tdem.scene import build_scene

    case = load_case(CASES / "examples" / "box_drop.toml", overrides={"simulation.time_step": 0.01})
    with pytest.raises(CaseError) as error:
        build_scene(case)
    assert error.value.key == "[simulation].time_step" and "Rayleigh times" in error.value.reason
    assert "accept_time_step_beyond_rayleigh_time" in error.value.reason
    meant = load_case(CASES / "examples" / "box_drop.toml", overrides={
        "simulation.time_step": 0.01, "simulation.accept_time_step_beyond_rayleigh_time": True})
    assert build_scene(meant).step.rayleigh_fraction > 1.0
    done = subprocess.run([sys.executable, "-m", "tdem.cli", "check", "--set", "simulation.time_step=0.01",
                           str(CASES / "examples" / "box_drop.toml")], capture_output=True, text=True)
    assert done.returncode == 1 and "[simulation].time_step" in done.stderr


@pytest.mark.parametrize("where, place", [
    ("a sphere", [0.02 - 0.01 * (1.0 - 0.004), 0.0, 0.01]),  # beside positions[1]
    ("the floor", [0.05, 0.0, 0.005 * (1.0 - 2 * 0.004)]),  # radius 5 mm above the plane z = 0
])
def test_explicit_particles_may_overlap_as_a_settled_bed_does_and_no_more(where, place):
    """0.4 % of d taken (a bed settled elsewhere), twice the bound refused naming the key; both
    against a sphere and against a wall."""
    case = parse_case(mutated(lambda raw: raw["particles"][0]["positions"].append(place)), source="bed.toml")
    assert case.n_explicit_particles == 3
    deeper = mutated(lambda raw: (raw["particles"][0]["positions"].append(place),
                                  raw["simulation"].update(max_initial_overlap_ratio=0.002)))
    error = refusal(deeper)
    assert error.key == "[[particles]] #1.positions[2]"
    assert "0.4 % of the smaller diameter" in error.reason and "max_initial_overlap_ratio = 0.002" in error.reason
    assert ("floor" in error.reason) == (where == "the floor")
