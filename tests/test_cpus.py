"""The CPUs tdem may use: its affinity capped by its control group's quota, not the machine's
core count, for Taichi's threads, the stepping lanes and the local Dask workers."""
import os
import subprocess
import sys

import pytest

from tdem.study.cluster import ClusterSpec
from tdem.backend.runtime import cgroup_cpu_limit, oversubscription_note, usable_cpus

ONE_CPU = {min(os.sched_getaffinity(0))}


def write_cgroup(root, files: dict):
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


@pytest.mark.parametrize("files, limit", [
    ({"cpu.max": "max 100000\n"}, None),
    ({"cpu.max": "150000 100000\n"}, 1.5),
    ({"cpu.max": "50000 100000\n"}, 0.5),
    ({"cpu/cpu.cfs_quota_us": "-1\n", "cpu/cpu.cfs_period_us": "100000\n"}, None),
    ({"cpu/cpu.cfs_quota_us": "200000\n", "cpu/cpu.cfs_period_us": "100000\n"}, 2.0),
    ({}, None),
], ids=["v2 no limit", "v2 1.5 CPUs", "v2 half a CPU", "v1 no limit", "v1 2 CPUs", "no cgroup"])
def test_the_cgroup_quota_is_read_from_v2_or_v1(tmp_path, files, limit):
    assert cgroup_cpu_limit(write_cgroup(tmp_path, files)) == limit


def test_the_usable_cpus_are_the_affinity_capped_by_the_quota_rounded_up(tmp_path):
    affinity = len(os.sched_getaffinity(0))
    assert usable_cpus(write_cgroup(tmp_path / "none", {"cpu.max": "max 100000"})) == affinity
    assert usable_cpus(write_cgroup(tmp_path / "half", {"cpu.max": "50000 100000"})) == 1
    assert usable_cpus(write_cgroup(tmp_path / "wide", {"cpu.max": f"{100000 * (affinity + 3)} 100000"})) == affinity
    if affinity >= 2:
        assert usable_cpus(write_cgroup(tmp_path / "one and a half", {"cpu.max": "150000 100000"})) == 2


def test_under_one_cpu_of_affinity_taichi_and_the_lanes_take_one_and_threads_beyond_it_are_named():
    """As ``taskset -c 0`` would: a process pinned to one CPU starts Taichi on one thread (the
    machine's cores are not its), steps on one thread, and ``--threads 2`` there gets two Taichi
    threads on one lane, with the line that says why."""
    program = f"""
import os, sys
os.sched_setaffinity(0, {ONE_CPU!r})
from tdem.backend.runtime import init_taichi, cpu_threads, stepping_lanes, usable_cpus
threads = None if sys.argv[1] == "default" else int(sys.argv[1])
init_taichi(threads=threads)
from tdem.run.simulation import Simulation
from tdem.study.verification import impact_case
sim = Simulation(impact_case("sphere"))
print(usable_cpus(), cpu_threads(), stepping_lanes(), sim.stepping.forced.replace(" ", "_"))
"""
    def run(threads):
        done = subprocess.run([sys.executable, "-c", program, threads], capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        return done.stdout.splitlines()[-1].split(), done.stderr  # after Taichi's banner

    (cpus, threads, lanes, stepping), message = run("default")
    assert (cpus, threads, lanes, stepping) == ("1", "1", "1", "one_thread")
    assert "CPU" not in message
    words, message = run("2")
    assert words[:3] == ["1", "2", "1"]  # two Taichi threads, one lane
    assert "2 threads on 1 CPU" in message and "lane" in message


def test_local_workers_and_their_note_count_the_usable_cpus(monkeypatch):
    monkeypatch.setattr("tdem.study.cluster.usable_cpus", lambda *args: 1)
    monkeypatch.setattr("tdem.backend.runtime.usable_cpus", lambda *args: 1)
    assert ClusterSpec().local_workers == 1  # one run at a time, in this process
    assert ClusterSpec(threads_per_run=1).in_process
    assert oversubscription_note(1, runs_at_once=1) is None
    note = oversubscription_note(1, runs_at_once=2)
    assert note.startswith("tdem: 2 runs of 1 thread on 1 CPU") and "\n" not in note
