"""The published studies (docs/reproduce at the former stiffness, docs/reproduce/stiffness_1e-2
at the shipped one) rebuild from their own copies: `tdem compare` on the committed run folders
(case.toml, analysis.json) gives the committed comparison, every number and verdict of it, the
README (or docs/reproduce) shows its summary as written, and each committed bed is the one its
analysis describes; so do the stiffness certifications (docs/study/*_certify), whose
recommendation is the shipped setting, and the tables beside LIGGGHTS."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tdem.analysis import compare_runs
from tdem.case import case_path_for_model, load_case, tomllib
from tolerances import ROUND_OFF

PUBLISHED = Path(__file__).resolve().parents[1] / "docs" / "reproduce"
# Each published study and the runs it must hold: every model with three seeds, at the former
# stiffness_scale 1e-3 and at the shipped 1e-2 (the latter published in parts).
# (folder, runs at least, the stiffness_scale of each)
STUDIES = {"stiffness_1e-3": (PUBLISHED, 18, 1e-3), "stiffness_1e-2": (PUBLISHED / "stiffness_1e-2", 18, 1e-2)}
RUNS = sorted(run for folder, _, _ in STUDIES.values() for run in folder.glob("model_*-seed*"))
# Where each study's verdicts and per-model table are shown as its summary.md writes them
SHOWN_ON = {"stiffness_1e-2": "README.md", "stiffness_1e-3": "docs/reproduce/README.md"}


def _without_paths(comparison: dict) -> dict:
    for group in comparison["groups"]:
        group["run_dirs"] = [Path(run).name for run in group["run_dirs"]]
    return comparison


@pytest.mark.parametrize("study", sorted(STUDIES))
def test_the_published_comparison_rebuilds_from_the_published_runs(study, tmp_path):
    folder, least_runs, stiffness_scale = STUDIES[study]
    runs = sorted(folder.glob("model_*-seed*"))
    assert len(runs) >= least_runs, "three seeds of each of the six models"
    assert {tomllib.loads((run / "case.toml").read_text())["simulation"]["stiffness_scale"] for run in runs} == {
        stiffness_scale}
    compare_runs(runs, out_dir=tmp_path)
    rebuilt = _without_paths(json.loads((tmp_path / "compare.json").read_text()))
    committed = _without_paths(json.loads((folder / "compare.json").read_text()))
    assert rebuilt == committed
    # and its page shows its verdicts and tables as the comparison writes them
    summary = (tmp_path / "summary.md").read_text()
    assert summary == (folder / "summary.md").read_text()
    verdicts, models = summary.split("\n\n")[:2]
    text = (PUBLISHED.parents[1] / SHOWN_ON[study]).read_text()
    for table in (verdicts, models):
        assert [line for line in table.splitlines() if line not in text] == [], SHOWN_ON[study]


@pytest.mark.parametrize("run", RUNS, ids=lambda run: f"{run.parent.name}/{run.name}")
def test_each_published_bed_is_the_one_its_analysis_describes(run):
    analysis = json.loads((run / "analysis.json").read_text())
    bed = np.load(run / "final.npz")
    assert str(bed["status"]) == "settled"
    # every sphere poured, less any thrown out of the scene (Model B seed 1 at 1e-2: one small
    # sphere, kicked over the container on the ramp; its report says so)
    left = analysis.get("left_domain", {}).get("count", 0)
    assert len(bed["id"]) == analysis["n_particles"]["all"] == 5600 - left
    assert float(bed["time"]) == pytest.approx(analysis["time_s"], abs=1e-12)
    large = bed["radius"] == bed["radius"].max()
    assert np.mean(bed["position"][large, 2]) == pytest.approx(analysis["mean_vertical_position_m"]["large"],
                                                                rel=ROUND_OFF, abs=0)


# The stiffness certification (docs/study/*_certify): each stiffer run's compact copy (analysis,
# log, wall time, case) and, for Model F, the published study's seeds at the former 1e-3.
CERTIFICATIONS = {"F_certify": (["--model", "F"], [PUBLISHED]), "A_certify": (["--model", "A"], [PUBLISHED]),
                  "zhang_certify": (["--model", "zhang2001"], [])}


@pytest.mark.parametrize("folder", sorted(CERTIFICATIONS))
def test_the_published_stiffness_certification_rebuilds_from_its_runs(folder, tmp_path):
    from tdem.cli import main

    published = PUBLISHED.parent / "study" / folder
    scene, seeded = CERTIFICATIONS[folder]
    copy = tmp_path / folder
    shutil.copytree(published, copy, ignore=shutil.ignore_patterns("study.*"))
    assert main(["study", "stiffness", *scene, "--collect", "--out", str(copy),
                 *[argument for study in seeded for argument in ("--seeded-study", str(study))]]) == 0
    rebuilt = json.loads((copy / "study.json").read_text())
    assert rebuilt == json.loads((published / "study.json").read_text())
    # the shipped setting is the one the certification recommends
    shipped = load_case(case_path_for_model(scene[1])).simulation["stiffness_scale"]
    assert rebuilt["recommendation"]["stiffness_scale"] == shipped
    if folder != "zhang_certify":  # and the study at the shipped stiffness is published
        assert STUDIES["stiffness_1e-2"][2] == shipped


# tdem beside LIGGGHTS 3.8 (docs/reproduce/liggghts): each published side-by-side table, rebuilt by
# bench/liggghts_study.py's own code from the published copies of both codes' runs.
LIGGGHTS = PUBLISHED / "liggghts"
SIDE_BY_SIDE = {"side_by_side.json": PUBLISHED, "shortfall/full_model_A_skip.json": LIGGGHTS / "shortfall" / "tdem_skip",
                "shortfall/full_model_F_skip.json": LIGGGHTS / "shortfall" / "tdem_skip"}


@pytest.mark.parametrize("table", sorted(SIDE_BY_SIDE))
def test_the_published_liggghts_comparison_rebuilds_from_the_published_runs(table):
    import sys

    sys.path.insert(0, str(PUBLISHED.parents[1] / "bench"))
    from liggghts_study import side_by_side

    committed = json.loads((LIGGGHTS / table).read_text())
    runs = lambda folder, model: sorted(folder.glob(f"model_{model}-seed*"))  # noqa: E731
    rebuilt = side_by_side({model: runs(SIDE_BY_SIDE[table], model) for model in committed},
                           {model: runs(LIGGGHTS, model) for model in committed})
    assert json.loads(json.dumps(rebuilt)) == committed
    assert all(len(row["liggghts"]) >= 2 for rows in committed.values() for row in rows.values())


def test_the_published_shortfall_table_marks_what_the_spread_rule_marks():
    """The quick Model A under both insertion rules beside LIGGGHTS (liggghts/shortfall): the
    table's means, spreads and 'differs' marks are bench/insertion_shortfall.py's own from the
    published per-seed values."""
    import sys

    sys.path.insert(0, str(PUBLISHED.parents[1] / "bench"))
    from insertion_shortfall import markdown

    per_seed = json.loads((LIGGGHTS / "shortfall" / "shortfall.json").read_text())
    assert markdown(per_seed) == (LIGGGHTS / "shortfall" / "shortfall.md").read_text()
    assert all(len(runs) == 6 for runs in per_seed.values())  # seeds 1-6 of each rule and LIGGGHTS


# The stiffness sweep of the quick Models A and F (docs/study/stiffness_sweep): its summary rebuilt
# from the published copies (case, analysis, log, final state) of its runs, every bed the one its
# analysis describes, and its conclusions table shown on docs/study's page as the sweep wrote it.
SWEEP = PUBLISHED.parent / "study" / "stiffness_sweep"


def test_the_published_stiffness_sweep_rebuilds_from_its_runs(tmp_path):
    from tdem.cli import main

    copy = tmp_path / "sweep"
    shutil.copytree(SWEEP, copy, ignore=shutil.ignore_patterns("study.*", "error-*", "compare.*", "summary.md", "plots"))
    assert main(["study", "sweep", "simulation.stiffness_scale", "--collect", "--out", str(copy)]) == 0
    rebuilt = json.loads((copy / "study.json").read_text())
    assert rebuilt == json.loads((SWEEP / "study.json").read_text())
    assert rebuilt["values"] == [0.001, 0.01, 0.1] and rebuilt["scenes"] == ["model_A_quick", "model_F_quick"]
    assert all(row["seeds"] == [1, 2, 3] for rows in rebuilt["cells"].values() for row in rows)
    for run in sorted(SWEEP.glob("*/model_*-seed*")):
        analysis = json.loads((run / "analysis.json").read_text())
        bed = np.load(run / "final.npz")
        assert str(bed["status"]) == "settled", run
        assert len(bed["id"]) == analysis["n_particles"]["all"]
        assert float(bed["time"]) == pytest.approx(analysis["time_s"], abs=1e-12)
    table = (SWEEP / "study.md").read_text().split("## The thesis' conclusions at each value")[1].split("\n## ")[0]
    rows = [line for line in table.splitlines() if line.startswith("| ")]
    page = (SWEEP.parent / "README.md").read_text()
    assert len(rows) == 12 and [row for row in rows if row not in page] == []  # the header and 11 conclusions
