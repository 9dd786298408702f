"""Studies on Dask with real parts: a LocalCluster started by `tdem reproduce`, and a separately
started `dask scheduler` with two `dask worker` processes on 127.0.0.1, one of which is killed in
the middle of a run — the study still ends with every run usable and the same final states as
the same study run one run after another in one process. The run folder's lock is checked on its
own (waiting for a live holder, taking over a dead one's). Tiny runs: the quick preset of Model A
for a few hundredths of a second of simulated time."""
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from tdem.study.cluster import ClusterConfigError, ClusterSpec, read_cluster_config
from tdem.io.run_lock import LOCK_FILE, RunLock

REPO = Path(__file__).resolve().parents[1]
TINY = ["--quick", "--set", "simulation.stop_when_settled=false", "--quiet"]


def reproduce(out, *arguments, timeout=600):
    return subprocess.run([sys.executable, "-m", "tdem.cli", "reproduce", "--out", str(out), *arguments],
                          capture_output=True, text=True, timeout=timeout, cwd=REPO)


def final_state(run_dir):
    with h5py.File(run_dir / "run.h5", "r") as h5:
        final = h5["final"]
        order = np.argsort(final["id"][...])
        return final.attrs["status"], {name: final[name][...][order] for name in ("position", "velocity",
                                                                                     "angular_velocity")}


def test_a_local_cluster_runs_two_models_with_two_seeds(tmp_path):
    out = tmp_path / "study"
    done = reproduce(out, "--models", "A,B", "--seeds", "2", *TINY, "--set", "simulation.duration=0.02",
                     "--workers", "2")
    assert done.returncode == 0, done.stderr[-3000:]
    names = [f"model_{model}_quick-seed{seed}" for model in "AB" for seed in (1, 2)]
    for name in names:
        assert f"{out / name}: ran" in done.stdout
        assert final_state(out / name)[0] == "completed"
        assert not (out / name / LOCK_FILE).exists()
    assert (out / "compare.md").is_file()
    # seeds differ, so the two runs of a model are two different beds
    assert not np.array_equal(final_state(out / names[0])[1]["position"], final_state(out / names[1])[1]["position"])


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _snapshots(run_dir) -> int:
    try:
        with h5py.File(run_dir / "run.h5", "r", locking=False) as h5:
            return sum(1 for group in h5["snapshots"].values() if group.attrs.get("complete"))
    except (OSError, KeyError):
        return 0


def test_a_worker_killed_mid_run_leaves_a_study_with_the_serial_results(tmp_path):
    """`dask scheduler` + two `dask worker`s; the worker holding the first run's lock is killed
    once that run has written two snapshots: Dask hands the run to the other worker, which
    resumes it from its last complete snapshot (bit for bit)."""
    settings = [*TINY, "--set", "simulation.duration=0.06", "--set", "output.snapshot_interval=0.01",
                "--models", "A", "--seeds", "2"]
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    scheduler = subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    workers = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                 "--no-nanny", "--no-dashboard", "--name", f"w{k}"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO) for k in range(2)]
    try:
        out = tmp_path / "distributed"
        study = subprocess.Popen([sys.executable, "-m", "tdem.cli", "reproduce", "--out", str(out), *settings,
                                  "--scheduler", address], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True, cwd=REPO)
        first = out / "model_A_quick-seed1"
        killed = None
        deadline = time.monotonic() + 300
        while killed is None and time.monotonic() < deadline and study.poll() is None:
            if (first / LOCK_FILE).exists() and _snapshots(first) >= 2:
                holder = RunLock(first).holder()
                if holder:
                    os.kill(int(holder["pid"]), signal.SIGKILL)
                    killed = int(holder["pid"])
            time.sleep(0.2)
        stdout, stderr = study.communicate(timeout=600)
        assert killed in [worker.pid for worker in workers], (killed, stderr[-3000:])
        assert study.returncode == 0, stderr[-3000:]
        assert f"{first}: resumed" in stdout or f"{first}: ran" in stdout
    finally:
        for process in [*workers, scheduler]:
            process.kill()
            process.wait()
    serial = tmp_path / "serial"
    done = reproduce(serial, *settings, "--workers", "1", "--threads-per-run", "1")
    assert done.returncode == 0, done.stderr[-3000:]
    for seed in (1, 2):
        name = f"model_A_quick-seed{seed}"
        status, distributed_state = final_state(out / name)
        serial_status, serial_state = final_state(serial / name)
        assert status == serial_status == "completed"
        for quantity, values in serial_state.items():
            assert np.array_equal(distributed_state[quantity], values), (name, quantity)


