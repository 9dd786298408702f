"""tdem compare: runs grouped by model up to the seed (mean ± sd), trends and differences called real
only beyond the seed-to-seed spread, the thesis' conclusions checked, tables and plots written."""
import json

import numpy as np
import pytest

from tdem.analysis.compare import (REAL_STANDARD_ERRORS, compare_runs, difference_is_real, group_runs,
                                   pooled_spread, trend)
from tdem.analysis.thesis import load_thesis_tables
from tdem.cli import main
from tdem.geometry.models import disruptor_complexity_mm
from tolerances import ROUND_OFF

CN_ROUND_OFF = 5e-15  # coordination numbers of ~4: a few ulp (4.4e-16 measured)

THESIS = load_thesis_tables()
COMPLEXITY_MM = {key: disruptor_complexity_mm(key) for key in "ABCDEF"}  # as compare measures them
SPREAD = 0.01  # run-to-run scatter of the synthetic values
SEED_OFFSETS = (-SPREAD, 0.0, SPREAD)  # three seeds per model: sample standard deviation = SPREAD
CN_SLOPE_PER_MM = 0.002
WITHIN_SPREAD_SLOPE_PER_MM = 1e-6  # a trend far below its standard error (≈ 5e-5 per mm here)
Z_SLOPE_PER_MM = -5e-5
Z_SPREAD_FRACTION = 0.01  # heights scatter by 1e-4 m
LACEY_SLOPE_PER_MM = 0.001  # mixing improves with complexity, far beyond the spread


def synthetic_values(c, offset):
    """analysis.json quantities of one run of a model of complexity c (mm)."""
    return {"cn_all": 3.7 + CN_SLOPE_PER_MM * c + offset, "cn_large": 6.8 - CN_SLOPE_PER_MM * c + offset,
            "cn_small": 2.7 + WITHIN_SPREAD_SLOPE_PER_MM * c + offset, "cn_large_large": 4.6 + offset,
            "cn_small_small": 2.3 + WITHIN_SPREAD_SLOPE_PER_MM * c + offset,
            "mean_z_small_m": 0.136 + Z_SLOPE_PER_MM * c + Z_SPREAD_FRACTION * offset,
            "phi": 0.62 + offset, "lpd_all": 0.39 + offset, "lacey": 0.3 + LACEY_SLOPE_PER_MM * c + offset}


def write_synthetic_run(run_dir, model, seed, offset, duration=8.0):
    """A run folder holding only case.toml and analysis.json (compare needs nothing else)."""
    run_dir.mkdir(parents=True)
    (run_dir / "case.toml").write_text(
        f'[simulation]\nname = "model_{model}"\nseed = {seed}\nduration = {duration}\n'
        f'[[wall]]\nname = "scene"\nbuilder = "model_{model}"\nmaterial = "wall"\n')
    v = synthetic_values(COMPLEXITY_MM[model], offset)
    analysis = {
        "case_name": f"model_{model}", "n_particles": {"all": 4, "large": 1, "small": 3},
        "type_diameter_m": {"large": 0.02, "small": 0.005},
        "coordination": {"all": v["cn_all"], "large": v["cn_large"], "small": v["cn_small"],
                         "large-large": v["cn_large_large"], "small-small": v["cn_small_small"]},
        "mean_vertical_position_m": {"small": v["mean_z_small_m"]},
        "packing_density": {"global": v["phi"], "control_volume_m3": 0.01 * (1 + offset)},
        "local_packing_density": {"all": v["lpd_all"], "large": 0.59, "small": 0.33,
                                  "mean_cell_volume_m3": 2e-6},
        "rdf": {"large": {"peaks": {"split_second_peak": model != "F"}}},
        "segregation": {"lacey": {"type": "small", "index": v["lacey"]}},
    }
    (run_dir / "analysis.json").write_text(json.dumps(analysis))
    return run_dir


@pytest.fixture(scope="module")
def seeded_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    return [write_synthetic_run(root / f"model_{m}-s{k}", m, k + 1, offset)
            for m in "ABCDEF" for k, offset in enumerate(SEED_OFFSETS)]


def test_statistics_against_hand_computed_values():
    samples = [[1.0, 2.0, 3.0], [5.0, 7.0], [4.0]]
    # pooled: (2 + 2) squared deviations over (2 + 1) degrees of freedom
    assert pooled_spread(samples) == pytest.approx(np.sqrt(4.0 / 3.0), rel=ROUND_OFF, abs=0)
    assert pooled_spread([[1.0], [2.0]]) is None
    c = [0.0, 50.0, 100.0]
    fit = trend(c, samples)
    x = np.repeat(c, [3, 2, 1])
    slope, intercept = np.polyfit(x, np.concatenate(samples), 1)
    assert fit["slope_per_mm"] == pytest.approx(slope, rel=ROUND_OFF, abs=0) and fit["intercept"] == pytest.approx(intercept, rel=ROUND_OFF, abs=0)
    error = np.sqrt(4.0 / 3.0) / np.sqrt(np.sum((x - x.mean()) ** 2))
    assert fit["slope_standard_error"] == pytest.approx(error, rel=ROUND_OFF, abs=0)
    assert fit["real"] == (abs(slope) > REAL_STANDARD_ERRORS * error)
    assert fit["change_over_range"] == pytest.approx(100.0 * slope, rel=ROUND_OFF, abs=0)
    assert trend(c, [[1.0], [2.0], [3.0]])["real"] is None  # one run per model: no spread
    assert difference_is_real([1.0, 1.2], [1.5, 1.7], spread=0.1) is True  # 0.5 > 2·0.1·1
    assert difference_is_real([1.0, 1.2], [1.1, 1.3], spread=0.1) is False
    assert difference_is_real([1.0], [2.0], spread=None) is None


