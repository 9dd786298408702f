"""The GPU check: the physics tests on Taichi's GPU backend and the bed benchmark, in under
five minutes, on a machine with an NVIDIA GPU (CUDA driver) and tdem installed with its test
extras. CI never runs it (CI has no GPU).

    python bench/gpu_check.py            # prints a summary; exit 0 only if every stage passed
    python bench/gpu_check.py --quick    # the impact tests and one bed size

Stages, each with its own time limit so the whole stays under TOTAL_LIMIT_S:
1. the device: ``nvidia-smi``, and Taichi started with ``arch=gpu`` (refused, not silently
   run on the CPU, when there is no GPU);
2. the physics tests (closed forms: Hertz impact, restitution, oblique impact, rolling on an
   incline, the contact slots) with ``TDEM_TEST_ARCH=gpu``, so the same kernels compile for CUDA;
3. ``bench/throughput.py`` on the settled fcc bed at 50 000 and 200 000 spheres on the GPU,
   then 50 000 on the CPU (all threads) in the same run for the ratio.
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TOTAL_LIMIT_S = 290
PHYSICS_TESTS = ["tests/test_impact.py", "tests/test_motion.py", "tests/test_contact_slots.py"]
QUICK_TESTS = ["tests/test_impact.py"]


def stage(name: str, command: list[str], limit_s: float, env=None) -> tuple[bool, str, float]:
    start = time.perf_counter()
    try:
        result = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=limit_s,
                                env={**os.environ, **(env or {})})
        passed, output = result.returncode == 0, result.stdout + result.stderr
    except subprocess.TimeoutExpired as expired:
        passed = False
        output = f"timed out after {limit_s:.0f} s\n" + (expired.stdout or b"").decode(errors="replace")[-4000:]
    except FileNotFoundError as missing:
        passed, output = False, str(missing)
    seconds = time.perf_counter() - start
    print(f"== {name}: {'passed' if passed else 'FAILED'} in {seconds:.0f} s", flush=True)
    return passed, output, seconds


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="the impact tests and the 50k bed only")
    args = parser.parse_args()
    started = time.perf_counter()
    results = {}

    passed, output, _ = stage("device", ["nvidia-smi", "--query-gpu=name,memory.total,driver_version",
                                         "--format=csv,noheader"], 20)
    print(output.strip())
    results["device"] = passed
    probe = ("from tdem.backend.runtime import init_taichi; init_taichi(arch='gpu'); from tdem.backend.taichi_api import ti; "
             "print('taichi arch:', ti.lang.impl.current_cfg().arch)")
    passed, output, _ = stage("taichi on the GPU", [sys.executable, "-c", probe], 60)
    print(output.strip().splitlines()[-1] if output.strip() else "")
    results["taichi gpu"] = passed
    if not passed:
        print(output[-3000:])
        print("no GPU backend: nothing more to check")
        return 1

    tests = QUICK_TESTS if args.quick else PHYSICS_TESTS
    remaining = TOTAL_LIMIT_S - (time.perf_counter() - started)
    passed, output, _ = stage("physics tests, arch=gpu", [sys.executable, "-m", "pytest", "-q", "-p",
                                                          "no:cacheprovider", *tests],
                              0.6 * remaining, env={"TDEM_TEST_ARCH": "gpu"})
    print("\n".join(output.strip().splitlines()[-15:]))
    results["physics tests"] = passed

    sizes = ["50000"] if args.quick else ["50000", "200000"]
    benches = [("gpu", sizes), ("cpu", ["50000"])]
    for arch, bench_sizes in benches:
        remaining = TOTAL_LIMIT_S - (time.perf_counter() - started)
        if remaining < 20:
            print(f"== bed benchmark on {arch}: skipped, {remaining:.0f} s left of {TOTAL_LIMIT_S} s")
            results[f"bed {arch}"] = False
            continue
        threads = str(os.cpu_count() or 1)
        passed, output, _ = stage(f"bed benchmark, {arch}",
                                  [sys.executable, "bench/throughput.py", "--arch", arch, "--sizes", *bench_sizes,
                                   "--threads", threads, "--steps", "1000"], remaining / (2 if arch == "gpu" else 1))
        print("\n".join(output.strip().splitlines()[-4:]))
        results[f"bed {arch}"] = passed
    print(json.dumps({"stages": results, "seconds": round(time.perf_counter() - started)}))
    return 0 if all(results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
