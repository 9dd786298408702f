"""`tdem simulate --case` writes the run folder of interfaces.md, and Ctrl-C keeps the data."""
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from tdem.case import load_case
from tolerances import ROUND_OFF
from tolerances import ROUND_OFF

CASE = "cases/examples/box_drop.toml"
LOG_KEYS = {"time", "step", "particles", "kinetic_energy", "max_overlap_ratio", "removed", "wall_seconds"}


def simulate(*arguments):
    return subprocess.run([sys.executable, "-m", "tdem.cli", "simulate", *arguments],
                          capture_output=True, text=True, timeout=600)


def test_simulate_writes_a_complete_run_folder(tmp_path):
    out = tmp_path / "run"
    result = simulate("--case", CASE, "--out", str(out), "--set", "simulation.duration=0.02",
                      "--set", "output.snapshot_interval=0.01", "--threads", "1")
    assert result.returncode == 0, result.stderr
    assert re.search(r"left (~|<=) \d", result.stderr)  # progress with time left
    resolved = load_case(out / "case.toml")
    assert resolved.simulation["duration"] == 0.02
    assert resolved.simulation["rayleigh_fraction"] == 0.2  # defaults are written out

    with h5py.File(out / "run.h5", "r") as h5:
        assert h5.attrs["case_name"] == "box_drop"
        assert h5.attrs["tdem_version"]
        assert "T" in h5.attrs["created"]
        assert "duration = 0.02" in h5["case"].attrs["toml"]
        assert list(h5["types/name"].asstr()[()]) == ["bead"]
        assert h5["types/diameter"][0] == 0.01 and h5["types/density"][0] == 2500.0
        snapshots = sorted(h5["snapshots"])
        assert snapshots == ["000000", "000001", "000002"]
        times = [h5["snapshots"][name].attrs["time"] for name in snapshots]
        # a frame is written at the first whole step at or past its time: within one step
        last = h5["snapshots"][snapshots[-1]].attrs
        step = last["time"] / last["step"]  # s
        assert np.all(np.asarray(times) - [0.0, 0.01, 0.02] >= -ROUND_OFF * 0.02)
        assert np.allclose(times, [0.0, 0.01, 0.02], rtol=0, atol=step)
        for group in [h5["snapshots"][name] for name in snapshots] + [h5["final"]]:
            assert group.attrs["complete"]
            n = group["id"].shape[0]
            assert n == 150
            assert group["id"].dtype == np.int64 and group["type"].dtype == np.int32
            assert group["radius"].dtype == np.float64
            for name in ("position", "velocity", "angular_velocity"):
                assert group[name].shape == (n, 3) and group[name].dtype == np.float64
            assert np.all(np.diff(group["id"][()]) > 0)
        final = h5["final"]
        assert final.attrs["status"] == "completed"
        assert final.attrs["step"] == h5["snapshots/000002"].attrs["step"]
        assert np.array_equal(final["position"][()], h5["snapshots/000002/position"][()])
        # the spheres have fallen and stay inside the box of walls
        assert final["position"][:, 2].min() > 0.0
        assert np.abs(final["position"][:, :2]).max() < 0.04

    lines = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert len(lines) >= 3
    for line in lines:
        assert LOG_KEYS <= set(line)
    assert lines[-1]["step"] == final_step(out)
    assert all(b["time"] > a["time"] for a, b in zip(lines, lines[1:]))


def final_step(out):
    with h5py.File(out / "run.h5", "r") as h5:
        return int(h5["final"].attrs["step"])


