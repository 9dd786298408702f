"""Faults and extreme cases: a run that goes wrong stops with a diagnosis and its data; leaks,
blocked insertion and full disks are reported; extreme materials, restitution and friction,
zero gravity, a single particle and a vertex shared by many triangles behave as physics says;
the same case, seed and thread count give the same run."""
import contextlib
import io
import json
import math
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
import trimesh

from tdem.case import parse_case
from tdem.cli import main
from tdem.io.run_folder import SNAPSHOT_FIELDS, RunFile, RunWriter, latest_state, needs_rebuild, read_log, read_removed
from tdem.run.simulation import Simulation
from tdem.run.stepping_path import ALL_THREADS, ONE_THREAD
from tdem.study.verification import impact_case, incline_case, measure_impact
from tolerances import ROUND_OFF

GRAVITY = 9.81  # m/s²


def run_records(run_dir):
    return read_log(run_dir)


def falling_sphere_case(**simulation):
    """One 10 mm sphere 5 mm above the bottom of its domain, nothing below it."""
    raw = {
        "simulation": {"duration": 0.2, "domain_min": [-0.05, -0.05, 0.0], "domain_max": [0.05, 0.05, 0.1],
                       **simulation},
        "output": {"log_interval": 0.01, "snapshot_interval": 0.05},
        "material": [{"name": "grain", "youngs_modulus": 1e8, "poisson_ratio": 0.3, "density": 2500.0}],
        "interaction": [{"materials": ["grain", "grain"], "restitution": 0.5, "friction": 0.5}],
        "particle_type": [{"name": "bead", "diameter": 0.01, "material": "grain"}],
        "particles": [{"particle_type": "bead", "positions": [[0.0, 0.0, 0.01]]}],
    }
    return raw


# ----------------------------------------------------------------------------- guards
def test_energy_created_by_a_far_too_long_step_trips_the_speed_guard(tmp_path):
    """Two spheres meet head-on at 1 m/s with a step as long as their whole Hertz contact: the
    contact throws them apart at ~12 m/s, and once apart no overlap is left to see. The speed
    guard (3× the fastest the inputs allow, here 0.5 m/s) stops the run and blames the step."""
    case = impact_case("sphere", speed=1.0, restitution=1.0)
    hertz_time = Simulation(case).scene.step.hertz_time_min
    raw = dict(case.resolved)
    raw["simulation"] = dict(raw["simulation"], time_step=hertz_time, duration=200 * hertz_time,
                             accept_time_step_beyond_rayleigh_time=True)
    raw["output"] = {"log_interval": 20 * hertz_time}
    sim = Simulation(parse_case(raw))
    with pytest.raises(RuntimeError) as stopped:
        sim.run(tmp_path / "run", progress=False)
    message = str(stopped.value)
    assert "energy is being created" in message and "simulation.max_speed_ratio = 3" in message
    assert "lower simulation.rayleigh_fraction" in message  # the step, not the stiffness
    with h5py.File(tmp_path / "run" / "run.h5", "r") as h5:
        assert h5["final"].attrs["status"] == "unstable"
        speeds = np.linalg.norm(h5["final"]["velocity"][()], axis=1)
    assert np.all(speeds <= 0.5 + 1e-12)  # the last good state: before the impact


def test_a_particle_that_leaves_the_domain_is_reported_and_can_stop_the_run(tmp_path, capsys):
    sim = Simulation(parse_case(falling_sphere_case()))
    sim.run(tmp_path / "report", progress=False)
    warning = capsys.readouterr().err
    assert "1 particles leaked" in warning and "left the domain through its z min face" in warning
    assert run_records(tmp_path / "report")[-1]["leaked"] == 1

    (gone,) = read_removed(tmp_path / "report")  # the log keeps where and when it left
    assert gone["position"][2] < 0.0 and gone["velocity"][2] < 0.0 and 0.0 < gone["time"] < 0.2
    with h5py.File(tmp_path / "report" / "run.h5", "r") as h5:
        assert h5["final"].attrs["leaked"] == 1 and h5["final"].attrs["status"] == "completed"

    sim = Simulation(parse_case(falling_sphere_case(leaks="error")))
    with pytest.raises(RuntimeError, match='simulation.leaks = "error" stops the run'):
        sim.run(tmp_path / "error", progress=False)
    with h5py.File(tmp_path / "error" / "run.h5", "r") as h5:
        assert h5["final"].attrs["status"] == "unstable" and h5["final"].attrs["complete"]