def test_a_run_folder_lock_waits_for_a_live_holder_and_takes_over_a_dead_ones(tmp_path):
    run_dir = tmp_path / "run"
    order = []
    with RunLock(run_dir):
        def second():
            with RunLock(run_dir, poll_seconds=0.05):
                order.append("second")
        waiter = threading.Thread(target=second)
        waiter.start()
        time.sleep(0.5)
        order.append("first done")  # the second is still waiting
    waiter.join(timeout=10)
    assert order == ["first done", "second"]
    assert not (run_dir / LOCK_FILE).exists()
    # a lock left by a process that is gone is taken over at once
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (run_dir / LOCK_FILE).write_text(f'{{"host": "{socket.gethostname()}", "pid": {dead.stdout.strip()}, '
                                     '"token": "old"}')
    started = time.monotonic()
    with RunLock(run_dir) as lock:
        assert lock.holder()["token"] == lock.token
    assert time.monotonic() - started < 5
    # and so is one whose holder was killed and not yet reaped by its parent (a zombie)
    killed = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    (run_dir / LOCK_FILE).write_text(f'{{"host": "{socket.gethostname()}", "pid": {killed.pid}, "token": "old"}}')
    killed.kill()
    time.sleep(0.5)  # dead, still in the process table
    started = time.monotonic()
    with RunLock(run_dir) as lock:
        assert lock.holder()["token"] == lock.token
    assert time.monotonic() - started < 5
    killed.wait()


def test_cluster_settings_are_checked_before_anything_starts(tmp_path):
    config = tmp_path / "cluster.toml"
    config.write_text('[cluster]\njobs = 4\nwalltime = "02:00:00"\nmemory = "4GB"\nqueue = "short"\n')
    assert read_cluster_config(config)["queue"] == "short"
    config.write_text('[cluster]\njobs = 4\nwalltime = "02:00:00"\nmemory = "4GB"\nqueues = "short"\n')
    with pytest.raises(ClusterConfigError, match=r"cluster.toml: \[cluster\]\.queues: unknown key"):
        read_cluster_config(config)
    config.write_text('[cluster]\njobs = 4\nmemory = "4GB"\n')
    with pytest.raises(ClusterConfigError, match=r"\[cluster\]\.walltime: required"):
        read_cluster_config(config)
    with pytest.raises(ValueError, match="--cluster-config"):
        ClusterSpec(cluster="slurm")
    done = reproduce(tmp_path / "x", "--models", "A", "--cluster", "slurm", "--cluster-config", str(config))
    assert done.returncode == 1 and "[cluster].walltime: required" in done.stderr
    assert not (tmp_path / "x").exists()  # refused before anything ran


def test_a_slurm_cluster_asks_for_what_the_config_says(tmp_path):
    """The batch script dask-jobqueue would submit (nothing is submitted)."""
    from tdem.study.cluster import jobqueue_cluster

    settings = {"jobs": 3, "walltime": "01:30:00", "memory": "6GB", "queue": "normal", "account": "granular"}
    cluster = jobqueue_cluster("slurm", settings, threads_per_run=2)
    try:
        script = cluster.job_script()
    finally:
        cluster.close()
    for expected in ("#SBATCH -p normal", "#SBATCH -A granular", "#SBATCH -t 01:30:00", "--nthreads 1",
                     "#SBATCH --cpus-per-task=2"):
        assert expected in script, script


def test_a_study_on_dask_stopped_by_sigterm_says_so_and_the_same_command_finishes_it(tmp_path):
    """SIGTERM (like Ctrl-C) to the study's own process while a run is in progress: exit status
    130 and one line saying what happens, no traceback; the same command then ends the study
    (the run finished by its worker on the way out, or resumed)."""
    out = tmp_path / "study"
    settings = ["--models", "A", "--quick", "--set", "simulation.duration=0.15", "--set",
                "simulation.stop_when_settled=false", "--set", "output.snapshot_interval=0.005", "--workers", "2"]
    study = subprocess.Popen([sys.executable, "-m", "tdem.cli", "reproduce", "--out", str(out), *settings],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    run_dir = out / "model_A_quick-seed1"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and study.poll() is None and _snapshots(run_dir) < 2:
        time.sleep(0.2)
    study.send_signal(signal.SIGTERM)
    _, stderr = study.communicate(timeout=120)
    assert study.returncode == 130, stderr[-2000:]
    assert "interrupted: the study stops" in stderr and "Traceback" not in stderr, stderr[-2000:]
    again = reproduce(out, *settings)
    assert again.returncode == 0, again.stderr[-2000:]
    assert any(f"{run_dir}: {action}" in again.stdout for action in ("skipped", "resumed", "ran"))
    assert final_state(run_dir)[0] == "completed"