# Where the interrupted runs below are resumed to, and the settings they and their reference share.
RESUMED_END = 0.06  # s
UNSETTLED = ("--set", "simulation.stop_when_settled=false", "--set", "output.log_interval=0.001", "--no-analysis")


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The final state of the same run never interrupted, to RESUMED_END."""
    out = tmp_path_factory.mktemp("reference") / "run"
    result = simulate("--case", CASE, "--out", str(out), "--set", f"simulation.duration={RESUMED_END}", *UNSETTLED)
    assert result.returncode == 0, result.stderr
    with h5py.File(out / "run.h5", "r") as h5:
        return {name: h5["final"][name][()] for name in ("id", "position", "velocity", "angular_velocity")}


@pytest.mark.skipif(os.name != "posix", reason="signals")
@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_ctrl_c_or_sigterm_ends_the_run_with_its_final_state_written(tmp_path, stop_signal, uninterrupted):
    """The interrupted run keeps its state in /final, and resumed from it ends bit for bit where
    the uninterrupted run ends (the README's promise)."""
    out = tmp_path / "run"
    process = subprocess.Popen([sys.executable, "-m", "tdem.cli", "simulate", "--case", CASE, "--out", str(out),
                                "--set", "simulation.duration=5.0", *UNSETTLED],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = out / "log.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline and (not log.exists() or len(log.read_text().splitlines()) < 3):
        time.sleep(0.2)
    process.send_signal(stop_signal)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 128 + stop_signal, stderr  # as a shell reports it: 130, 143
    assert "interrupted" in stderr and "not settled" in stderr
    with h5py.File(out / "run.h5", "r") as h5:
        final = h5["final"]
        assert final.attrs["status"] == "interrupted"
        assert final.attrs["stopped_by"] == signal.Signals(stop_signal).name
        assert final.attrs["complete"]
        assert 0.0 < final.attrs["time"] < RESUMED_END
        assert final["position"].shape == (150, 3)
    resumed = simulate("--resume", str(out), "--set", f"simulation.duration={RESUMED_END}", "--no-analysis")
    assert resumed.returncode == 0, resumed.stderr
    with h5py.File(out / "run.h5", "r") as h5:
        for name, reference in uninterrupted.items():
            assert np.array_equal(h5["final"][name][()], reference), name


def test_the_settling_criterion_ignores_a_few_rattlers_but_waits_for_a_straggler():
    """A bed at rest is settled; two slow rattlers (0.4 % of 510 spheres at 0.05 m/s) do not
    keep it going; one sphere still falling at 1 m/s does."""
    from tdem.run.simulation import Simulation
    from tdem.scene.settling import SETTLED_FRACTION, SETTLED_MAX_SPEED, SETTLED_SPEED
    from scenes import lattice_bed_case

    sim = Simulation(lattice_bed_case("fcc", columns=7, layers=12))
    n = sim.n_particles
    rattlers = int((1.0 - SETTLED_FRACTION) * n)
    assert n == 510 and rattlers == 2

    def with_speeds(speeds):
        velocity = np.zeros((n, 3))
        velocity[: len(speeds), 0] = speeds
        sim.state.set_numpy("velocity", velocity)
        return sim.is_settled()

    assert with_speeds([])
    assert with_speeds([5 * SETTLED_SPEED] * rattlers)
    assert not with_speeds([5 * SETTLED_SPEED] * (rattlers + 1))
    assert not with_speeds([10 * SETTLED_MAX_SPEED])


def test_frame_interval_writes_frames_during_the_run(tmp_path):
    """`output.frame_interval` renders the scene while it runs: one PNG per interval, of the
    renderer's default in-run size, not blank."""
    import imageio.v3 as imageio

    from tdem.run.loop import IN_RUN_FRAME_SIZE

    out = tmp_path / "run"
    result = simulate("--case", CASE, "--out", str(out), "--set", "simulation.duration=0.02",
                      "--set", "output.frame_interval=0.01", "--set", "simulation.stop_when_settled=false",
                      "--no-analysis")
    assert result.returncode == 0, result.stderr
    frames = sorted((out / "frames" / "iso").glob("*.png"))
    assert len(frames) == 2
    image = imageio.imread(frames[-1])
    assert image.shape == (IN_RUN_FRAME_SIZE[1], IN_RUN_FRAME_SIZE[0], 3)
    assert image.std() > 5.0


def test_a_runaway_overlap_stops_the_run_with_a_diagnosis_and_the_last_good_state(tmp_path):
    """Spheres far too soft for their weight (E = 2 kPa) sink into each other: the run stops as
    unstable at the first log line where an overlap exceeds simulation.max_overlap_ratio,
    names the particle and what to change, and keeps the last good state in /final."""
    from tdem.case import parse_case
    from tdem.run.simulation import Simulation
    from tdem.study.verification import ElasticMaterial
    from scenes import lattice_bed_case

    soft = ElasticMaterial(youngs_modulus=2.0e3)
    bed = lattice_bed_case("fcc", columns=3, layers=4, particle=soft, wall=soft, duration=0.5)
    raw = dict(bed.resolved)
    raw["simulation"] = dict(raw["simulation"], max_overlap_ratio=0.05, time_step=1e-4)
    raw["output"] = dict(raw["output"], log_interval=0.01)
    sim = Simulation(parse_case(raw))
    with pytest.raises(RuntimeError) as stopped:
        sim.run(tmp_path / "run", progress=False)
    message = str(stopped.value)
    assert "numerical instability" in message and "simulation.max_overlap_ratio = 0.05" in message
    assert "particle id" in message and "too soft" in message  # the step (0.003 T_R) is fine
    records = [json.loads(line) for line in (tmp_path / "run" / "log.jsonl").read_text().splitlines()
               if line.startswith('{"time"')]
    assert records[-1]["max_overlap_ratio"] > 0.05 >= records[-2]["max_overlap_ratio"]
    with h5py.File(tmp_path / "run" / "run.h5", "r") as h5:
        final = h5["final"]
        assert final.attrs["status"] == "unstable" and final.attrs["complete"]
        assert final.attrs["time"] == pytest.approx(records[-2]["time"], rel=ROUND_OFF, abs=0)  # the last good log line
        # the state of that line, kept on the device, not the runaway one
        assert final["overlap_ratio"][()].max() == records[-2]["max_overlap_ratio"]


def same_snapshot(first: dict, second: dict) -> bool:
    if isinstance(first, dict):
        return set(first) == set(second) and all(same_snapshot(first[key], second[key]) for key in first)
    if isinstance(first, np.ndarray):
        return first.shape == second.shape and np.array_equal(first, second)
    return first == second


@pytest.mark.parametrize("scene", ["a colliding gas", "a bed in a mesh box"])
def test_the_state_kept_on_the_device_gives_the_snapshot_of_its_time(scene):
    """What an unstable run ends with (tdem.run.checkpoint.KeptState): kept, then stepped on (the
    gas through neighbour rebuilds, its spheres touching), it gives bit for bit the snapshot
    taken when it was kept, and the simulation's own state is untouched by reading it. Kept
    again (after rebuilds: the list's twins rewritten; the bed with no rebuild in between: they
    are not), likewise; with a mesh, its contacts too."""
    from tdem.run.checkpoint import KeptState
    from tdem.run.simulation import Simulation
    from scenes import lattice_bed_case, random_binary_gas

    gas = scene.endswith("gas")
    sim = Simulation(random_binary_gas(skin=2e-4) if gas else lattice_bed_case(columns=4, layers=5, walls="mesh"))
    sim.advance(500)
    kept = KeptState()
    for _ in range(2):
        then, rebuilds = sim.snapshot_data(), sim.neighbors.rebuilds
        assert len(then["extra"]["contact_pair_id"]) > 0
        kept.keep(sim)
        sim.advance(300)
        while gas and sim.neighbors.rebuilds < rebuilds + 2:
            sim.advance(10)
        assert (sim.neighbors.rebuilds > rebuilds) == gas and ("mesh_contact_point" in then["extra"]) != gas
        now = sim.snapshot_data()
        assert not same_snapshot(now, then)
        assert same_snapshot(kept.snapshot_data(sim), then)
        assert same_snapshot(sim.snapshot_data(), now)


@pytest.mark.skipif(os.name != "posix", reason="HDF5 file locking")
def test_reading_a_run_that_is_still_being_written_says_so(tmp_path):
    """While a run writes run.h5, HDF5's lock refuses readers in another process; the reader
    says that a simulation is writing it and what to do, instead of HDF5's lock error."""
    from tdem.io.run_folder import RunWriter

    writer = RunWriter(tmp_path, "busy", "", ["grain"], [0.01], [2500.0])
    try:
        result = subprocess.run([sys.executable, "-c", "import sys; from tdem.cli import main; sys.exit(main())",
                                 "analyze", str(tmp_path)], capture_output=True, text=True)
    finally:
        writer.close()
    assert result.returncode == 1
    assert "open for writing by a running simulation" in result.stderr
    assert "Traceback" not in result.stderr


def test_the_time_left_of_a_pour_follows_its_cost_per_step_and_per_particle_step():
    """A pour filling from 0 to 5000 particles over its first fifth, at 0.1 ms per step plus
    300 ns per particle-step: three log intervals of the filling give both costs, and so the rest
    of the run's wall time, exactly (noise-free intervals; a cost per particle-step alone, as
    measured while the bed is small, would be off several-fold)."""
    from tdem.run.loop import RunCost

    per_step, per_particle_step = 1e-4, 3e-7
    total_steps, interval, fill_steps, final_count = 1_000_000, 10_000, 200_000, 5000

    def particles(step):
        return final_count * min(step / fill_steps, 1.0)

    cost = RunCost()
    for start in range(0, 3 * interval, interval):
        work = sum(particles(step) for step in range(start, start + interval, 100)) * 100
        cost.add(interval, work, per_step * interval + per_particle_step * work)
    assert cost.rates() == pytest.approx((per_step, per_particle_step), rel=ROUND_OFF, abs=0)
    steps_left = total_steps - 3 * interval
    work_left = sum(particles(step) for step in range(3 * interval, total_steps, 100)) * 100
    truth = per_step * steps_left + per_particle_step * work_left
    assert cost.seconds(steps_left, work_left) == pytest.approx(truth, rel=ROUND_OFF, abs=0)
    # one interval at a constant count cannot tell the two apart: the one that fits is taken
    constant = RunCost()
    constant.add(interval, 100 * interval, 2.0)
    assert constant.seconds(interval, 100 * interval) == pytest.approx(2.0, rel=ROUND_OFF, abs=0)


@pytest.mark.parametrize("garbled, reason", [("analysis.json", "not valid JSON"), ("case.toml", "not valid TOML")])
def test_a_garbled_file_in_a_published_run_is_named_in_one_line(tmp_path, garbled, reason):
    """`tdem compare` on a copy of a published run whose analysis.json or case.toml was cut
    short: exit 1 and one line naming the file, no traceback."""
    import shutil

    run = tmp_path / "model_A-seed1"
    shutil.copytree(Path(__file__).parents[1] / "docs" / "reproduce" / "stiffness_1e-2" / "model_A-seed1", run)
    (run / garbled).write_text((run / garbled).read_text()[:200])
    done = subprocess.run([sys.executable, "-m", "tdem.cli", "compare", str(run)], capture_output=True, text=True)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [line for line in done.stderr.strip().splitlines()
                                                if str(run / garbled) in line and reason in line]


def test_the_log_reader_returns_the_progress_records_and_names_a_broken_line(tmp_path):
    from tdem.io.run_folder import read_log

    records = [{"time": 0.001 * k, "step": 100 * k, "kinetic_energy": 1.0 / (k + 1)} for k in range(3)]
    lines = [json.dumps(records[0]), json.dumps({"removed_particles": [{"id": 7}]})] + [json.dumps(r) for r in records[1:]]
    (tmp_path / "log.jsonl").write_text("\n".join(lines) + "\n")
    assert read_log(tmp_path) == records
    (tmp_path / "log.jsonl").write_text("\n".join(lines + ['{"time": 0.0']) + "\n")
    with pytest.raises(ValueError, match=r"log.jsonl, line 5: not a JSON record"):
        read_log(tmp_path)


def test_a_run_resumed_with_a_longer_duration_says_so_in_its_case(tmp_path):
    """The folder's case describes the run it holds: after `--resume --set simulation.duration=…`
    case.toml and /case carry the new duration, /case keeps the one the run started with, and
    the log marks the change."""
    from tdem.case import tomllib
    from tdem.io.run_folder import RunFile, read_log

    out = tmp_path / "run"
    first = simulate("--case", CASE, "--set", "simulation.duration=0.004", "--out", str(out), "--threads", "1",
                     "--quiet", "--no-analysis")
    assert first.returncode == 0, first.stderr
    more = simulate("--resume", str(out), "--set", "simulation.duration=0.008", "--threads", "1", "--quiet",
                    "--no-analysis")
    assert more.returncode == 0, more.stderr
    assert tomllib.loads((out / "case.toml").read_text())["simulation"]["duration"] == 0.008
    with RunFile(out) as run:
        assert tomllib.loads(run.case_toml())["simulation"]["duration"] == 0.008
        at_start = tomllib.loads(run.h5["case"].attrs["toml_at_start"])
        assert at_start["simulation"]["duration"] == 0.004
        final = run.read("final", datasets=())
        time_step = final["time"] / final["step"]
        assert 0.008 - 1e-12 <= final["time"] < 0.008 + time_step  # the step that reaches the new end
    lines = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert lines.count({"case_changed_on_resume": True}) == 1
    assert read_log(out)[-1]["step"] == final["step"]
