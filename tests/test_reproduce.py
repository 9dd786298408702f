"""tdem reproduce: one run folder per model and seed, finished runs skipped, interrupted ones resumed,
another configuration refused, and the comparison with the thesis written. Tiny configuration: the
quick preset of Models A and B for 0.05 s of simulated time (a few seconds each)."""
import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from tdem.study.reproduce import parse_models
from tdem.study.runs import RunOutcome, parse_seeds, run_state
from tolerances import COORDINATE_ROUND_OFF_M

COMPLEXITY_ROUND_OFF_MM = 1e3 * COORDINATE_ROUND_OFF_M  # a length in mm from the meshes' coordinates

REPO = Path(__file__).resolve().parents[1]
TINY = ["--quick", "--set", "simulation.duration=0.05", "--set", "simulation.stop_when_settled=false",
        "--workers", "1", "--threads-per-run", "1", "--quiet"]


def reproduce(out, *arguments):
    return subprocess.run([sys.executable, "-m", "tdem.cli", "reproduce", "--out", str(out), *arguments],
                          capture_output=True, text=True, timeout=600, cwd=REPO)


def final_status(run_dir):
    with h5py.File(run_dir / "run.h5", "r") as h5:
        return h5["final"].attrs["status"]


def test_models_are_parsed_from_ranges_and_lists():
    assert parse_models("A-F") == list("ABCDEF")
    assert parse_models("a,c,e") == list("ACE")
    assert parse_models("A-C,F,B") == list("ABCF")
    for bad in ("G", "C-A", ""):
        with pytest.raises(ValueError):
            parse_models(bad)


def test_seeds_are_a_count_or_the_seeds_of_a_range_or_list():
    assert parse_seeds("3") == [1, 2, 3]
    assert parse_seeds("2-3") == [2, 3]
    assert parse_seeds("4,6") == [4, 6]
    assert parse_seeds("1-2,5,2") == [1, 2, 5]
    assert parse_seeds("3-3") == [3]
    assert parse_seeds(" 2 - 3 ") == [2, 3] and parse_seeds(3) == [1, 2, 3] and parse_seeds([4, 2]) == [4, 2]
    for bad in ("0", "two", "3-1", "-1", "0-2", "", "2-", "1,,2", "+3", [0]):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)


def test_a_grown_study_compares_each_finished_run_once_however_its_folder_is_named(tmp_path, monkeypatch):
    """A Dask worker names its run folder by an absolute path, the output folder may be relative:
    the runs found there are the finished, analysed ones, and this call's own run among them is
    compared once."""
    from tdem.analysis.compare import group_runs
    from tdem.study.reproduce import _finished_runs_of_models

    monkeypatch.chdir(tmp_path)
    for seed, status in ((1, "completed"), (2, "settled"), (3, "interrupted")):
        folder = Path("study") / f"model_A-seed{seed}"
        folder.mkdir(parents=True)
        (folder / "analysis.json").write_text('{"case_name": "model_A"}')
        (folder / "case.toml").write_text(f'[simulation]\nname = "model_A"\nseed = {seed}\n')
        with h5py.File(folder / "run.h5", "w") as h5:
            h5.create_group("final").attrs["status"] = status
    ours = tmp_path / "study" / "model_A-seed1"
    found = _finished_runs_of_models([RunOutcome("model A", 1, ours, "ran")], Path("study"))
    assert sorted(found) == [Path("study/model_A-seed1"), Path("study/model_A-seed2")]
    (group,) = group_runs([ours] + found)
    assert group.seeds == (1, 2)


def test_run_state_of_missing_and_cut_off_folders(tmp_path):
    assert run_state(tmp_path / "nothing") == "new"
    (tmp_path / "cut").mkdir()
    (tmp_path / "cut" / "run.h5").write_bytes(b"not hdf5")
    assert run_state(tmp_path / "cut") == "new"


def test_a_bad_override_stops_the_study_before_any_run(tmp_path):
    done = reproduce(tmp_path / "study", "--models", "A,B", "--seeds", "2", "--quick", "--set",
                     "simulation.duraton=0.05", "--workers", "2")
    assert done.returncode == 1 and done.stdout == ""  # no worker started, no Taichi
    [line] = done.stderr.splitlines()
    assert line.startswith("error: ") and "model_A.toml: [simulation].duraton: unknown key" in line
    assert not any((tmp_path / "study").glob("*-seed*"))


