"""Studies on a Dask cluster (``dask.distributed``): the runs of ``tdem reproduce``, ``tdem study
sweep`` and ``tdem study stiffness`` (:mod:`tdem.study.runs`) as tasks, one run per worker process
at a time.

Three ways, one code path (:func:`dask_client`):

- a ``LocalCluster`` started by the command itself (the default): ``--workers N`` processes of
  ``--threads-per-run T`` Taichi threads each, N × T chosen to fit the cores;
- ``--scheduler tcp://HOST:PORT``: a running scheduler and its workers (``dask scheduler``,
  ``dask worker``), on this machine or many;
- ``--cluster slurm|pbs --cluster-config FILE``: ``dask-jobqueue`` submits the workers as batch
  jobs with the settings of FILE's ``[cluster]`` table (:data:`JOBQUEUE_KEYS`).

Dask does the scheduling, and when a worker dies it hands that worker's run to another; the run
folders make the rest idempotent (:mod:`tdem.study.runs`): a finished run is skipped, an
interrupted one resumed bit for bit, a folder held by a live process waited for
(:class:`tdem.io.run_folder.RunLock`). Why Dask: a well-kept engine that runs the same tasks on a
laptop, a workstation and a batch cluster, with a dashboard, instead of a home-made job system.
"""
from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from tdem.backend.runtime import usable_cpus
from tdem.case import tomllib
from tdem.run.loop import format_seconds

# The [cluster] keys of a --cluster-config file: their type, and whether they must be given.
# They are dask-jobqueue's own (SLURMCluster / PBSCluster), except ``jobs``: how many batch jobs
# (each one worker process) to start.
JOBQUEUE_KEYS = {
    "jobs": (int, True), "walltime": (str, True), "memory": (str, True), "queue": (str, False),
    "account": (str, False), "cores": (int, False), "interface": (str, False), "local_directory": (str, False),
    "job_script_prologue": (list, False), "job_extra_directives": (list, False), "python": (str, False),
}
CLUSTER_KINDS = ("slurm", "pbs")


class ClusterConfigError(ValueError):
    """A --cluster-config file that cannot be used: names the file, the key and the reason."""


