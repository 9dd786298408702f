"""Taichi start-up, once per process: chosen by the CLI (``--arch``, ``--threads``) or by a
test fixture; :func:`ensure_taichi` starts the CPU backend with defaults when nobody did."""
from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

_started: dict | None = None

# Taichi 1.7 guards its offline cache's index with a lock file that it creates (O_EXCL) and
# removes around each read or write of the index, milliseconds at start-up and at exit. A
# process killed in between (kill -9, the out-of-memory killer, a batch job's wall time) leaves
# the file behind, and from then on every process fails to take the lock after 0.2 s ("Lock
# .../ticache.lock failed"), so it reads no cache, compiles every kernel again (about 10 s of a
# small run's start-up) and saves nothing: a silent slowdown of every later run.
TAICHI_CACHE_LOCK_NAME = "ticache.lock"  # Taichi's kMetadataLockName
STALE_TAICHI_CACHE_LOCK_S = 60.0  # far beyond the longest time Taichi holds it (writing the index)


CGROUP_ROOT = Path("/sys/fs/cgroup")


def cgroup_cpu_limit(root: Path = CGROUP_ROOT) -> float | None:
    """The CPUs this process's control group may use on average (its quota over its period), or
    None without a limit: cgroup v2's ``cpu.max`` ("200000 100000": 2 CPUs; "max 100000": none),
    else v1's ``cpu/cpu.cfs_quota_us`` over ``cpu.cfs_period_us`` (a quota of −1: none). This is
    what ``docker --cpus``, Kubernetes' CPU limits and SLURM's cgroup plugin set."""
    try:
        quota, period = (root / "cpu.max").read_text().split()[:2]
        return None if quota == "max" else int(quota) / int(period)
    except (OSError, ValueError):
        pass
    for folder in (root / "cpu", root / "cpu,cpuacct", root):
        try:
            quota = int((folder / "cpu.cfs_quota_us").read_text())
            period = int((folder / "cpu.cfs_period_us").read_text())
        except (OSError, ValueError):
            continue
        return None if quota <= 0 or period <= 0 else quota / period
    return None