def test_runs_of_a_model_with_different_seeds_are_grouped(seeded_runs, tmp_path):
    groups = group_runs(seeded_runs + [seeded_runs[0]])  # a folder given twice counts once
    assert [g.thesis_key for g in groups] == ["A", "C", "B", "D", "E", "F"]  # by complexity
    assert all(len(g.run_dirs) == 3 and sorted(g.seeds) == [1, 2, 3] for g in groups)
    for g in groups:  # complexity measured on the model's meshes: the thesis' numbers
        assert g.complexity_mm == pytest.approx(THESIS["models"][g.thesis_key]["complexity_mm"], abs=0.05)
    backwards = group_runs([folder.resolve() for folder in reversed(seeded_runs)])  # another order and spelling
    assert [[d.resolve() for d in g.run_dirs] for g in backwards] == [[d.resolve() for d in g.run_dirs] for g in groups]
    assert [g.analyses for g in backwards] == [g.analyses for g in groups]  # so the same means, to the bit
    other = write_synthetic_run(tmp_path / "model_A-long", "A", 9, 0.0, duration=20.0)
    labels = sorted(g.label for g in group_runs(seeded_runs[:3] + [other]))
    assert labels == ["model_A #1", "model_A #2"]  # another duration: another group


def test_comparison_tables_and_verdicts(seeded_runs, tmp_path):
    markdown = compare_runs(seeded_runs, out_dir=tmp_path / "cmp")
    data = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    cn_all = data["quantities"]["cn_all"]
    assert cn_all["spread"] == pytest.approx(SPREAD, abs=CN_ROUND_OFF)
    row_a, row_f = cn_all["groups"]["model_A"], cn_all["groups"]["model_F"]
    assert row_a["mean"] == pytest.approx(3.7, abs=CN_ROUND_OFF) and row_a["sd"] == pytest.approx(SPREAD, abs=CN_ROUND_OFF) and row_a["n"] == 3
    assert row_f["differs_from_reference"] is True  # 0.29 apart, far beyond the spread
    assert data["quantities"]["cn_large_large"]["groups"]["model_F"]["differs_from_reference"] is False
    verdicts = {(c["number"], c["quantity"]): c for c in data["conclusions"]}
    rise = verdicts[("1", "cn_all")]["ours"]
    assert rise["slope_per_mm"] == pytest.approx(CN_SLOPE_PER_MM, rel=ROUND_OFF, abs=0) and rise["real"] is True
    assert verdicts[("1", "cn_all")]["verdict"] == "agrees"
    assert verdicts[("2", "cn_large")]["verdict"] == "disagrees"  # ours falls, beyond the spread
    assert verdicts[("3", "cn_small")]["verdict"] == "not confirmed: within the spread"
    assert verdicts[("4", "cn_large_large")]["verdict"] == "agrees"
    small_small = verdicts[("4", "cn_small_small")]["ours"]
    assert small_small["slope_per_mm"] > 0 and small_small["real"] is False  # a rise within the spread
    assert verdicts[("4", "cn_small_small")]["verdict"] == "agrees"
    assert verdicts[("5", "mean_z_small_m")]["verdict"] == "agrees"
    assert verdicts[("6", "rdf_large_split_second_peak")]["verdict"] == "partly: 15 of 18 runs"
    # beyond the thesis' conclusions: mixing rises with complexity, the packing density does not move
    questions = {q["quantity"]: q for q in data["open_questions"]}
    assert questions["lacey_small"]["ours"]["slope_per_mm"] == pytest.approx(LACEY_SLOPE_PER_MM, rel=ROUND_OFF, abs=0)
    assert questions["lacey_small"]["verdict"] == "rises"
    assert questions["global_packing_density"]["verdict"] == "no change beyond the spread"
    assert "## Beyond the thesis' conclusions" in markdown
    # Table 2 in the thesis' shape: models as columns, "ours ± sd (thesis)", † beyond the spread
    table2 = markdown.split("## Table 2")[1].split("##")[0]
    assert "A (0)" in table2.replace("model_", "") and "F (147.1)" in table2.replace("model_", "")
    row = next(line for line in table2.splitlines() if line.startswith("| CN all |"))
    assert "3.7 ± 0.01 (3.701)" in row and f"{3.7 + CN_SLOPE_PER_MM * COMPLEXITY_MM['F']:.4g} ± 0.01 † (3.846)" in row
    table4 = markdown.split("## Table 4")[1].split("##")[0]
    assert "(0.6232)" in table4 and "(1)" in table4  # control volume as a ratio to Model A
    for quantity in ("cn_all", "cn_large", "cn_small", "mean_z_small_m", "global_packing_density"):
        assert (tmp_path / "cmp" / "plots" / f"compare_{quantity}.png").stat().st_size > 1000
        assert f"plots/compare_{quantity}.png" in markdown
    assert (tmp_path / "cmp" / "compare.md").read_text() == markdown


def test_one_run_per_model_leaves_the_trends_undetermined(seeded_runs):
    single = seeded_runs[1::3]  # the middle seed of each model
    markdown = compare_runs(single)
    assert "undetermined: no model was run twice" in markdown
    assert "3.7 (3.701)" in markdown  # no ± without a spread


def test_cli_compare_writes_the_table_and_plots(seeded_runs, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["compare", *map(str, seeded_runs[:6]), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "## Table 2" in printed and (out / "compare.md").read_text().strip() == printed.strip()
    assert (out / "plots" / "compare_cn_all.png").is_file()
