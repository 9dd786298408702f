"""Is a run's final bed a published one, bit for bit? A run folder's ``/final`` (or a published
copy's ``final.npz``) against another, particle by particle (matched by id): the same ids,
types and radii, and the largest distance between a particle's two centres (0: bit for bit).

    python bench/same_bed.py runs/model_F-20261225 docs/reproduce/stiffness_1e-2/model_F-seed1

Exits 0 when the two beds are the same to the last bit, 1 otherwise.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tdem.io.run_folder import read_compact_final, read_snapshot  # noqa: E402

FIELDS = ("id", "type", "radius", "position")


def final_state(folder: Path) -> dict:
    """The final state of a run folder (``run.h5``) or of its published copy (``final.npz``),
    its particles in id order."""
    state = read_snapshot(folder) if (folder / "run.h5").is_file() else read_compact_final(folder / "final.npz")
    order = np.argsort(state["id"], kind="stable")
    return {**{name: np.asarray(state[name])[order] for name in FIELDS}, "step": int(state["step"]),
            "time": float(state["time"])}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("reference", type=Path)
    args = parser.parse_args()
    ours, theirs = final_state(args.run_dir), final_state(args.reference)
    print(f"{args.run_dir}: step {ours['step']}, t = {ours['time']!r} s, {len(ours['id'])} particles")
    print(f"{args.reference}: step {theirs['step']}, t = {theirs['time']!r} s, {len(theirs['id'])} particles")
    if len(ours["id"]) != len(theirs["id"]) or not np.array_equal(ours["id"], theirs["id"]):
        print("different particles (ids)")
        return 1
    same = {name: bool(np.array_equal(ours[name], theirs[name])) for name in FIELDS}
    distance = np.linalg.norm(ours["position"] - theirs["position"], axis=1)
    print("same " + ", ".join(f"{name}: {'yes' if equal else 'no'}" for name, equal in same.items())
          + f"; centres apart: largest {distance.max():.3g} m, median {np.median(distance):.3g} m")
    bit_for_bit = all(same.values()) and ours["step"] == theirs["step"] and ours["time"] == theirs["time"]
    print("bit for bit" if bit_for_bit else "not the same bed")
    return 0 if bit_for_bit else 1


if __name__ == "__main__":
    sys.exit(main())
