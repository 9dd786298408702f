"""analyze_run and compare_runs on a synthetic run folder: a simple cubic bed filling the Model A
container, whose every quantity is known."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tdem.analysis import analyze_run, compare_runs
from lattices import MODEL_A_CASE_TOML, box_mesh, simple_cubic, write_run
from tolerances import COORDINATE_ROUND_OFF_M, ROUND_OFF
from tdem.analysis.rdf import THESIS_BIN_WIDTH_DIAMETERS

D_LARGE, D_SMALL = 0.02, 0.005  # m
LAYERS = 8
# a peak is placed at its bin's centre, at most half a bin from the shell (0.5, 0.1, 0.5 bins measured)
PEAK_TOLERANCE_M = 0.5 * THESIS_BIN_WIDTH_DIAMETERS * D_LARGE + COORDINATE_ROUND_OFF_M


@pytest.fixture(scope="module")
def sc_bed(tmp_path_factory):
    """Large spheres on a simple cubic lattice filling x∈[0, 0.3], y∈[−0.1, 0.1] (15 × 10 columns),
    8 layers; a few small spheres in the top layer's corner only, so the bulk is monosized."""
    run_dir = tmp_path_factory.mktemp("model_A-run")
    large = simple_cubic(D_LARGE, (15, 10, LAYERS), origin=(D_LARGE / 2, -0.1 + D_LARGE / 2, D_LARGE / 2))
    small = np.array([[0.295, 0.095, LAYERS * D_LARGE + 0.0025], [0.295, 0.085, LAYERS * D_LARGE + 0.0025]])
    pos = np.concatenate([large, small])
    types = np.r_[np.zeros(len(large), int), np.ones(len(small), int)]
    radius = np.where(types == 0, D_LARGE / 2, D_SMALL / 2)
    walls = {"container": box_mesh((0.0, -0.1, 0.0), (0.3, 0.1, 0.4))}
    write_run(run_dir, pos, radius, types, ["large", "small"], [D_LARGE, D_SMALL], case_name="model_A",
              case_toml=MODEL_A_CASE_TOML, walls=walls, time_s=6.0)
    analysis = analyze_run(run_dir)
    return run_dir, analysis, len(large)


def test_analysis_json_has_the_interface_layout(sc_bed):
    run_dir, _, n_large = sc_bed
    data = json.loads((run_dir / "analysis.json").read_text())
    assert data["n_particles"] == {"all": n_large + 2, "large": n_large, "small": 2}
    for key in ["all", "large", "small", "large-large", "large-small", "small-large", "small-small", "contact_tolerance"]:
        assert key in data["coordination"]
    assert {"global", "control_volume_m3", "control_region"} <= set(data["packing_density"])
    assert {"all", "large", "small", "mean_cell_volume_m3"} <= set(data["local_packing_density"])
    assert {"all", "large", "small"} <= set(data["mean_vertical_position_m"])
    assert set(data["rdf"]) == {"large", "small"}
    assert len(data["rdf"]["large"]["r_m"]) == len(data["rdf"]["large"]["g"]) == 250


