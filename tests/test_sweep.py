"""`tdem study sweep`: any case key over values, scenes × values × seeds, each quantity's change
with `tdem compare`'s verdict, and the thesis' conclusions at every value.

- The guide's worked example, small: 300 beads poured into a box (cases/examples/box_pour.toml)
  at friction 0.05 and 0.8, two seeds each. Friction lowers the coordination number and the
  packing density of a poured bed (a frictional sphere comes to rest on fewer contacts: random
  close packing, CN ≈ 6, is reached only without friction; random loose packing at high
  friction), far beyond the seed spread; run again, every run is reused.
- The verdict of a thesis conclusion along the values, from synthetic run folders of models A
  and F: a CN trend that reverses at the second value is not stable, the others are.
"""
import json
from pathlib import Path

import pytest

from test_analysis_compare import SEED_OFFSETS, write_synthetic_run
from tdem.case import tomllib
from tdem.cli import main
from tdem.study.runs import STUDY_CASE_NAME, RunOutcome
from tolerances import ROUND_OFF

BOX_POUR = Path(__file__).resolve().parents[1] / "cases" / "examples" / "box_pour.toml"
FRICTION = "interaction[0].friction"


def sweep(out, *more):
    return main(["study", "sweep", FRICTION, "--values", "0.05", "0.8", "--case", str(BOX_POUR), "--seeds", "2",
                 "--workers", "1", "--quiet", "--out", str(out), *more])


def test_friction_lowers_the_coordination_and_packing_density_of_a_poured_bed_beyond_the_seed_spread(tmp_path):
    out = tmp_path / "sweep"
    assert sweep(out) == 0
    result = json.loads((out / "study.json").read_text())
    smooth, rough = result["cells"]["box_pour"]
    assert (smooth["value"], rough["value"], smooth["seeds"], rough["seeds"]) == (0.05, 0.8, [1, 2], [1, 2])
    for quantity in ("CN.all", "packing density.global"):
        change = rough["change"][quantity]
        assert change["verdict"] == "changes" and change["change"] < 0, quantity
        assert change["change"] == pytest.approx(rough["mean"][quantity] - smooth["mean"][quantity], rel=ROUND_OFF, abs=0)
    assert smooth["mean"]["CN.all"] > 4.0 > 3.8 > rough["mean"]["CN.all"]
    assert "error_against_run_time" not in result  # friction is physics, not a numerical setting
    # each run was made from the resolved case written into its folder, at its value
    for value in ("0.05", "0.8"):
        copy = tomllib.loads((out / f"{FRICTION}={value}" / "box_pour-seed2" / STUDY_CASE_NAME).read_text())
        assert copy["interaction"][0]["friction"] == float(value) and copy["simulation"]["seed"] == 2
    table = (out / "study.md").read_text()
    assert f"| CN.all | {smooth['mean']['CN.all']:.4g} ± " in table and "(**-" in table
    assert (out / "study.png").stat().st_size > 10_000

    # again, published: every run is reused, the result the same; the compact copy (no run.h5)
    # rebuilds it as well
    runs = sorted(out.glob("*/box_pour-seed*/run.h5"))
    stamps = [run.stat().st_mtime_ns for run in runs]
    published = tmp_path / "published"
    assert len(runs) == 4 and sweep(out, "--publish", str(published)) == 0
    assert [run.stat().st_mtime_ns for run in runs] == stamps
    assert json.loads((out / "study.json").read_text()) == result
    copy = published / f"{FRICTION}=0.8" / "box_pour-seed1"
    assert sorted(path.name for path in copy.iterdir()) == ["analysis.json", "case.toml", "final.npz", "log.jsonl",
                                                            "report.md"]
    assert main(["study", "sweep", FRICTION, "--collect", "--out", str(published)]) == 0
    assert json.loads((published / "study.json").read_text()) == result


def test_a_key_the_case_does_not_have_is_refused_in_one_line_before_any_run(tmp_path, capsys):
    assert main(["study", "sweep", "interaction[0].fricton", "--values", "0.1", "0.2", "--case", str(BOX_POUR),
                 "--workers", "1", "--out", str(tmp_path / "sweep")]) == 1  # a refused case: exit 1, as tdem simulate
    [line] = capsys.readouterr().err.splitlines()
    assert line.startswith(f"error: {BOX_POUR}: [[interaction]] #1.fricton: unknown key (allowed: materials, ")
    assert not list((tmp_path / "sweep").glob("*/*/run.h5"))


def test_a_conclusion_whose_verdict_turns_along_the_values_is_marked_not_stable(tmp_path):
    from tdem.study.report import markdown
    from tdem.study.sweep import summarise

    outcomes = []
    for value, f_shift in ((1.0, 0.0), (2.0, -0.6)):  # at the second value F's CN drops below A's
        for model in "AF":
            for seed, offset in enumerate(SEED_OFFSETS, start=1):
                run = write_synthetic_run(tmp_path / f"key={value:g}" / f"model_{model}-seed{seed}", model, seed, offset)
                analysis = json.loads((run / "analysis.json").read_text())
                if model == "F":
                    analysis["coordination"]["all"] += f_shift
                (run / "analysis.json").write_text(json.dumps(analysis))
                (run / "log.jsonl").write_text(json.dumps({"time": 1.0, "step": 1000, "wall_seconds": 2.0,
                                                           "max_overlap_ratio": 0.001}) + "\n")
                outcomes.append(RunOutcome(f"model {model}", seed, run, "skipped", "", value))
    result = summarise("key", [1.0, 2.0], outcomes)
    by_quantity = {conclusion["quantity"]: conclusion for conclusion in result["conclusions"]}
    cn_all = by_quantity["cn_all"]
    assert [item["verdict"] for item in cn_all["at_values"]] == ["agrees", "disagrees"]
    assert cn_all["stable"] is False
    first, second = cn_all["at_values"]
    assert second["difference"] == pytest.approx(first["difference"] - 0.6, abs=ROUND_OFF)  # 1.1e-16 measured
    assert by_quantity["cn_large"]["stable"] is True and by_quantity["mean_z_small_m"]["stable"] is True
    assert result["cells"]["model_F"][1]["change"]["CN.all"]["verdict"] == "changes"
    assert result["cells"]["model_A"][1]["change"]["CN.all"]["verdict"] == "no change beyond the spread"
    assert "| 1: the mean CN of all particles increases with disruptor complexity | agrees" in markdown(result)