def test_a_sphere_that_jumps_a_thin_plate_is_diagnosed_as_tunnelling(tmp_path):
    """20 m/s at a 1 ms step: 20 mm per step, twice the diameter, across a plate of zero
    thickness. It comes out below, leaves the domain, and the diagnosis blames the step."""
    raw = falling_sphere_case(leaks="error", gravity=[0.0, 0.0, 0.0], time_step=1e-3, duration=0.02,
                              accept_time_step_beyond_rayleigh_time=True)
    raw["particles"][0] = {"particle_type": "bead", "positions": [[0.0, 0.0, 0.08]], "velocities": [[0, 0, -20.0]]}
    raw["output"] = {"log_interval": 0.005}
    raw["wall"] = [{"name": "plate", "material": "grain", "builder": "plate", "builder_params": {
        "corners": [[-0.04, -0.04, 0.05], [0.04, -0.04, 0.05], [0.04, 0.04, 0.05], [-0.04, 0.04, 0.05]]}}]
    sim = Simulation(parse_case(raw))
    with pytest.raises(RuntimeError) as stopped:
        sim.run(tmp_path / "run", progress=False)
    assert "left the domain through its z min face" in str(stopped.value)
    assert "fast enough to pass through a wall between two steps: lower the time step" in str(stopped.value)


@pytest.mark.parametrize("shortfall", ["make_up", "skip"])
def test_an_insertion_region_with_no_room_is_reported_and_the_run_still_ends(tmp_path, capsys, shortfall):
    raw = falling_sphere_case(duration=0.05, gravity=[0.0, 0.0, 0.0])
    raw["wall"] = [{"name": "floor", "material": "grain", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}},
                   {"name": "blocker", "material": "grain", "builder": "plate", "builder_params": {
                       "corners": [[-0.05, -0.05, 0.05], [0.05, -0.05, 0.05], [0.05, 0.05, 0.05],
                                   [-0.05, 0.05, 0.05]]}}]
    # a 4 mm thick region cut through by the plate: no 10 mm sphere fits anywhere in it
    raw["insertion"] = [{"particle_type": "bead", "rate": 1000.0, "count": 10,
                         "region": {"box_min": [-0.04, -0.04, 0.048], "box_max": [0.04, 0.04, 0.052]},
                         "shortfall": shortfall}]
    sim = Simulation(parse_case(raw))
    sim.run(tmp_path / "run", progress=False)
    assert ("placed none of the" if shortfall == "make_up" else "skipped so far") in capsys.readouterr().err
    records = run_records(tmp_path / "run")
    # ran to the end: owing all ten, or having left out every one that fell due (1000 /s)
    assert records[-1]["time"] >= 0.05
    fell_due = int(1000.0 * sim.time + 1e-9)
    assert (records[-1]["insertion_deficit"], sim.inserter.streams[0].skipped) == (
        (10, 0) if shortfall == "make_up" else (0, fell_due))
    assert sim.n_particles == 1


def test_an_unusable_output_folder_is_refused_before_the_run_starts(tmp_path):
    (tmp_path / "a_file").write_text("")
    sim = Simulation(parse_case(falling_sphere_case()))
    with pytest.raises(OSError, match="is a file"):
        sim.run(tmp_path / "a_file" / "run", progress=False)
    assert sim.step_count == 0


def test_a_disk_that_fills_up_mid_run_stops_it_with_the_written_snapshots_intact(tmp_path, monkeypatch):
    snapshot = RunWriter.snapshot
    written = []

    def full_after_two(writer, *arguments):
        if len(written) == 2:
            raise OSError(28, "No space left on device")
        written.append(arguments[1])
        snapshot(writer, *arguments)

    monkeypatch.setattr(RunWriter, "snapshot", full_after_two)
    raw = falling_sphere_case()
    raw["particles"][0]["positions"] = [[0.0, 0.0, 0.09]]
    raw["wall"] = [{"name": "floor", "material": "grain", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}]
    sim = Simulation(parse_case(raw))
    with pytest.raises(OSError, match="No space left on device.*written before are intact.*--resume"):
        sim.run(tmp_path / "run", progress=False)
    with h5py.File(tmp_path / "run" / "run.h5", "r") as h5:
        snapshots = h5["snapshots"]
        assert [snapshots[name].attrs["step"] for name in snapshots] == written
        assert all(snapshots[name].attrs["complete"] for name in snapshots)


