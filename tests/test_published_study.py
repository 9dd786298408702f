"""The published study (docs/reproduce) rebuilds from its own copies: `tdem compare` on the
committed run folders (case.toml, analysis.json) gives the committed comparison, every number
and verdict of it, and each committed bed is the one its analysis describes; so do the stiffness
certifications (docs/study/*_certify), whose recommendation is the shipped setting."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tdem.analysis import compare_runs
from tdem.case import case_path_for_model, load_case

PUBLISHED = Path(__file__).resolve().parents[1] / "docs" / "reproduce"
RUNS = sorted(PUBLISHED.glob("model_*-seed*"))


def _without_paths(comparison: dict) -> dict:
    for group in comparison["groups"]:
        group["run_dirs"] = [Path(run).name for run in group["run_dirs"]]
    return comparison


def test_the_published_comparison_rebuilds_from_the_published_runs(tmp_path):
    assert len(RUNS) >= 18, "the study has three seeds of each of the six models"
    compare_runs(RUNS, out_dir=tmp_path)
    rebuilt = _without_paths(json.loads((tmp_path / "compare.json").read_text()))
    committed = _without_paths(json.loads((PUBLISHED / "compare.json").read_text()))
    assert rebuilt == committed
    # and the README shows its verdicts and tables as the comparison writes them
    summary = (tmp_path / "summary.md").read_text()
    assert summary == (PUBLISHED / "summary.md").read_text()
    readme = (PUBLISHED.parents[1] / "README.md").read_text()
    assert [line for line in summary.splitlines() if line not in readme] == []


@pytest.mark.parametrize("run", RUNS, ids=lambda run: run.name)
def test_each_published_bed_is_the_one_its_analysis_describes(run):
    analysis = json.loads((run / "analysis.json").read_text())
    bed = np.load(run / "final.npz")
    assert str(bed["status"]) == "settled"
    assert len(bed["id"]) == analysis["n_particles"]["all"] == 5600
    assert float(bed["time"]) == pytest.approx(analysis["time_s"], abs=1e-12)
    large = bed["radius"] == bed["radius"].max()
    assert np.mean(bed["position"][large, 2]) == pytest.approx(analysis["mean_vertical_position_m"]["large"],
                                                                rel=1e-12)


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
