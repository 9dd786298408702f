"""The seam test of the mesh contact rule in tdem and in LIGGGHTS 3.8, side by side.

Nine elastic, frictionless bounces (tests/scenes.py: ridge_bounce_case): a sphere (d = 20 mm,
E = 700 MPa on a 7 GPa wall) falls at 1 m/s along a face normal onto a convex ridge of 7.5°, 30°
and 90°, 0.5 mm beside it on either face (it must leave along that face's normal), or onto the
ridge itself (it must leave along its incoming direction). The same deck runs in LIGGGHTS
(``tdem export liggghts``' writer, its ``curvature`` at the case's 5°). Prints each code's exit
speed error and angle off the correct direction.

    python bench/seam_liggghts.py             # ~30 s; needs the liggghts command (apt-get install liggghts)
"""
from __future__ import annotations

import glob
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/scenes.py

from tdem.io.liggghts_dump import read_dump_frames  # noqa: E402
from tdem.io.liggghts_export import DECK_NAME, write_deck  # noqa: E402
from tdem.backend.runtime import init_taichi  # noqa: E402
from tdem.run.simulation import Simulation  # noqa: E402
from scenes import exit_errors, ridge_bounce_case  # noqa: E402


def liggghts_velocities(case, folder: Path) -> np.ndarray:
    """Run the case's deck in LIGGGHTS; the final velocities, by particle id."""
    write_deck(case, folder)
    with open(folder / "screen.txt", "w") as screen:
        subprocess.run([shutil.which("liggghts"), "-in", DECK_NAME, "-log", "log.liggghts"], cwd=folder,
                       stdout=screen, stderr=subprocess.STDOUT, check=True, timeout=600)
    final = read_dump_frames(sorted(glob.glob(str(folder / "post" / "*.dump"))))[-1]
    return final.vectors("vx", "vy", "vz")


def main():
    if shutil.which("liggghts") is None:
        sys.exit("liggghts not found: apt-get install liggghts")
    init_taichi(arch="cpu", threads=1)
    folder = Path(tempfile.mkdtemp(prefix="seam_"))
    case, expected = ridge_bounce_case(folder)
    sim = Simulation(case)
    sim.advance(int(round(case.simulation["duration"] / sim.time_step)))
    data = sim.particles(["velocity", "particle_id"])
    ours = exit_errors(data["velocity"][np.argsort(data["particle_id"])], expected)
    theirs = exit_errors(liggghts_velocities(case, folder / "liggghts"), expected)
    print("| ridge | where | tdem: \\|v\\| − 1 (m/s) | tdem: off (°) | LIGGGHTS 3.8: \\|v\\| − 1 (m/s) | LIGGGHTS: off (°) |")
    print("|---|---|---|---|---|---|")
    for (angle, place, speed, off), (_, _, their_speed, their_off) in zip(ours, theirs):
        print(f"| {angle:g}° | {place} | {speed:+.1e} | {off:.1e} | {their_speed:+.1e} | {their_off:.2g} |")


if __name__ == "__main__":
    main()