def test_simple_cubic_bed_quantities(sc_bed):
    _, a, n_large = sc_bed
    # control region: floor to bed surface (8 layers) less 2 d: whole lattice cells, φ = π/6
    assert a["bed_surface_m"] == pytest.approx(LAYERS * D_LARGE, rel=ROUND_OFF, abs=0)
    assert a["packing_density"]["global"] == pytest.approx(np.pi / 6, rel=ROUND_OFF, abs=0)
    assert a["packing_density"]["control_volume_m3"] == pytest.approx(0.3 * 0.2 * (LAYERS - 2) * D_LARGE, rel=ROUND_OFF, abs=0)
    # every large sphere: 6 minus the missing neighbours at the lattice faces (walls not counted)
    faces = 2 * (10 * LAYERS + 15 * LAYERS + 15 * 10)
    assert a["coordination"]["large-large"] == pytest.approx((6 * n_large - faces) / n_large, rel=ROUND_OFF, abs=0)
    # wall contacts: the floor (plane and container mesh floor both), the 4 side walls
    touching_container = 15 * 10 + 2 * (10 * LAYERS + 15 * LAYERS)
    assert a["wall_contacts"]["per_wall"]["floor"] == 15 * 10
    assert a["wall_contacts"]["per_wall"]["container"] == touching_container
    # interior radical cells of a simple cubic lattice are cubes of edge d
    assert a["local_packing_density"]["large"] == pytest.approx(np.pi / 6, rel=ROUND_OFF, abs=0)
    assert a["local_packing_density"]["mean_cell_volume_m3"] == pytest.approx(D_LARGE**3, rel=ROUND_OFF, abs=0)
    histogram = a["local_packing_density"]["cell_volume_histogram"]["large"]
    assert sum(histogram["count"]) == a["local_packing_density"]["n_cells_used"]  # the small ones touch the lid
    assert histogram["edges_m3"][0] <= D_LARGE**3 <= histogram["edges_m3"][-1]
    assert a["mean_vertical_position_m"]["large"] == pytest.approx(LAYERS * D_LARGE / 2, rel=ROUND_OFF, abs=0)
    peaks = a["rdf"]["large"]["peaks"]
    assert peaks["first_peak_m"] == pytest.approx(D_LARGE, abs=PEAK_TOLERANCE_M)
    # simple cubic shells at d, √2 d, √3 d, 2 d, nothing between
    assert peaks["sqrt3_peak_m"] == pytest.approx(np.sqrt(3) * D_LARGE, abs=PEAK_TOLERANCE_M)
    assert peaks["two_d_peak_m"] == pytest.approx(2 * D_LARGE, abs=PEAK_TOLERANCE_M)
    r, g = np.array(a["rdf"]["large"]["r_m"]) / D_LARGE, np.array(a["rdf"]["large"]["g"], dtype=float)
    assert g[np.abs(r - np.sqrt(2)) < 0.02].max() > 1
    assert np.all(g[(r > 1.05) & (r < 1.38)] == 0)


def test_report_and_plots_are_written_with_the_thesis_values(sc_bed):
    run_dir, _, _ = sc_bed
    report = (run_dir / "report.md").read_text()
    assert "Beside the thesis" in report and "3.701" in report  # Model A's CN of all particles
    for name in ["rdf_large.png", "rdf_small.png", "cn_histogram.png", "vertical_profiles.png",
                 "cell_volume_histogram.png"]:
        assert (run_dir / "plots" / name).stat().st_size > 1000
        assert f"plots/{name}" in report


def test_compare_runs_puts_thesis_values_beside_each_model(sc_bed):
    run_dir, a, _ = sc_bed
    table = compare_runs([run_dir, run_dir])  # the same folder twice is one run
    runs = next(line for line in table.splitlines() if line.startswith("| model_A |"))
    assert f"| 1 | None | {run_dir.name} |" in runs  # one run (no seed in this case file)
    table4 = table.split("## Table 4")[1].split("##")[0]
    row = next(line for line in table4.splitlines() if line.startswith("| A (0) |"))
    assert f"{a['packing_density']['global']:.4g} (0.6232)" in row
    table2 = table.split("## Table 2")[1].split("##")[0]
    assert f"{a['coordination']['all']:.4g} (3.701)" in table2