def test_reproduce_runs_skips_resumes_and_compares(tmp_path):
    out = tmp_path / "study"
    first = reproduce(out, "--models", "A,B", *TINY)
    assert first.returncode == 0, first.stderr
    runs = {model: out / f"model_{model}_quick-seed1" for model in "AB"}
    for run_dir in runs.values():
        assert final_status(run_dir) == "completed"
        assert (run_dir / "analysis.json").is_file() and (run_dir / "report.md").is_file()
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["model_A_quick-seed1", "model_B_quick-seed1", "plots"]
    markdown = (out / "compare.md").read_text()
    assert "## Table 2" in markdown and "(3.701)" in markdown and "(3.74)" in markdown  # thesis A and B
    comparison = json.loads((out / "compare.json").read_text())
    assert [g["thesis_model"] for g in comparison["groups"]] == ["A", "B"]
    assert [g["complexity_mm"] for g in comparison["groups"]] == pytest.approx([0.0, 50.0], abs=COMPLEXITY_ROUND_OFF_MM)
    assert {c["number"] for c in comparison["conclusions"]} >= {"1", "2", "3", "4", "5"}
    assert all(c["verdict"].startswith("undetermined") for c in comparison["conclusions"][:6])  # one seed
    assert (out / "plots" / "compare_cn_all.png").is_file()

    # again, with B's run marked interrupted: A is skipped untouched, B resumed to its end
    untouched = runs["A"].joinpath("run.h5").stat().st_mtime_ns
    with h5py.File(runs["B"] / "run.h5", "a") as h5:
        h5["final"].attrs["status"] = "interrupted"
    published = tmp_path / "published"
    second = reproduce(out, "--models", "A,B", *TINY, "--publish", str(published))
    assert second.returncode == 0, second.stderr
    assert f"{runs['A']}: skipped" in second.stdout and f"{runs['B']}: resumed" in second.stdout
    assert runs["A"].joinpath("run.h5").stat().st_mtime_ns == untouched
    assert final_status(runs["B"]) == "completed"

    # the published copy: no run.h5, its log for the cost; `tdem compare` rebuilds the same comparison from it
    for model, run_dir in runs.items():
        copy = published / run_dir.name
        assert sorted(p.name for p in copy.iterdir()) == ["analysis.json", "case.toml", "final.npz", "log.jsonl",
                                                           "report.md"]
        state = np.load(copy / "final.npz")
        with h5py.File(run_dir / "run.h5", "r") as h5:
            assert np.array_equal(state["position"], h5["final/position"][...])
            assert np.array_equal(state["type"], h5["final/type"][...])
    rebuilt = subprocess.run([sys.executable, "-m", "tdem.cli", "compare", *(str(published / r.name) for r in runs.values()),
                              "--out", str(tmp_path / "rebuilt")], capture_output=True, text=True, cwd=REPO)
    assert rebuilt.returncode == 0, rebuilt.stderr
    study = json.loads((out / "compare.json").read_text())
    for comparison in (json.loads((published / "compare.json").read_text()),
                       json.loads((tmp_path / "rebuilt" / "compare.json").read_text())):
        assert [(g["label"], g["seeds"]) for g in comparison["groups"]] == [(g["label"], g["seeds"])
                                                                           for g in study["groups"]]
        assert comparison["quantities"] == study["quantities"] and comparison["conclusions"] == study["conclusions"]
    assert "| A (0.0) | 1 |" in (published / "summary.md").read_text()  # the README's short form

    # a study published in parts: B alone published again keeps A's earlier copy in the comparison
    from tdem.study.reproduce import publish
    publish({"runs": [RunOutcome("model B", 1, runs["B"], "skipped")]}, published)
    assert json.loads((published / "compare.json").read_text())["quantities"] == study["quantities"]

    # another configuration in the same folders is refused, nothing overwritten
    third = reproduce(out, "--models", "A", *TINY, "--set", "simulation.duration=0.06")
    assert third.returncode == 1 and "another configuration" in third.stdout
    assert runs["A"].joinpath("run.h5").stat().st_mtime_ns == untouched

    # the study grown by one seed (--seeds 2-2: seed 2 alone), published beside the earlier copies
    fourth = reproduce(out, "--models", "A", "--seeds", "2-2", *TINY, "--publish", str(published))
    assert fourth.returncode == 0, fourth.stderr
    assert f"{out / 'model_A_quick-seed2'}: ran" in fourth.stdout and "seed1" not in fourth.stdout
    grown = json.loads((published / "compare.json").read_text())
    assert [(g["label"], sorted(g["seeds"])) for g in grown["groups"]] == [("model_A_quick", [1, 2]), ("model_B_quick", [1])]
    here = json.loads((out / "compare.json").read_text())  # the run folder's comparison keeps seed 1 too
    assert [(g["label"], sorted(g["seeds"])) for g in here["groups"]] == [("model_A_quick", [1, 2])]