@pytest.mark.skipif(os.name != "posix", reason="SIGKILL")
def test_a_run_killed_mid_write_leaves_a_readable_file_that_resumes(tmp_path):
    """kill -9 (no handler runs) while snapshots are written every few steps: run.h5 opens,
    its complete snapshots read, and `tdem simulate --resume` goes on from the newest."""
    raw = falling_sphere_case(duration=5.0)
    raw["particles"][0]["positions"] = [[0.0, 0.0, 0.09]]
    raw["wall"] = [{"name": "floor", "material": "grain", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}]
    raw["output"] = {"log_interval": 0.001, "snapshot_interval": 0.0002}
    import tomli_w

    (tmp_path / "case.toml").write_text(tomli_w.dumps(raw))
    run_dir = tmp_path / "run"
    process = subprocess.Popen([sys.executable, "-m", "tdem.cli", "simulate", "--case", str(tmp_path / "case.toml"),
                                "--out", str(run_dir), "--quiet", "--no-analysis", "--threads", "1"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300  # start-up and compilation included
    while time.monotonic() < deadline and not (run_dir / "log.jsonl").exists():
        time.sleep(0.2)
    while time.monotonic() < deadline and len(run_records(run_dir)) < 20:  # stepping and writing
        time.sleep(0.2)
    process.send_signal(signal.SIGKILL)
    process.wait()
    with RunFile(run_dir) as run:  # the readers skip what the kill left half-written
        assert not run.has_final()  # nothing ran after the kill
        complete = run.complete_groups()
        assert len(complete) >= 5
        newest = max(complete, key=lambda group: int(group.attrs["step"]))
        newest_step, newest_time = int(newest.attrs["step"]), float(newest.attrs["time"])
    status = main(["simulate", "--resume", str(run_dir), "--quiet", "--no-analysis", "--threads", "2",
                   "--set", f"simulation.duration={newest_time + 0.005}"])
    assert status == 0
    with h5py.File(run_dir / "run.h5", "r") as h5:  # rebuilt: every name opens, as h5py users expect
        assert all(h5["snapshots"][name].attrs["complete"] for name in h5["snapshots"])
        assert h5["final"].attrs["status"] == "completed" and h5["final"].attrs["step"] > newest_step


def test_a_snapshot_name_left_dangling_by_a_kill_is_skipped_and_dropped_on_resume(tmp_path):
    """HDF5 is not journaled: kill -9 between two flushes can leave a name in /snapshots whose
    group was never written ("addr overflow"; seen in CI), here a dangling link, and groups not
    marked complete (a /final among them). Readers skip them; the resume rebuilds run.h5 from
    the complete snapshots (their data bit for bit), names what it dropped in the log, and goes
    on numbering after them."""
    writer = RunWriter(tmp_path, "killed", "", ["grain"], [0.01], [2500.0])
    rng = np.random.default_rng(7)
    states = [{name: rng.random((4, 3)) if name in ("position", "velocity", "angular_velocity")
               else np.arange(4) for name in SNAPSHOT_FIELDS} for _ in range(3)]
    for index, state in enumerate(states):
        writer.snapshot(0.1 * index, 100 * index, state)
    writer.h5["snapshots"]["000003"] = h5py.SoftLink("/snapshots/never_written")
    writer.h5["snapshots"].create_group("000004").attrs["complete"] = False
    writer.h5["snapshots"].create_group("000005")  # killed before its first attribute
    writer.h5.create_group("final")  # and before /final was marked complete
    writer.close()

    with RunFile(tmp_path) as run:
        assert run.snapshot_names() == ["000000", "000001", "000002"]
        assert run.snapshot_names(complete_only=False) == ["000000", "000001", "000002", "000004", "000005"]
    assert latest_state(tmp_path)["step"] == 200
    assert needs_rebuild(tmp_path / "run.h5")

    writer = RunWriter.append(tmp_path)
    writer.snapshot(0.3, 300, states[0])
    writer.close()
    with h5py.File(tmp_path / "run.h5", "r") as h5:
        assert list(h5["snapshots"]) == ["000000", "000001", "000002", "000003"] and "final" not in h5
        for name, state in zip(list(h5["snapshots"])[:3], states):
            assert all(np.array_equal(h5["snapshots"][name][field][()], state[field]) for field in SNAPSHOT_FIELDS)
        assert h5["snapshots/000003"].attrs["step"] == 300
        assert list(h5["types/name"].asstr()) == ["grain"]
    log = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    rebuilt = [record for record in log if "run_file_rebuilt" in record]
    assert rebuilt == [{"run_file_rebuilt": {"dropped_snapshots": ["000003", "000004", "000005", "final"]}}]


# ----------------------------------------------------------------------------- extreme cases
def test_an_elastic_sphere_bounces_100_times_keeping_its_energy():
    """e = 1 on a plane under gravity: after 100 bounces the energy is within 0.2 % of the
    start (velocity Verlet on an undamped Hertz spring loses nothing systematically)."""
    raw = falling_sphere_case(duration=10.0, rayleigh_fraction=0.2)
    raw["interaction"][0]["restitution"] = 1.0
    raw["contact"] = {"tangential": "none"}
    raw["wall"] = [{"name": "floor", "material": "grain", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}]
    drop = 0.002  # m, gap under the sphere
    raw["particles"][0]["positions"] = [[0.0, 0.0, 0.005 + drop]]
    sim = Simulation(parse_case(raw))
    mass = 2500.0 * math.pi / 6 * 0.01 ** 3

    def energy():
        data = sim.particles(["position"])
        return sim.kinetic_energy() + mass * GRAVITY * (data["position"][0, 2] - 0.005)

    start = energy()
    bounces, falling = 0, True
    chunk = max(1, int(2e-4 / sim.time_step))  # shorter than a flight, longer than a contact
    while bounces < 100:
        sim.advance(chunk)
        rising = sim.particles(["velocity"])["velocity"][0, 2] > 0
        if falling and rising:
            bounces += 1
        falling = not rising
        assert sim.time < 8.0, "fewer than 100 bounces: energy was lost"
    while sim.max_overlap_ratio() > 0:  # read the energy in flight
        sim.advance(1)
    assert abs(energy() - start) < 2e-3 * start  # 4.4e-4 measured


def test_a_nearly_plastic_impact_rebounds_at_its_small_restitution():
    sim = Simulation(impact_case("wall", speed=1.0, restitution=0.01, rayleigh_fraction=0.02))
    result = measure_impact(sim)
    rebound = result.velocity_after[0, 2] / -result.velocity_before[0, 2]
    # −3.3 % measured at 0.02 T_R: the nearly plastic contact lasts few steps, and its error is
    # the step's (it falls with the step; e ≥ 0.15 in tests/test_impact.py)
    assert rebound == pytest.approx(0.01, rel=0.05, abs=0)


@pytest.mark.parametrize("friction, expected", [(0.0, 1.0), (10.0, 5.0 / 7.0)], ids=["mu=0 slides", "mu=10 rolls"])
def test_friction_zero_slides_and_friction_ten_rolls_down_an_incline(friction, expected):
    angle = math.radians(30.0)
    sim = Simulation(incline_case(30.0, friction))
    sim.advance(int(0.01 / sim.time_step))
    start = sim.particles(["velocity", "angular_velocity"])
    start_time = sim.time
    sim.advance(int(0.05 / sim.time_step))
    end = sim.particles(["velocity", "angular_velocity"])
    acceleration = (end["velocity"][0, 0] - start["velocity"][0, 0]) / (sim.time - start_time)
    assert acceleration == pytest.approx(expected * GRAVITY * math.sin(angle), rel=1e-5, abs=0)  # 1.3e-6 measured
    spin = end["angular_velocity"][0, 1]
    if friction == 0.0:
        assert spin == 0.0
    else:  # rolling: ω r = v
        assert spin * 0.005 == pytest.approx(end["velocity"][0, 0], rel=2e-5, abs=0)  # 2.2e-6 measured


def test_in_zero_gravity_a_lone_sphere_coasts_and_a_collision_conserves_momentum():
    lone = Simulation(parse_case(falling_sphere_case(gravity=[0.0, 0.0, 0.0]) | {
        "particles": [{"particle_type": "bead", "positions": [[0.0, 0.0, 0.05]], "velocities": [[0.1, 0.02, -0.03]]}]}))
    lone.advance(1000)
    position = lone.particles(["position"])["position"][0]
    assert np.allclose(position, [0.1 * lone.time, 0.02 * lone.time, 0.05 - 0.03 * lone.time], rtol=0, atol=1e-14)

    pair = Simulation(impact_case("sphere", diameter=0.01, other_diameter=0.02, speed=2.0, restitution=0.3))
    def momentum():  # ∝ momentum: one density, mass ∝ r³
        data = pair.particles(["radius", "velocity"])
        return (data["radius"][:, None] ** 3 * data["velocity"]).sum(axis=0)

    before = momentum()
    measure_impact(pair)
    assert np.allclose(momentum(), before, rtol=0, atol=1e-14 * np.abs(before).max())


def test_a_single_particle_runs_through_simulate_and_analyze(tmp_path):
    import tomli_w

    raw = falling_sphere_case(duration=0.05)
    raw["wall"] = [{"name": "floor", "material": "grain", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}]
    (tmp_path / "case.toml").write_text(tomli_w.dumps(raw))
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        status = main(["simulate", "--case", str(tmp_path / "case.toml"), "--out", str(tmp_path / "run"),
                       "--quiet", "--threads", "2"])
    assert status == 0, stderr.getvalue()
    assert "failed" not in stderr.getvalue()
    analysis = json.loads((tmp_path / "run" / "analysis.json").read_text())
    assert analysis["n_particles"]["bead"] == 1


@pytest.mark.parametrize("apex_height", [0.0, 2.0 ** -6], ids=["flat fan", "cone apex"])  # float32-exact (STL)
def test_a_sphere_on_a_vertex_shared_by_24_triangles_feels_one_contact(tmp_path, apex_height):
    """A fan of 24 triangles around one vertex (flat, or a 17° cone with the vertex as its apex):
    a sphere right above the vertex, 1 µm into it, feels one contact, along vertex → centre,
    exactly as strong as a plane at the same overlap."""
    from test_mesh import first, floor_plane, scene

    angles = np.linspace(0.0, 2.0 * np.pi, 25)[:-1]
    rim = np.stack([0.05 * np.cos(angles), 0.05 * np.sin(angles), np.zeros(24)], axis=1)
    vertices = np.vstack([[0.0, 0.0, apex_height], rim])
    faces = np.array([[0, 1 + k, 1 + (k + 1) % 24] for k in range(24)])
    trimesh.Trimesh(vertices, faces, process=False).export(tmp_path / "fan.stl")
    position = [[0.0, 0.0, apex_height + 0.005 - 1e-6]]
    on_vertex = scene([{"name": "fan", "material": "grain", "mesh": "fan.stl"}], position,
                      gravity=(0, 0, 0), source=str(tmp_path / "case.toml"))
    on_plane = scene([floor_plane(point=(0, 0, apex_height))], position, gravity=(0, 0, 0))
    force_vertex, force_plane = first(on_vertex, "force")[0], first(on_plane, "force")[0]
    assert np.count_nonzero(on_vertex.state.mesh_triangle.to_numpy()[0] >= 0) == 1
    # the same distance to the vertex as to the plane: 0 measured on both fans
    assert np.linalg.norm(force_vertex - force_plane) <= ROUND_OFF * np.linalg.norm(force_plane)


# ----------------------------------------------------------------------------- determinism
def test_the_same_case_and_seed_give_identical_run_files_on_one_thread_and_on_all(tmp_path):
    """A small pour with insertion (random positions from the seed), once on every thread and
    once on one: every array of every snapshot is bit-identical."""
    raw = falling_sphere_case(duration=0.06, seed=7)
    raw["wall"] = [{"name": "floor", "material": "grain", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}]
    raw["insertion"] = [{"particle_type": "bead", "rate": 2000.0, "count": 60, "velocity": [0, 0, -0.5],
                         "region": {"box_min": [-0.04, -0.04, 0.03], "box_max": [0.04, 0.04, 0.09]}}]
    raw["output"] = {"snapshot_interval": 0.02, "log_interval": 0.01}
    for name, stepping in (("a", ALL_THREADS), ("b", ONE_THREAD)):
        Simulation(parse_case(raw), stepping=stepping).run(tmp_path / name, progress=False)
    with h5py.File(tmp_path / "a" / "run.h5", "r") as a, h5py.File(tmp_path / "b" / "run.h5", "r") as b:
        names = list(a["snapshots"])
        assert names == list(b["snapshots"]) and len(names) >= 3
        assert len(a["final"]["id"]) > 30  # the pour has poured
        for group in [f"snapshots/{name}" for name in names] + ["final"]:
            assert set(a[group]) == set(b[group])
            for field in a[group]:
                assert np.array_equal(a[group][field][()], b[group][field][()]), (group, field)
