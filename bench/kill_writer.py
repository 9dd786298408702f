"""kill -9 at random moments of a snapshot writer, then resume (a reliability check, not a test).

A child process writes snapshots of PARTICLES spheres into run.h5 as fast as it can (the
RunWriter the simulator uses; metadata-heavy for small beds, raw data for large ones); it is
killed with SIGKILL after a random 0.2–1.5 s. Each killed file is opened, its snapshots sorted
into complete, incomplete and dangling (a name whose group was never written), and a resume
(``RunWriter.append``: rebuild, then one more snapshot) must leave a file whose every snapshot
opens. Prints the counts; exits non-zero if a file did not open or resume whole.

    python bench/kill_writer.py --kills 40 --particles 1
    python bench/kill_writer.py --kills 30 --particles 5600
"""
import argparse
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from tdem.io.run_folder import SNAPSHOT_FIELDS, RunFile, RunWriter

VECTOR_FIELDS = ("position", "velocity", "angular_velocity")
KILL_AFTER_S = (0.2, 1.5)  # s after the writer has made its run folder
START_TIMEOUT_S = 60.0  # s for the child to start writing


def state(particles: int) -> dict:
    rng = np.random.default_rng(1)
    return {name: rng.random((particles, 3)) if name in VECTOR_FIELDS else np.arange(particles)
            for name in SNAPSHOT_FIELDS}


def write_forever(run_dir: Path, particles: int):
    writer, data, step = RunWriter(run_dir, "killed", "", ["grain"], [0.01], [2500.0]), state(particles), 0
    writer.log_line({"writing": True})
    while True:
        writer.snapshot(1e-3 * step, step, data)
        step += 1


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=30)
    parser.add_argument("--particles", type=int, default=1)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--child", metavar="DIR", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        write_forever(Path(args.child), args.particles)
    random.seed(args.seed)
    counts = {"kills": 0, "file_unopenable": 0, "with_incomplete": 0, "with_dangling": 0, "resumed_whole": 0}
    with tempfile.TemporaryDirectory() as scratch:
        for kill in range(args.kills):
            run_dir = Path(scratch) / f"run{kill}"
            child = subprocess.Popen([sys.executable, __file__, "--child", str(run_dir), "--particles",
                                      str(args.particles)])
            started = time.monotonic()
            while not (run_dir / "log.jsonl").exists():
                if child.poll() is not None or time.monotonic() - started > START_TIMEOUT_S:
                    sys.exit(f"the writer did not start (exit status {child.poll()})")
                time.sleep(0.01)
            time.sleep(random.uniform(*KILL_AFTER_S))
            child.send_signal(signal.SIGKILL)
            child.wait()
            counts["kills"] += 1
            try:
                with RunFile(run_dir) as run:
                    readable = run.snapshot_groups()
                    counts["with_dangling"] += len(run.h5["snapshots"]) > len(readable)
                    counts["with_incomplete"] += not all(group.attrs.get("complete") for group in readable.values())
            except OSError:
                counts["file_unopenable"] += 1
                continue
            writer = RunWriter.append(run_dir)
            writer.snapshot(1.0, 10 ** 6, state(1))
            writer.close()
            with h5py.File(run_dir / "run.h5", "r") as h5:
                counts["resumed_whole"] += all(h5["snapshots"][name].attrs["complete"] for name in h5["snapshots"])
            shutil.rmtree(run_dir)
    print(counts)
    if counts["file_unopenable"] or counts["resumed_whole"] != counts["kills"]:
        sys.exit("a killed run.h5 did not open or did not resume whole")


if __name__ == "__main__":
    main()
