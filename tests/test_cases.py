"""The shipped cases: every file validates, the thesis models report their disruptor
complexity, and the thesis geometry carries particles down the ramp into the container."""
import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tdem.case import load_case, parse_case, tomllib
from tdem.simulation import Simulation

CASES = sorted(Path("cases").rglob("*.toml"))
THESIS_COMPLEXITY_MM = {"A": 0.0, "B": 50.0, "C": 47.1, "D": 97.1, "E": 97.1, "F": 147.1}
TDEM = [sys.executable, "-c", "import sys; from tdem.cli import main; sys.exit(main())"]


@pytest.mark.parametrize("path", CASES, ids=[path.stem for path in CASES])
def test_every_shipped_case_validates(path):
    case = load_case(path)
    assert case.name == path.stem


@pytest.mark.parametrize("model", sorted(THESIS_COMPLEXITY_MM))
def test_tdem_check_reports_each_models_disruptor_complexity(model):
    result = subprocess.run(TDEM + ["check", f"cases/model_{model}.toml"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert f"disruptor complexity: {THESIS_COMPLEXITY_MM[model]:.1f} mm" in result.stdout
    assert "particles: large 1400, small 4200 (total 5600)" in result.stdout


@pytest.mark.parametrize("path", [Path("cases/model_F.toml"), Path("cases/zhang2001.toml")], ids=lambda p: p.stem)
def test_the_quick_preset_pours_a_tenth_of_each_stream_at_the_same_rate(path):
    full, quick = load_case(path), load_case(path, quick=True)
    assert quick.name == full.name + "_quick"
    for stream, small in zip(full.insertions, quick.insertions):
        assert small.count == round(stream.count / 10)
        assert small.rate == stream.rate and small.region == stream.region
    assert quick.materials == full.materials and quick.simulation["time_step"] == full.simulation["time_step"]


def test_model_F_starts_pouring_from_the_command_line(tmp_path):
    """`tdem simulate --model F` with the shipped settings, for its first 0.1 s: both openings
    deliver at their rates and the particles land on the ramp."""
    out = tmp_path / "run"
    result = subprocess.run(TDEM + ["simulate", "--model", "F", "--out", str(out), "--no-analysis",
                                    "--set", "simulation.duration=0.1",
                                    "--set", "output.snapshot_interval=0"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    import h5py

    with h5py.File(out / "run.h5", "r") as h5:
        final = h5["final"]
        types = final["type"][()]
        position = final["position"][()]
        assert set(h5["walls"]) >= {"thesis.container", "thesis.ramp_floor", "thesis.disruptors"}
        deficit = int(final.attrs["insertion_deficit"])
    # 350 large/s and 1050 small/s; the 30 mm slab holds few 20 mm spheres at once, so a large
    # one may have to wait for room: it is then owed (the deficit), not lost
    assert abs(np.count_nonzero(types == 0) + deficit - 35) <= 1
    assert np.count_nonzero(types == 0) >= 30
    assert abs(np.count_nonzero(types == 1) - 105) <= 1
    assert np.all(position[:, 0] < 0.0) and np.all(position[:, 2] > 0.3)  # still on the upper ramp


def test_spheres_roll_down_the_model_F_ramp_and_stay_above_its_floor():
    """Model F's meshes with a few explicit spheres (soft, for a quick run) dropped on the upper
    ramp: they run downstream along the 30° floor and none falls through it or leaves."""
    raw = tomllib.loads(Path("cases/model_F.toml").read_text())
    raw = copy.deepcopy(raw)
    raw.pop("insertion")
    raw["simulation"].update(duration=0.1, stop_when_settled=False, stiffness_scale=1.0)
    raw["material"][0]["youngs_modulus"] = 1e8
    raw["material"][1]["youngs_modulus"] = 1e9
    # floor height at x: z = 0.54 − (x − x_top) tan 30°, x_top = −0.31641 m
    xs = np.array([-0.28, -0.26, -0.24])
    floor = 0.54 - (xs + 0.31641) * np.tan(np.radians(30.0))
    positions = [[x, y, z + 0.02] for x, z in zip(xs, floor) for y in (-0.04, 0.04)]
    raw["particles"] = [{"particle_type": "large", "positions": positions}]
    sim = Simulation(parse_case(raw, source="cases/model_F.toml"))
    sim.advance(int(0.1 / sim.time_step))
    data = sim.particles(["position", "velocity"])
    x, z = data["position"][:, 0], data["position"][:, 2]
    floor_now = 0.54 - (x + 0.31641) * np.tan(np.radians(30.0))
    assert sim.n_particles == 6 and not sim.removed
    assert np.all(z - floor_now > 0.0099 / np.cos(np.radians(30.0)) - 1e-3)  # resting on, not in, the floor
    assert np.all(data["velocity"][:, 0] > 0.1)  # running downstream


def test_the_quick_model_F_pour_ends_settled_with_every_particle_in_the_container(tmp_path):
    """`tdem simulate --model F --quick` end to end: 140 large and 420 small spheres poured from
    the two openings run down the disrupted ramp and come to rest inside the container
    (x ∈ [0, 300] mm, y ∈ [−100, 100] mm, above the floor); none is lost or still owed, and the
    run stops by itself on the settling criterion long before its 8 s bound. At
    stiffness_scale = 2e-4 (the former default, 2.2 times fewer steps than the shipped 1e-3) to keep
    the suite short: this checks the pipeline; the study checks what the stiffness changes."""
    import h5py

    out = tmp_path / "run"
    result = subprocess.run(TDEM + ["simulate", "--model", "F", "--quick", "--out", str(out), "--no-analysis",
                                    "--set", "output.snapshot_interval=0",
                                    "--set", "simulation.stiffness_scale=2e-4"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    with h5py.File(out / "run.h5", "r") as h5:
        final = h5["final"]
        assert final.attrs["status"] == "settled"
        assert final.attrs["time"] < 8.0
        assert final.attrs["removed"] == 0 and final.attrs["insertion_deficit"] == 0
        types, position, radius = final["type"][()], final["position"][()], final["radius"][()]
    assert np.count_nonzero(types == 0) == 140 and np.count_nonzero(types == 1) == 420
    x, y, z = position.T
    clearance = 0.9 * radius  # a resting sphere presses a little into the (softened) walls
    assert np.all((x > clearance) & (x < 0.3 - clearance)), "a particle outside the container in x"
    assert np.all(np.abs(y) < 0.1 - clearance), "a particle outside the container in y"
    assert np.all(z > clearance), "a particle in or under the floor"
