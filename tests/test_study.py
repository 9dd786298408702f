"""`tdem study`: error against run time. The time-step sweep must show the integration error
shrinking with the step; the stiffness sweep must run end to end and write its table and plot."""
import json
from pathlib import Path

from tdem.study import stiffness
from tdem.study.timestep import timestep_study
from tdem.cli import main

BOX_DROP = Path(__file__).resolve().parents[1] / "cases" / "examples" / "box_drop.toml"


def test_a_smaller_time_step_gives_a_smaller_error_against_theory():
    rows = timestep_study((0.05, 0.2, 0.5))["rows"]
    assert [row["rayleigh_fraction"] for row in rows] == [0.05, 0.2, 0.5]
    for quantity in ("max_overlap", "restitution"):
        errors = [row[quantity] for row in rows]
        assert errors[0] < errors[1] < errors[2], (quantity, errors)
    assert rows[0]["contact_duration"] < rows[2]["contact_duration"]
    assert rows[2]["steps_per_contact"] < rows[0]["steps_per_contact"]
    # at 0.05 T_R the head-on impact matches Hertz theory closely
    assert rows[0]["max_overlap"] < 1e-4 and rows[0]["contact_duration"] < 2e-3


def test_the_stiffness_study_runs_end_to_end_and_writes_its_table_and_plot(tmp_path, capsys):
    out = tmp_path / "study"
    assert main(["study", "stiffness", "--case", str(BOX_DROP), "--quick", "--scales", "1e-2", "1e-3",
                 "--seeds", "1", "--set", "simulation.duration=0.1", "--out", str(out)]) == 0
    result = json.loads((out / "study.json").read_text())
    stiff, soft = result["rows"]
    assert (stiff["stiffness_scale"], soft["stiffness_scale"]) == (1e-2, 1e-3)
    # every deviation is the softer run's distance from the stiffest, relative to the stiffest
    deviations = [(quantity, value) for quantity, value in soft["deviation"].items() if value is not None]
    assert deviations
    for quantity, deviation in deviations:
        reference = stiff["mean"][quantity]
        assert deviation == abs(soft["mean"][quantity] - reference) / abs(reference), quantity
    assert "CN.all" in result["quantities"] and "packing density.global" in result["quantities"]
    # Hertz: overlap grows as E^(-2/5), so ten times softer spheres overlap about 2.5 times more
    assert soft["max_overlap_ratio"] > 1.5 * stiff["max_overlap_ratio"]
    assert soft["steps"] < stiff["steps"]  # the automatic step grows as E^(-1/2)
    table = (out / "study.md").read_text()
    assert "| 0.01 |" in table and "| 0.001 |" in table
    assert (out / "study.png").stat().st_size > 10_000
    assert "study.md" in capsys.readouterr().out

    # the softer run as a seeded study's run (tdem reproduce writes no study timing) joins a
    # study collected from the stiffer one: the same means and deviations, the cost in steps
    seeded = tmp_path / "seeded"
    seeded.mkdir()
    (out / "simulation.stiffness_scale=0.001" / "box_drop_quick-seed1").rename(seeded / "box_drop_quick-seed1")
    (seeded / "box_drop_quick-seed1" / "log.jsonl").rename(tmp_path / "log.jsonl")  # a published copy: no log
    assert main(["study", "stiffness", "--case", str(BOX_DROP), "--quick", "--collect", "--out", str(out),
                 "--seeded-study", str(seeded)]) == 0
    joined = json.loads((out / "study.json").read_text())
    assert [row["mean"] for row in joined["rows"]] == [row["mean"] for row in result["rows"]]
    assert [row["deviation"] for row in joined["rows"]] == [row["deviation"] for row in result["rows"]]
    assert joined["rows"][1]["wall_seconds"] is None and joined["rows"][1]["steps"] == soft["steps"]
    assert joined["rows"][1]["max_overlap_ratio"] is None  # no log: the cost is known in steps only
    assert "steps)" in (out / "study.md").read_text()


def test_the_recommended_stiffness_is_the_fastest_within_the_seed_spread_or_the_tolerances():
    def row(scale, wall, deviation, spread):
        return {"stiffness_scale": scale, "wall_seconds": wall, "deviation": deviation, "seed_spread": spread}

    quantities = ["CN.all", "packing density.global", "mean height.small"]
    rows = [row(1.0, 900.0, dict.fromkeys(quantities, 0.0), {"CN.all": 0.01, "packing density.global": 0.002,
                                                            "mean height.small": 0.05}),
            # CN 2 % off (within 3 %), density 0.5 % (within 1 %), height 4 % (within its 5 % spread)
            row(0.1, 300.0, {"CN.all": 0.02, "packing density.global": 0.005, "mean height.small": 0.04},
                {"CN.all": 0.01, "packing density.global": 0.002, "mean height.small": 0.03}),
            # CN 5 % off: beyond both its 1 % spread and the 3 % tolerance
            row(0.01, 100.0, {"CN.all": 0.05, "packing density.global": 0.001, "mean height.small": 0.01},
                {"CN.all": 0.01, "packing density.global": 0.002, "mean height.small": 0.03})]
    choice = stiffness.recommend({"quantities": quantities, "rows": rows})
    assert choice["stiffness_scale"] == 0.1
    assert choice["verdicts"][2]["beyond"] == ["CN.all"]
    # one seed everywhere: the height has neither spread nor tolerance, so it is not judged
    for one in rows:
        one["seed_spread"] = dict.fromkeys(quantities)
    choice = stiffness.recommend({"quantities": quantities, "rows": rows})
    assert choice["stiffness_scale"] == 0.1 and choice["verdicts"][1]["not_judged"] == ["mean height.small"]


def test_the_timestep_study_runs_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "timestep"
    assert main(["study", "timestep", "--fractions", "0.1", "0.4", "--out", str(out)]) == 0
    rows = json.loads((out / "study.json").read_text())["rows"]
    assert [row["rayleigh_fraction"] for row in rows] == [0.1, 0.4]
    assert rows[0]["max_overlap"] < rows[1]["max_overlap"]  # the larger step errs more
    assert (out / "study.md").is_file() and (out / "study.png").stat().st_size > 10_000
    assert "study.md" in capsys.readouterr().out
