"""Taichi start-up, once per process: chosen by the CLI (``--arch``, ``--threads``) or by a
test fixture; :func:`ensure_taichi` starts the CPU backend with defaults when nobody did."""
from __future__ import annotations

_started: dict | None = None


def init_taichi(arch: str = "cpu", threads: int | None = None, debug: bool = False,
                kernel_profiler: bool = False) -> dict:
    """Start Taichi with 64-bit floats on ``arch`` ("cpu" or "gpu": CUDA). Calling it again with the
    same settings does nothing; with other settings it raises (Taichi cannot restart safely
    while fields exist). ``kernel_profiler`` records the time of every kernel (bench/profile.py)."""
    global _started
    wanted = {"arch": arch, "threads": threads, "debug": debug, "kernel_profiler": kernel_profiler}
    if _started is not None:
        if _started != wanted:
            raise RuntimeError(f"Taichi is already running with {_started}; cannot switch to {wanted}")
        return _started
    import taichi as ti

    if arch == "gpu":
        _check_cuda_driver()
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
    if threads:
        options["cpu_max_num_threads"] = int(threads)
    if not debug:
        _lighter_source_positions()
    ti.init(**options)
    if arch == "gpu" and ti.lang.impl.current_cfg().arch != ti.cuda:
        ti.reset()
        raise RuntimeError("--arch gpu: Taichi could not start CUDA and would fall back to the CPU; "
                           "run with --arch cpu")
    _started = wanted
    return _started


def _lighter_source_positions():
    """Taichi's front end, which runs for every kernel of a process also when the compiled code
    then comes from the offline cache, formats a source excerpt with a marker line (TextWrapper)
    for every statement it translates: 0.66 s of a 10k-sphere bed's 4.3 s start-up. Keep the
    file and line of Taichi's messages, drop the excerpt (``debug=True`` keeps Taichi's own)."""
    from taichi.lang.ast import ast_transformer_utils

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


def on_one_cpu_thread() -> bool:
    """Whether Taichi runs on the CPU with one thread (``--threads 1``, or a one-core machine):
    then a parallel kernel launch only adds its cost."""
    if _started is None or _started["arch"] != "cpu":
        return False
    import taichi as ti

    return ti.lang.impl.current_cfg().cpu_max_num_threads == 1


def ensure_taichi() -> dict:
    """Start Taichi on the CPU unless it was started already."""
    return _started if _started is not None else init_taichi()