def usable_cpus(cgroup_root: Path = CGROUP_ROOT) -> int:
    """The CPUs this process may run on: its affinity (``taskset``, SLURM's ``--cpus-per-task``,
    ``docker --cpuset-cpus``), capped by its control group's quota rounded up (``docker --cpus
    1.5``: 2), at least 1. ``os.cpu_count()`` counts the machine's, which a process given fewer
    would oversubscribe: its threads then take turns, and a step that waits for all of them
    waits for each turn."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        cpus = os.cpu_count() or 1
    limit = cgroup_cpu_limit(cgroup_root)
    if limit is not None:
        cpus = min(cpus, math.ceil(limit - 1e-9))
    return max(1, cpus)


def oversubscription_note(threads: int, runs_at_once: int = 1) -> str | None:
    """One line when ``runs_at_once`` runs of ``threads`` threads each ask for more CPUs than the
    process may use, saying what it costs and what to do; None when they fit."""
    cpus = usable_cpus()
    asked = threads * runs_at_once
    if asked <= cpus:
        return None
    def plural(count, word):
        return f"{count} {word}{'s' if count != 1 else ''}"

    what = plural(threads, "thread") if runs_at_once == 1 else f"{runs_at_once} runs of {plural(threads, 'thread')}"
    return (f"tdem: {what} on {plural(cpus, 'CPU')} that this process may use (its affinity and cgroup "
            f"quota): the threads take turns on them, so a run steps on at most {plural(cpus, 'lane')}; "
            f"fewer threads or runs at once, or the defaults, use {plural(cpus, 'CPU')} without the wait")


def init_taichi(arch: str = "cpu", threads: int | None = None, debug: bool = False,
                kernel_profiler: bool = False) -> dict:
    """Start Taichi with 64-bit floats on ``arch`` ("cpu" or "gpu": CUDA) and ``threads`` CPU
    threads (None: the CPUs this process may use, :func:`usable_cpus`; a number also forces the scenes' way of stepping,
    :mod:`tdem.run.stepping_path`). Calling it again with the same settings (the same number of
    threads, given or not) does nothing; with other settings it raises (Taichi cannot restart
    safely while fields exist). ``kernel_profiler`` records the time of every kernel
    (bench/profile.py)."""
    global _started
    if threads is not None and threads < 1:
        raise ValueError(f"--threads must be at least 1, got {threads}")
    wanted = {"arch": arch, "threads": threads, "debug": debug, "kernel_profiler": kernel_profiler}
    if _started is not None:
        if not _same_start(_started, wanted):
            raise RuntimeError(f"Taichi is already running with {_started}; cannot switch to {wanted}")
        return _started
    from tdem.backend.taichi_api import ti

    if arch == "gpu":
        _check_cuda_driver()
    elif threads:
        note = oversubscription_note(int(threads))
        if note:
            print(note, file=sys.stderr, flush=True)
    backend = {"cpu": ti.cpu, "gpu": ti.cuda}[arch]
    # advanced_optimization off: the single-thread multi-step kernel then compiles in ~1.5 s
    # instead of ~14 s, and the stepping speed is unchanged within noise (measured on the
    # 10k-sphere bed: 289-294 vs 299-301 ns per particle-step, 2 threads).
    # fast_math off: with it LLVM may fuse or reorder floating-point operations differently in
    # different kernels, so the single-thread multi-step kernel and the parallel kernels drifted
    # apart by 1e-18 after 80 steps (tests/test_neighbors.py); without it every kernel computes
    # exactly the written IEEE arithmetic. Speed unchanged within noise (10k-sphere bed, 1 thread,
    # 3 runs each: 503-562 ns per particle-step with fast_math, 496-528 without).
    options = dict(arch=backend, default_fp=ti.f64, default_ip=ti.i32, debug=debug,
                   offline_cache=True, advanced_optimization=False, fast_math=False,
                   log_level=ti.WARN, kernel_profiler=kernel_profiler)
    # Taichi sizes its pool from the machine's core count: the default is the CPUs this process
    # may use instead (usable_cpus)
    options["cpu_max_num_threads"] = int(threads) if threads else usable_cpus()
    if not debug:
        _lighter_source_positions()
    from tdem.backend.taichi_api import impl

    clear_stale_cache_lock(Path(os.environ.get("TI_OFFLINE_CACHE_FILE_PATH")
                                or impl.default_cfg().offline_cache_file_path))
    ti.init(**options)
    if arch == "gpu" and ti.lang.impl.current_cfg().arch != ti.cuda:
        ti.reset()
        raise RuntimeError("--arch gpu: Taichi could not start CUDA and would fall back to the CPU; "
                           "run with --arch cpu")
    _started = wanted
    return _started


def _same_start(started: dict, wanted: dict) -> bool:
    """Whether ``wanted`` asks for the Taichi that ``started`` runs (threads compared as the
    pool's size: ``threads=None`` on a two-core machine is two)."""
    def pool(threads):
        return int(threads) if threads else usable_cpus()

    return all(started[key] == wanted[key] for key in ("arch", "debug", "kernel_profiler")) and (
        started["arch"] != "cpu" or pool(started["threads"]) == pool(wanted["threads"]))


def clear_stale_cache_lock(cache_dir: Path, stale_after_s: float = STALE_TAICHI_CACHE_LOCK_S) -> bool:
    """Remove Taichi's cache lock in ``cache_dir`` when it is older than ``stale_after_s`` seconds
    (left by a killed process: see :data:`STALE_TAICHI_CACHE_LOCK_S`); say so on stderr. tdem's
    processes check and remove it one at a time (an advisory lock on a file beside it), so that
    none removes a lock another has just taken. Returns whether a lock was removed."""
    lock = Path(cache_dir) / TAICHI_CACHE_LOCK_NAME
    if not lock.exists():
        return False
    try:
        import fcntl
    except ImportError:  # not POSIX: leave Taichi's lock to Taichi
        return False
    try:
        with open(lock.with_name(lock.name + ".tdem-check"), "a") as guard:
            fcntl.flock(guard, fcntl.LOCK_EX)
            age_s = time.time() - lock.stat().st_mtime
            if age_s <= stale_after_s:
                return False
            lock.unlink()
    except OSError:  # gone meanwhile, or a cache folder we may not write: Taichi will say so
        return False
    print(f"tdem: removed {lock}, left {age_s / 60.0:.0f} min ago by a process that was killed; "
          "Taichi's compiled kernels load from its cache again", file=sys.stderr, flush=True)
    return True


def _lighter_source_positions():
    """Taichi's front end, which runs for every kernel of a process also when the compiled code
    then comes from the offline cache, formats a source excerpt with a marker line (TextWrapper)
    for every statement it translates: 0.66 s of a 10k-sphere bed's 4.3 s start-up. Keep the
    file and line of Taichi's messages, drop the excerpt (``debug=True`` keeps Taichi's own)."""
    from tdem.backend.taichi_api import flavour_module

    ast_transformer_utils = flavour_module("lang.ast.ast_transformer_utils")

    context = getattr(ast_transformer_utils, "ASTTransformerContext", None)
    if context is None or not hasattr(context, "get_pos_info"):  # another Taichi: leave it
        return

    def get_pos_info(self, node):
        return f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'

    context.get_pos_info = get_pos_info


def _check_cuda_driver():
    """Refuse ``arch="gpu"`` before Taichi starts when there is no CUDA driver (Taichi 1.7 then
    crashes while looking for another GPU backend instead of reporting it)."""
    import ctypes

    try:
        ctypes.CDLL("libcuda.so.1")
    except OSError:
        raise RuntimeError("--arch gpu needs an NVIDIA GPU with its CUDA driver (libcuda.so.1), and this "
                           "machine has none; run with --arch cpu (the default)") from None


def on_gpu() -> bool:
    """Whether Taichi runs on a GPU (``init_taichi(arch="gpu")``)."""
    return _started is not None and _started["arch"] == "gpu"


def forced_threads() -> int | None:
    """The thread count that ``--threads`` (``init_taichi(threads=...)``) forced, or None."""
    return None if _started is None else _started["threads"]


def cpu_threads() -> int:
    """Taichi's CPU threads (``--threads``; by default the CPUs this process may use)."""
    from tdem.backend.taichi_api import ti

    return int(ti.lang.impl.current_cfg().cpu_max_num_threads)


def stepping_lanes() -> int:
    """The lanes of the parallel stepping kernel: Taichi's threads, but never more than the CPUs
    this process may use. A lane waits at every phase of a step for all the others, so a lane
    without a CPU of its own stops them all while it waits for its turn (measured under
    ``taskset -c 0``: two lanes 40× slower than one thread)."""
    return max(1, min(cpu_threads(), usable_cpus()))


def ensure_taichi(arch: str = "cpu", threads: int | None = None) -> dict:
    """Start Taichi (on the CPU by default) unless it was started already: then the running one
    is kept, whatever ``arch`` and ``threads`` ask."""
    return _started if _started is not None else init_taichi(arch=arch, threads=threads)