def test_the_seeds_grammar_is_one_for_every_study_command_and_the_old_form_gets_a_note(capsys):
    """``--seeds`` of ``reproduce`` and ``study``: a count, a range or a list; the old form of
    ``tdem study`` (numbers apart, ``--seeds 1 2 3``) still works and says how to write it."""
    import argparse

    from tdem.cli.common import seeds_argument, seeds_from_args

    parser = argparse.ArgumentParser()
    seeds_argument(parser, "1")
    assert seeds_from_args(parser.parse_args([])) == [1]
    assert seeds_from_args(parser.parse_args(["--seeds", "3"])) == [1, 2, 3]
    assert seeds_from_args(parser.parse_args(["--seeds", "2-4"])) == [2, 3, 4]
    assert seeds_from_args(parser.parse_args(["--seeds", "1,3,5"])) == [1, 3, 5]
    assert capsys.readouterr().err == ""
    assert seeds_from_args(parser.parse_args(["--seeds", "1", "2", "3"])) == [1, 2, 3]
    note = capsys.readouterr().err.strip()
    assert note == "note: --seeds 1 2 3 is the old form; write --seeds 1,2,3"
    with pytest.raises(ValueError, match="--seeds"):
        seeds_from_args(parser.parse_args(["--seeds", "1", "two"]))


def test_a_study_runs_from_the_cases_it_read_at_its_start_and_one_failed_run_stops_no_other(
        tmp_path, monkeypatch):
    """Each run's resolved case is written into its folder when the study starts and the run is
    made from that copy: with the thesis' case files unreadable afterwards (as when cases/ is
    edited under a running study) the runs still go. A run that fails (here: its folder holds a
    run of another configuration) is reported in the comparison; the other runs finish."""
    import tdem.case
    from tdem.study.runs import STUDY_CASE_NAME, Job, resolve_cases, run_one

    out = tmp_path / "study"
    overrides = {"simulation.duration": 0.01, "simulation.stop_when_settled": False}
    jobs = [Job(f"model {model}", tdem.case.case_path_for_model(model), 1) for model in "AB"]
    resolved = resolve_cases(jobs, quick=True, overrides=overrides, out_dir=out)
    for model, (folder, text) in zip("AB", resolved):
        assert folder == out
        assert (out / f"model_{model}_quick-seed1" / STUDY_CASE_NAME).read_text() == text and "seed = 1" in text

    def unreadable(model):
        raise tdem.case.CaseError(f"cases/model_{model}.toml", "[simulation]", "edited under a running study")

    monkeypatch.setattr(tdem.case, "case_path_for_model", unreadable)
    # B's folder already holds a run of another configuration (a different duration)
    other = resolved[1][1].replace("duration = 0.01", "duration = 0.02")
    assert run_one("model B", 1, out, other, progress=False).action == "ran"
    outcomes = [run_one(job.label, job.seed, folder, text, progress=False) for job, (folder, text) in zip(jobs, resolved)]
    assert [outcome.action for outcome in outcomes] == ["ran", "failed"]
    assert "another configuration" in outcomes[1].message
    assert final_status(out / "model_A_quick-seed1") == "completed"
