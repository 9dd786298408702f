"""The floor of a poured bed's pair loop, outside tdem (a benchmark, not a test): the same
contact arithmetic as tdem's Hertz–Mindlin law with tangential history, over the same settled
random bed (bench/compare_liggghts.py's scene e) and the same half neighbour list (its skin),
in plain C compiled with ``gcc -O2``, one pass with each pair's force added to both particles
(LAMMPS' way, no second pass) — the time a step's pairs cost at the least, on this machine,
whoever writes them.

    python bench/pair_floor.py --rounds 5      # prints the C loop's ns per particle-step
    python bench/stages.py --scene e           # tdem's stages beside it (the same bed)

The bed is at rest, as in the other benches: every pair's arithmetic runs, none slides.
"""
import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))
SOURCE = ROOT / "bench" / "pair_floor" / "pair_loop.c"
COMPILE = ("gcc", "-O2", "-o")


def write_bed(path: Path, size: int) -> None:
    """The bed file pair_loop.c reads: n, pairs (i32); R* (m), 4/3 E* (Pa), 8 G* (Pa), the normal
    and tangential damping factors, friction, time step (s), radius (m) (f64); centres (n x 3
    f64, m); the half list's row starts (n + 1, i32) and neighbours (i32), each row sorted."""
    from scipy.spatial import cKDTree

    import compare_liggghts
    from tdem.scene import build_scene

    case = compare_liggghts.build_case("e", size)
    scene = build_scene(case)
    grain, _ = compare_liggghts._materials()
    pair = case.interaction("grain", "grain")
    positions = compare_liggghts.settle_random_bed(size)
    diameter = compare_liggghts.DIAMETER
    radius = 0.5 * diameter
    pairs = cKDTree(positions).query_pairs(diameter + float(scene.skin), output_type="ndarray")
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    first = np.searchsorted(pairs[:, 0], np.arange(size + 1)).astype(np.int32)
    E, nu = grain.youngs_modulus, grain.poisson_ratio
    effective_modulus = E / (2 * (1 - nu ** 2))  # E* of two equal spheres, Pa
    effective_shear = E / (2 * (1 + nu)) / (2 * (2 - nu))  # G* of two equal spheres, Pa
    mass = grain.density * math.pi / 6 * diameter ** 3
    log_e = math.log(pair.restitution)
    beta = log_e / math.sqrt(log_e ** 2 + math.pi ** 2)
    damping = lambda modulus: -2 * math.sqrt(5 / 6) * beta * math.sqrt(modulus * mass / 2)  # noqa: E731
    header = np.array([radius / 2, 4 / 3 * effective_modulus, 8 * effective_shear, damping(2 * effective_modulus),
                       damping(8 * effective_shear), pair.friction, float(scene.step.time_step), radius])
    with open(path, "wb") as out:
        np.array([size, len(pairs)], np.int32).tofile(out)
        header.tofile(out)
        np.ascontiguousarray(positions, np.float64).tofile(out)
        first.tofile(out)
        np.ascontiguousarray(pairs[:, 1], np.int32).tofile(out)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=10000)
    parser.add_argument("--steps", type=int, default=300, help="steps a round")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        program, bed = folder / "pair_loop", folder / "bed.bin"
        subprocess.run([*COMPILE, str(program), str(SOURCE), "-lm"], check=True)
        write_bed(bed, args.size)
        lines = [subprocess.run([str(program), str(bed), str(args.steps)], check=True, capture_output=True,
                                text=True).stdout.strip() for _ in range(args.rounds)]
    print("\n".join(lines))
    fastest = min(float(line.split(" ns per particle-step")[0].rsplit(" ", 1)[1]) for line in lines)
    print(f"fastest of {args.rounds}: {fastest:.1f} ns per particle-step (C, gcc -O2, one thread, one pass)")


if __name__ == "__main__":
    main()
