"""The shipped cases: every file validates, the thesis models report their disruptor
complexity, and the thesis geometry carries particles down the ramp into the container."""
import copy
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from tdem.analysis import compute_analysis, read_run
from tdem.analysis.regions import scene_container
from tdem.case import CaseError, load_case, parse_case, tomllib
from tdem.run.simulation import Simulation
from tolerances import ROUND_OFF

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


def _floor_area(case) -> float:
    """Floor area (m²) of a thesis scene's container, measured on the case's container mesh."""
    container = scene_container(case.name, case.mesh_walls)
    bottom, top = container.z_range
    return container.volume / (top - bottom)


def _solids_volume(case) -> float:
    """Volume (m³) of every sphere the case pours."""
    diameter = {kind.name: kind.diameter for kind in case.particle_types}
    return sum(stream.count * np.pi / 6.0 * diameter[stream.particle_type] ** 3 for stream in case.insertions)


@pytest.mark.parametrize("model", sorted(THESIS_COMPLEXITY_MM))
def test_a_quick_model_pours_the_same_streams_for_less_time_into_a_shorter_container(model):
    """The quick Models A–F: the same two streams (rates, openings, velocity: the same flow over
    the disruptors) for 0.3 of the time into a container half as long, so that the bed, in
    solids per floor area, is 0.6 times as deep as the full one; the large:small count ratio
    (1:3) and everything else are the case's own."""
    full, quick = load_case(f"cases/model_{model}.toml"), load_case(f"cases/model_{model}.toml", quick=True)
    assert quick.name == full.name + "_quick"
    for stream, short in zip(full.insertions, quick.insertions, strict=True):
        assert short.count == round(0.3 * stream.count)
        assert (short.rate, short.region, short.velocity) == (stream.rate, stream.region, stream.velocity)
    assert quick.insertions[1].count == 3 * quick.insertions[0].count
    depth_ratio = (_solids_volume(quick) / _floor_area(quick)) / (_solids_volume(full) / _floor_area(full))
    assert depth_ratio == pytest.approx(0.6, rel=ROUND_OFF, abs=0)
    assert _floor_area(quick) == pytest.approx(0.150 * 0.200, rel=ROUND_OFF, abs=0)
    assert quick.materials == full.materials and quick.simulation["time_step"] == full.simulation["time_step"]
    assert [w.name for w in quick.mesh_walls] == [w.name for w in full.mesh_walls]


def test_the_quick_zhang_pour_keeps_the_depth_and_the_pour_per_floor_area_in_a_narrower_cylinder():
    """The quick Zhang (2001) pour: a cylinder of 12 d instead of 24 d with a quarter of the
    spheres poured at a quarter of the rate from an opening still 0.8 of the container: the bed
    is as deep, it rises as fast (spheres per floor area per second) and the drop is the same."""
    full, quick = load_case("cases/zhang2001.toml"), load_case("cases/zhang2001.toml", quick=True)
    (stream,), (short,) = full.insertions, quick.insertions
    area_ratio = _floor_area(quick) / _floor_area(full)
    assert area_ratio == pytest.approx(0.25, rel=ROUND_OFF, abs=0)
    assert _solids_volume(quick) / _solids_volume(full) == pytest.approx(area_ratio, rel=ROUND_OFF, abs=0)
    assert short.rate / _floor_area(quick) == pytest.approx(stream.rate / _floor_area(full), rel=ROUND_OFF, abs=0)
    container = scene_container(quick.name, quick.mesh_walls)
    assert short.region["radius"] / container.radius == pytest.approx(0.8, rel=ROUND_OFF, abs=0)
    assert short.region["axis_point"] == stream.region["axis_point"] and short.velocity == stream.velocity


def test_a_case_without_a_quick_table_gets_a_tenth_of_each_stream_and_a_bad_one_is_refused():
    raw = tomllib.loads(Path("cases/zhang2001.toml").read_text())
    raw.pop("quick")
    quick = parse_case(raw, source="plain.toml", quick=True)
    assert quick.insertions[0].count == 500 and quick.insertions[0].rate == 3000.0
    raw["quick"] = {"particle_fraction": 0.0}
    with pytest.raises(CaseError, match=r"plain.toml: \[quick\].particle_fraction: must be in \(0.0, 1.0\]"):
        parse_case(raw, source="plain.toml")
    raw["quick"] = {"set": {"wall.nowhere.builder_params": {}}}
    with pytest.raises(CaseError, match=r"plain.toml: \[quick\].set.wall.nowhere.builder_params: no \[\[wall\]\] named"):
        parse_case(raw, source="plain.toml", quick=True)


def test_model_F_starts_pouring_from_the_command_line(tmp_path):
    """`tdem simulate --model F` with the shipped settings, for its first 0.1 s: both openings
    deliver at their rates and the particles land on the ramp."""
    out = tmp_path / "run"
    result = subprocess.run(TDEM + ["simulate", "--model", "F", "--out", str(out), "--no-analysis", "--threads", "1",
                                    "--set", "simulation.duration=0.1",
                                    "--set", "output.snapshot_interval=0"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr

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


def test_the_quick_model_F_pour_forms_a_settled_bed_of_several_layers_in_its_container(tmp_path):
    """`tdem simulate --model F --quick` end to end: 420 large and 1260 small spheres poured from
    the two openings run down the disrupted ramp and come to rest inside the quick container
    (x ∈ [0, 150] mm, y ∈ [−100, 100] mm, above the floor); none is lost or still owed, the run
    stops by itself on the settling criterion long before its 8 s bound, and what lies there is
    a bed, not a layer: more than four large diameters deep, the large spheres touching
    more than six others on average (a single layer on the floor: CN ≈ 0.1) and the small ones
    lower than the large ones (they percolate). At stiffness_scale = 1e-4 (3.2 times fewer steps
    than the quick variant's 1e-3, the step going as G^-1/2; overlaps up to 1.5 % of a diameter)
    to keep the suite short: this checks the pipeline and the bed; the stiffness study checks
    what the stiffness changes."""
    out = tmp_path / "run"
    # one thread: the suite runs a pytest worker per core (tests/conftest.py)
    result = subprocess.run(TDEM + ["simulate", "--model", "F", "--quick", "--out", str(out), "--no-analysis",
                                    "--threads", "1", "--set", "output.snapshot_interval=0",
                                    "--set", "simulation.stiffness_scale=1e-4"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    run = read_run(out)
    with h5py.File(out / "run.h5", "r") as h5:
        final = dict(h5["final"].attrs)
    assert final["status"] == "settled" and final["time"] < 8.0
    assert final["removed"] == 0 and final["insertion_deficit"] == 0
    packing = run.packing
    large, small = packing.mask_of("large"), packing.mask_of("small")
    assert large.sum() == 420 and small.sum() == 1260
    x, y, z = packing.position.T
    clearance = 0.9 * packing.radius  # a resting sphere presses a little into the (softened) walls
    assert np.all((x > clearance) & (x < 0.15 - clearance)), "a particle outside the container in x"
    assert np.all(np.abs(y) < 0.1 - clearance), "a particle outside the container in y"
    assert np.all(z > clearance), "a particle in or under the floor"
    analysis = compute_analysis(run, voronoi=False)
    assert analysis["coordination"]["large"] > 6.0 and analysis["coordination"]["all"] > 3.5
    heights = analysis["mean_vertical_position_m"]
    assert heights["small"] < heights["large"]
    assert analysis["bed_surface_m"] > 4 * 0.020  # more than four large diameters deep