def test_analysis_does_not_import_taichi():
    code = "import sys, tdem.analysis; assert not any(name in sys.modules for name in ('taichi', 'quadrants', 'taichi_forge')), 'taichi imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_benchmark_bed_is_analysed_end_to_end(tmp_path, capsys):
    """The timing script (bench/analysis_speed.py) on a small bed: a run folder of exactly the
    asked-for spheres, analysed."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    from analysis_speed import main

    assert main(["--particles", "12000", "--out", str(tmp_path)]) == 0
    assert "whole analyze_run" in capsys.readouterr().out
    data = json.loads((tmp_path / "bed" / "analysis.json").read_text())
    assert data["n_particles"]["all"] == 12000
    assert data["local_packing_density"]["n_cells_used"] > 0


def test_tdem_analyze_reports_a_bed_too_thin_for_a_control_region(tmp_path):
    """One layer of large spheres on the container floor (what a --quick pour leaves): the bed
    surface less the margin leaves no control region, so there is no global packing density,
    and `tdem analyze` says so instead of failing."""
    run_dir = tmp_path / "model_A_quick-run"
    layer = simple_cubic(D_LARGE, (15, 10, 1), origin=(D_LARGE / 2, -0.1 + D_LARGE / 2, D_LARGE / 2))
    write_run(run_dir, layer, np.full(len(layer), D_LARGE / 2), np.zeros(len(layer), int), ["large", "small"],
              [D_LARGE, D_SMALL], case_name="model_A", case_toml=MODEL_A_CASE_TOML,
              walls={"container": box_mesh((0.0, -0.1, 0.0), (0.3, 0.1, 0.4))}, time_s=1.0)
    result = subprocess.run([sys.executable, "-c", "import sys; from tdem.cli import main; sys.exit(main())",
                             "analyze", str(run_dir)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "no packing density" in result.stdout
    assert json.loads((run_dir / "analysis.json").read_text())["packing_density"]["global"] is None


def test_a_quick_bed_is_measured_in_its_own_shorter_container(tmp_path):
    """A run of a quick variant holds its container (half as long: x ∈ [0, 0.15] m); the
    control region and the tessellation domain are that container, not the full scene's: the
    same simple cubic lattice filling it has φ = π/6 (the full 0.3 m container would give half)."""
    run_dir = tmp_path / "model_A_quick-run"
    large = simple_cubic(D_LARGE, (7, 10, LAYERS), origin=(0.005 + D_LARGE / 2, -0.1 + D_LARGE / 2, D_LARGE / 2))
    walls = {"thesis.container": box_mesh((0.005, -0.1, 0.0), (0.145, 0.1, 0.4))}
    write_run(run_dir, large, D_LARGE / 2, 0, ["large"], [D_LARGE], case_name="model_A_quick",
              case_toml=MODEL_A_CASE_TOML.replace('"model_A"', '"model_A_quick"'), walls=walls, time_s=3.0)
    a = analyze_run(run_dir)
    assert a["packing_density"]["global"] == pytest.approx(np.pi / 6, rel=ROUND_OFF, abs=0)
    assert a["packing_density"]["control_volume_m3"] == pytest.approx(0.14 * 0.2 * (LAYERS - 2) * D_LARGE, rel=ROUND_OFF, abs=0)
    assert a["local_packing_density"]["large"] == pytest.approx(np.pi / 6, rel=ROUND_OFF, abs=0)
    assert "x∈[0.005, 0.145] m" in a["packing_density"]["control_region"]


def test_particles_that_left_the_domain_are_reported_beside_the_counts(sc_bed, tmp_path):
    """A sphere thrown out of the scene (a run's log.jsonl, `removed_particles`) is named in
    analysis.json and report.md: the counts are of the particles left in the bed."""
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(sc_bed[0], run_dir)
    thrown = {"id": 9, "time": 3.8, "position": [0.4005, 0.1224, 0.2165], "velocity": [1.4, 0.2, -2.3]}
    (run_dir / "log.jsonl").write_text(json.dumps({"time": 0.0, "step": 0}) + "\n"
                                       + json.dumps({"removed_particles": [thrown]}) + "\n")
    analysis = analyze_run(run_dir, plots=False)
    assert analysis["left_domain"] == {"count": 1, "time_s": [3.8], "position_m": [thrown["position"]]}
    assert analysis["n_particles"] == sc_bed[1]["n_particles"]
    report = (run_dir / "report.md").read_text()
    assert "1 particle(s) left the simulation domain during the run" in report and "t = 3.8 s" in report
