"""The published study (docs/reproduce) rebuilds from its own copies: `tdem compare` on the
committed run folders (case.toml, analysis.json) gives the committed comparison, every number
and verdict of it, and each committed bed is the one its analysis describes."""
import json
from pathlib import Path

import numpy as np
import pytest

from tdem.analysis import compare_runs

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