@dataclass(frozen=True)
class ClusterSpec:
    """Where a study's runs go: ``workers`` local processes (None: as many as fit the CPUs this
    process may use), each run on ``threads_per_run`` Taichi threads (None: 1 on a cluster,
    every usable CPU when there is one worker); or a running ``scheduler`` (tcp://host:port); or a batch ``cluster``
    (``slurm``/``pbs``) set up by ``cluster_config`` (a TOML file)."""

    workers: int | None = None
    threads_per_run: int | None = None
    scheduler: str | None = None
    cluster: str | None = None
    cluster_config: Path | None = None

    def __post_init__(self):
        if self.workers is not None and self.workers < 1:
            raise ValueError(f"--workers must be at least 1, got {self.workers}")
        if self.threads_per_run is not None and self.threads_per_run < 1:
            raise ValueError(f"--threads-per-run must be at least 1, got {self.threads_per_run}")
        if self.scheduler and self.cluster:
            raise ValueError("give --scheduler or --cluster, not both")
        if self.cluster is not None and self.cluster not in CLUSTER_KINDS:
            raise ValueError(f"--cluster must be one of {', '.join(CLUSTER_KINDS)}, got {self.cluster!r}")
        if self.cluster is not None and self.cluster_config is None:
            raise ValueError(f"--cluster {self.cluster} needs --cluster-config FILE (its [cluster] table: "
                             f"{', '.join(key for key, (_, required) in JOBQUEUE_KEYS.items() if required)} ...)")

    @property
    def local_workers(self) -> int:
        return self.workers or max(1, usable_cpus() // (self.threads_per_run or 1))

    @property
    def in_process(self) -> bool:
        """One local worker: the runs one after another in this process, no Dask."""
        return self.scheduler is None and self.cluster is None and self.local_workers == 1

    @property
    def run_threads(self) -> int | None:
        """Taichi threads of each run (None: every CPU this process may use)."""
        if self.threads_per_run is not None:
            return self.threads_per_run
        return None if self.in_process else 1


def read_cluster_config(path: str | Path) -> dict:
    """The ``[cluster]`` table of a TOML file, checked against :data:`JOBQUEUE_KEYS`."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ClusterConfigError(f"{path}: cannot read it ({error.strerror})") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise ClusterConfigError(f"{path}: not a TOML file ({error})") from None
    settings = data.get("cluster")
    if not isinstance(settings, dict):
        raise ClusterConfigError(f"{path}: [cluster]: missing (a table of {', '.join(JOBQUEUE_KEYS)})")
    for key, value in settings.items():
        if key not in JOBQUEUE_KEYS:
            raise ClusterConfigError(f"{path}: [cluster].{key}: unknown key (known: {', '.join(JOBQUEUE_KEYS)})")
        kind = JOBQUEUE_KEYS[key][0]
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ClusterConfigError(f"{path}: [cluster].{key}: must be a {kind.__name__}, got {value!r}")
    for key, (_, required) in JOBQUEUE_KEYS.items():
        if required and key not in settings:
            raise ClusterConfigError(f"{path}: [cluster].{key}: required")
    if settings["jobs"] < 1:
        raise ClusterConfigError(f"{path}: [cluster].jobs: must be at least 1, got {settings['jobs']}")
    return dict(settings)


def jobqueue_cluster(kind: str, settings: dict, threads_per_run: int):
    """A dask-jobqueue cluster of ``kind`` (not scaled yet): one worker process per job, of one
    thread (a run at a time), its job asking for ``cores`` (default ``threads_per_run``)."""
    import dask_jobqueue

    options = {key: value for key, value in settings.items() if key != "jobs"}
    options.setdefault("cores", threads_per_run)
    cluster_class = {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster}[kind]
    # processes = 1: one worker per job; its single thread runs one tdem run at a time
    return cluster_class(processes=1, nanny=True, worker_extra_args=["--nthreads", "1"], **options)


@contextmanager
def dask_client(spec: ClusterSpec, say):
    """A ``dask.distributed.Client`` for ``spec`` (its cluster started and closed here)."""
    from dask.distributed import Client, LocalCluster

    cluster = None
    if spec.scheduler:
        client = Client(spec.scheduler)
        where = f"the scheduler at {spec.scheduler}"
    elif spec.cluster:
        settings = read_cluster_config(spec.cluster_config)
        cluster = jobqueue_cluster(spec.cluster, settings, spec.run_threads or 1)
        cluster.scale(jobs=settings["jobs"])
        client = Client(cluster)
        where = f"{settings['jobs']} {spec.cluster} jobs"
    else:
        # processes: Taichi runs once per process; one thread each: one run at a time per worker;
        # no memory limit: a run's memory is its own business, not a reason to kill it
        cluster = LocalCluster(n_workers=spec.local_workers, threads_per_worker=1, processes=True,
                               memory_limit=0, dashboard_address=":0")
        client = Client(cluster)
        where = f"{spec.local_workers} local workers"
    previous = _sigterm_as_interrupt()
    try:
        link = client.dashboard_link if _has_dashboard(client) else "none"
        say(f"dask: {where} ({spec.run_threads or 'all'} thread(s) per run); dashboard {link}")
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _sigterm_as_interrupt():
    """While a study runs on Dask, SIGTERM ends it like Ctrl-C (KeyboardInterrupt in this, the
    client's, process); returns the handler it replaced (None off the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def interrupt(signum, frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)

    return signal.signal(signal.SIGTERM, interrupt)


def _has_dashboard(client) -> bool:
    try:
        return "dashboard" in client.scheduler_info().get("services", {})
    except Exception:  # an old scheduler or none reachable: no link to give
        return False


def run_all(client, task, argument_lists, labels, say) -> list:
    """Submit ``task(*arguments)`` for every entry of ``argument_lists`` and gather the results
    in their order. A task returns (result, wall seconds, summary, whether it computed); one line
    per finished task (its label, summary, wall time) with the study's time left: the mean wall
    time of the tasks that computed (not those that found their run done) × those still to come
    / the workers."""
    from dask.distributed import as_completed

    futures = {client.submit(task, *arguments, pure=False, key=f"tdem-{label}-{os.getpid()}-{time.time_ns()}"):
               index for index, (arguments, label) in enumerate(zip(argument_lists, labels))}
    results = [None] * len(futures)
    walls = []
    try:
        _gather(client, futures, results, walls, labels, say, as_completed)
    except KeyboardInterrupt:
        say("interrupted: the study stops (a run still in progress ends with its worker, finished or cut off "
            "after its last complete snapshot); run the same command again to go on")
        client.cancel(list(futures))
        raise
    return results


def _gather(client, futures, results, walls, labels, say, as_completed):
    for done, future in enumerate(as_completed(futures), start=1):
        index = futures[future]
        result, wall_seconds, summary, computed = future.result()
        results[index] = result
        if computed:
            walls.append(wall_seconds)
        remaining = len(futures) - done
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        if not remaining:
            left = "none"
        elif walls:
            left = "~ " + format_seconds((sum(walls) / len(walls)) * math.ceil(remaining / workers))
        else:
            left = "? (no run has finished yet)"
        say(f"{labels[index]}: {summary}, wall {format_seconds(wall_seconds)} ({done} of {len(futures)} done; "
            f"study left {left})")


def say_on_stderr(progress: bool):
    def say(line: str):
        if progress:
            print(line, file=sys.stderr, flush=True)
    return say
