"""tdem against LIGGGHTS 3.8 on the same work, side by side, in one invocation (issue 8, item 1).

For each scene, size and thread count the same particles, time step, neighbour skin and number of
steps run in tdem (``--threads T``, one process per run) and in LIGGGHTS (1 process, or
``mpirun -np T``), alternating A/B/A/B; the table gives medians over the repeats of

* the stepping loop: tdem's ``Simulation.advance(STEPS)`` after ``advance(WARMUP)`` (compilation,
  first neighbour list); LIGGGHTS' "Loop time" of ``run STEPS`` after ``run WARMUP``;
* the whole process (wall time of the subprocess: start-up, set-up, compilation, both runs),

as ns per particle-step and the ratio tdem / LIGGGHTS (< 1: tdem is faster).

Scenes (beds "at rest": the lattice positions are handed to both codes unsettled; the fcc bed
only sags elastically by ~1e-7 m in the warm-up; no dumps in either code):

  a  fcc bed of monosized spheres (tests/scenes.py: lattice_bed_case, d = 10 mm, E = 60 GPa,
     nu = 0.25, e = 0.3, mu = 0.5, rho = 2500 kg/m^3, dt = 0.2 T_R), box of five plane walls
  b  the same bed in the same box given as a triangle mesh (lattice_bed_case(walls="mesh"))
  c  binary bed, size ratio 4: the fcc bed of d = 10 mm spheres with D = 40 mm spheres embedded on
     a coarse lattice (small spheres inside them removed, each large one lowered until it
     touches a small one): about 1 large per 120 small by number, a third of the solid volume;
     --sizes is the total count
  d  the first 0.5 s of Model F (cases/model_F.toml, shipped settings: insertion, ramp,
     disruptors, container); --sizes does not apply; run 1 step as warm-up, then the rest;
     ns per particle-step uses the particle count at the end of the run (each code's own)

    python bench/compare_liggghts.py                                   # defaults (~15 min)
    python bench/compare_liggghts.py --scenes a --sizes 10000 --threads 1 2 --repeats 3
    python bench/compare_liggghts.py --scenes a b c d --sizes 2000 --steps 200 --repeats 1  # smoke

LIGGGHTS is installed with apt-get (package ``liggghts``) when the ``liggghts`` command is missing.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # tests/scenes.py: the shared scenes

STEPS = 1000
WARMUP_STEPS = 300
MODEL_F_DURATION = 0.5  # s
DIAMETER = 0.01  # m, the small / monosized spheres
SIZE_RATIO = 4
LARGE_SPACING = 1.25  # binary bed: large centres every LARGE_SPACING * D in x, y and z
LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


# ----------------------------------------------------------------------------- scenes
def _materials():
    from tdem.verification import Material

    grain = Material(6e10, 0.25, 2500.0)
    return grain, grain


def _fcc_count(columns: int, layers: int) -> int:
    return ((layers + 1) // 2) * columns ** 2 + (layers // 2) * (columns - 1) ** 2


def _fcc_shape(size: int) -> tuple[int, int]:
    """(columns, layers) of the fcc bed closest to ``size`` spheres, about as high as wide
    (bench/throughput.py's beds: 10 000 -> 23 x 20, 50 000 -> 40 x 32)."""
    known = {10000: (23, 20), 50000: (40, 32)}
    if size in known:
        return known[size]
    best = None
    for columns in range(2, 400):
        layers = max(1, round(0.85 * columns))
        error = abs(_fcc_count(columns, layers) - size)
        if best is None or error < best[0]:
            best = (error, columns, layers)
    return best[1], best[2]


def _binary_case(size: int):
    """The fcc bed of small spheres with large (SIZE_RATIO x) spheres embedded (see the docstring)."""
    from tdem.case import parse_case
    from tdem.verification import case_dict, material_entry

    grain, wall = _materials()
    d, big = DIAMETER, SIZE_RATIO * DIAMETER
    r, R = 0.5 * d, 0.5 * big
    # the shape whose total (small + large) is nearest `size`
    best = None
    for columns in range(8, 300):
        layers = max(8, round(0.85 * columns))
        small, large = _binary_positions(columns, layers, d, big)
        error = abs(len(small) + len(large) - size)
        if best is None or error < best[0]:
            best = (error, columns, layers, small, large)
        if len(small) + len(large) > size:
            break
    _, columns, layers, small, large = best
    low, high = -r, (columns - 0.5) * d
    top = float(max(small[:, 2].max() + r, large[:, 2].max() + R)) + d
    planes = [("floor", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
              ("x_min", (low, 0.0, 0.0), (1.0, 0.0, 0.0)), ("x_max", (high, 0.0, 0.0), (-1.0, 0.0, 0.0)),
              ("y_min", (0.0, low, 0.0), (0.0, 1.0, 0.0)), ("y_max", (0.0, high, 0.0), (0.0, -1.0, 0.0))]
    raw = case_dict(1.0, 0.2, (0.0, 0.0, -9.81),
                ([low - d, low - d, -d], [high + d, high + d, top + d]),
                [material_entry("grain", grain), material_entry("wall", wall)],
                [{"materials": ["grain", "grain"], "restitution": 0.3, "friction": 0.5},
                 {"materials": ["grain", "wall"], "restitution": 0.3, "friction": 0.5}],
                [{"name": "small", "diameter": d, "material": "grain"},
                 {"name": "large", "diameter": big, "material": "grain"}],
                [{"name": name, "material": "wall", "plane": {"point": list(p), "normal": list(n)}}
                 for name, p, n in planes],
                [{"particle_type": "small", "positions": small.tolist()},
                 {"particle_type": "large", "positions": large.tolist()}])
    raw["simulation"]["name"] = "binary_bed"
    return parse_case(raw, source="<binary bed, size ratio 4>")


def _binary_positions(columns: int, layers: int, d: float, big: float):
    from scipy.spatial import cKDTree

    from scenes import lattice_positions

    r, R = 0.5 * d, 0.5 * big
    small = lattice_positions("fcc", columns, layers, d)
    width = (columns - 1) * d
    height = float(small[:, 2].max())
    xs = np.arange(R, width - R + 1e-12, LARGE_SPACING * big) if width > 2 * R else np.array([])
    zs = np.arange(R + d, height - R + 1e-12, LARGE_SPACING * big) if height > 2 * R + d else np.array([])
    large = np.array([(x + 0.25 * d * (k % 2), y, z) for k, z in enumerate(zs) for x in xs for y in xs])
    if not len(large):
        return small, np.zeros((0, 3))
    tree = cKDTree(small)
    inside = set()
    for hits in tree.query_ball_point(large, R + r - 1e-12):
        inside.update(hits)
    small = np.delete(small, sorted(inside), axis=0)
    tree = cKDTree(small)
    contact = R + r
    for index, centre in enumerate(large):  # lower each large sphere until it touches a small one
        drops = []
        for j in tree.query_ball_point(centre, contact + d):
            offset = centre - small[j]
            horizontal = offset[0] ** 2 + offset[1] ** 2
            if horizontal < contact ** 2 and offset[2] > 0:
                drops.append(offset[2] - math.sqrt(contact ** 2 - horizontal))
        if drops:
            large[index, 2] -= max(0.0, min(drops)) * (1.0 - 1e-9)
    return small, large


def build_case(scene: str, size: int):
    from scenes import lattice_bed_case

    if scene in ("a", "b"):
        grain, wall = _materials()
        columns, layers = _fcc_shape(size)
        return lattice_bed_case("fcc", columns=columns, layers=layers, diameter=DIAMETER, particle=grain,
                                wall=wall, restitution=0.3, friction=0.5, rayleigh_fraction=0.2,
                                walls="plane" if scene == "a" else "mesh")
    if scene == "c":
        return _binary_case(size)
    if scene == "d":
        from tdem.case import load_case

        return load_case(ROOT / "cases" / "model_F.toml", overrides={"simulation.duration": MODEL_F_DURATION})
    raise ValueError(f"unknown scene {scene!r}")


def schedule(scene: str, case, steps: int) -> tuple[int, int]:
    """(warm-up steps, timed steps)."""
    if scene == "d":
        from tdem.scene import build_scene, steps_to_reach

        total = max(2, steps_to_reach(case.simulation["duration"], build_scene(case).step.time_step))
        return 1, total - 1
    return WARMUP_STEPS, steps


# ----------------------------------------------------------------------------- tdem side
def tdem_child(scene: str, size: int, threads: int, steps: int) -> dict:
    from tdem.runtime import init_taichi

    init_taichi(threads=threads)
    from tdem.simulation import Simulation

    case = build_case(scene, size)
    warmup, timed = schedule(scene, case, steps)
    start = time.perf_counter()
    sim = Simulation(case)
    sim.advance(warmup)
    setup = time.perf_counter() - start
    start = time.perf_counter()
    sim.advance(timed)
    loop = time.perf_counter() - start
    return {"loop_s": loop, "steps": timed, "warmup": warmup, "particles": sim.n_particles,
            "setup_s": setup, "serial": sim.serial}


def run_tdem(scene: str, size: int, threads: int, steps: int) -> dict:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, __file__, "--child", scene, str(size), str(threads), str(steps)],
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode:
        raise RuntimeError(f"tdem run failed:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["wall_s"] = wall
    return result


# ----------------------------------------------------------------------------- LIGGGHTS side
def write_liggghts(scene: str, case, steps: int, folder: Path) -> Path:
    """The exporter's deck, from its pieces: particles from a data file (``read_data``: one
    ``create_atoms`` + ``set`` per particle is slow for 50 000), no dumps, thermo only at the
    ends, and ``run WARMUP`` + ``run STEPS``."""
    from tdem.io import liggghts_export as lx
    from tdem.scene import build_scene

    lx._check_supported(case)
    tables = build_scene(case)
    warmup, timed = schedule(scene, case, steps)
    materials, _, particle_type_of, wall_type_of = lx._atom_types(case)
    youngs = [case.material(name).youngs_modulus * case.simulation["stiffness_scale"] for name in materials]
    setup = lx._setup_lines(case, tables, len(materials), youngs)
    folder.mkdir(parents=True, exist_ok=True)
    if case.particles:
        low, high = case.simulation["domain_min"], case.simulation["domain_max"]
        rows = []
        for block in case.particles:
            kind = next(k for k in case.particle_types if k.name == block.particle_type)
            density = case.material(kind.material).density
            for position in block.positions:
                rows.append(f"{len(rows) + 1} {particle_type_of[kind.name]} {lx._number(kind.diameter)} "
                            f"{lx._number(density)} " + " ".join(map(lx._number, position)))
        (folder / "data.bench").write_text(
            "LIGGGHTS data file written by bench/compare_liggghts.py\n\n"
            f"{len(rows)} atoms\n{len(materials)} atom types\n\n"
            + "".join(f"{lx._number(low[i])} {lx._number(high[i])} {'xyz'[i]}lo {'xyz'[i]}hi\n" for i in range(3))
            + "\nAtoms\n\n" + "\n".join(rows) + "\n", encoding="ascii")
        setup = [line for line in setup if not line.startswith("region          domain")]
        setup = ["read_data       data.bench" if line.startswith("create_box") else line for line in setup]
    wall_lines, meshes = lx._wall_lines(case, wall_type_of, lx._UniqueIds())
    for relative, text in meshes.items():
        (folder / relative).parent.mkdir(parents=True, exist_ok=True)
        (folder / relative).write_text(text, encoding="ascii")
    insertion_lines, _, _ = lx._insertion_lines(case, particle_type_of, tables.step.time_step)
    lines = (setup + lx._material_lines(case, materials, youngs, tables.step.time_step) + wall_lines
             + insertion_lines
             + ["", "fix             integrate all nve/sphere",
                "thermo_style    custom step atoms ke",
                f"thermo          {max(warmup, timed)}",
                "thermo_modify   lost ignore norm no",
                f"run             {warmup}",
                f"run             {timed}"])
    deck = folder / "in.bench"
    deck.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return deck


def ensure_liggghts(need_mpirun: bool) -> str:
    found = shutil.which("liggghts")
    packages = ([] if found else ["liggghts"]) + (["openmpi-bin"] if need_mpirun and not shutil.which("mpirun")
                                                  else [])
    if not packages:
        return found
    print(f"missing: installing {' '.join(packages)} with apt-get ...", flush=True)
    prefix = [] if os.geteuid() == 0 else (["sudo", "-n"] if shutil.which("sudo") else [])
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for command in (prefix + ["apt-get", "update"], prefix + ["apt-get", "install", "-y", *packages]):
        try:
            done = subprocess.run(command, env=env, capture_output=True, text=True)
        except OSError as error:
            print(f"`{' '.join(command)}` could not run: {error}")
            break
        if done.returncode:
            print(f"`{' '.join(command)}` failed:\n{done.stderr[-2000:]}")
            break
    found = shutil.which("liggghts")
    if not found or (need_mpirun and not shutil.which("mpirun")):
        sys.exit("LIGGGHTS is not installed and could not be installed here. Install it by hand, e.g.\n"
                 "  sudo apt-get update && sudo apt-get install -y liggghts openmpi-bin\n"
                 "(Debian/Ubuntu package liggghts = LIGGGHTS-PUBLIC 3.8), or build LIGGGHTS-PUBLIC from\n"
                 "source and put its binary on PATH as `liggghts`; then run this script again.")
    return found


def run_liggghts(deck: Path, ranks: int) -> dict:
    command = ["liggghts", "-in", deck.name, "-log", "log.bench", "-echo", "none"]
    if ranks > 1:
        root = ["--allow-run-as-root", "--oversubscribe"] if os.geteuid() == 0 else []
        command = ["mpirun", *root, "-np", str(ranks), *command]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    start = time.perf_counter()
    done = subprocess.run(command, cwd=deck.parent, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    loops = LOOP_RE.findall(done.stdout)
    if done.returncode or len(loops) < 2:
        raise RuntimeError(f"LIGGGHTS failed ({' '.join(command)} in {deck.parent}):\n"
                           f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    seconds, procs, steps, atoms = loops[-1]
    return {"loop_s": float(seconds), "steps": int(steps), "particles": int(atoms), "procs": int(procs),
            "wall_s": wall}


# ----------------------------------------------------------------------------- driver
def _median(runs: list[dict], key: str) -> float:
    return statistics.median(run[key] for run in runs)


def _ns(seconds: float, particles: float, steps: float) -> float:
    return 1e9 * seconds / max(particles * steps, 1)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", nargs="+", default=["a", "b", "c", "d"], choices=["a", "b", "c", "d"])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10000, 50000],
                        help="particles in scenes a-c (50 000 is run for a and b only unless --big-all)")
    parser.add_argument("--big-all", action="store_true", help="run every size for scene c too")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                        help="tdem threads = LIGGGHTS MPI ranks (1 = plain `liggghts`, N = mpirun -np N)")
    parser.add_argument("--repeats", type=int, default=3, help="A/B pairs per configuration (median)")
    parser.add_argument("--steps", type=int, default=STEPS, help=f"timed steps after {WARMUP_STEPS} warm-up "
                        "steps (scenes a-c; scene d runs its 0.5 s)")
    parser.add_argument("--keep", help="folder to keep the LIGGGHTS decks and logs in")
    parser.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        scene, size, threads, steps = args.child
        print(json.dumps(tdem_child(scene, int(size), int(threads), int(steps))))
        return

    ensure_liggghts(need_mpirun=max(args.threads) > 1)
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="tdem_vs_liggghts_"))
    load = os.getloadavg()[0]
    print(f"# tdem vs LIGGGHTS: {os.cpu_count()} cores, load average {load:.2f} at start, "
          f"{time.strftime('%Y-%m-%d %H:%M:%S %Z')}; decks in {work}", flush=True)
    configs = []
    for scene in args.scenes:
        sizes = [0] if scene == "d" else (args.sizes if scene != "c" or args.big_all else args.sizes[:1])
        for size in sizes:
            configs.append((scene, size))
    rows = []
    names = {"a": "a: fcc bed, plane walls", "b": "b: fcc bed, mesh box", "c": "c: binary bed 1:4",
             "d": "d: Model F, first 0.5 s"}
    for scene, size in configs:
        case = build_case(scene, size)
        folder = work / f"{scene}_{size}"
        deck = write_liggghts(scene, case, args.steps, folder)
        for threads in args.threads:
            tdem_runs, liggghts_runs = [], []
            for repeat in range(args.repeats):  # A/B/A/B
                tdem_runs.append(run_tdem(scene, size, threads, args.steps))
                liggghts_runs.append(run_liggghts(deck, threads))
                t, lg = tdem_runs[-1], liggghts_runs[-1]
                print(f"  {scene} n={t['particles']} threads/ranks={threads} #{repeat + 1}: tdem loop "
                      f"{t['loop_s']:.3f} s (wall {t['wall_s']:.1f} s), LIGGGHTS loop {lg['loop_s']:.3f} s "
                      f"(wall {lg['wall_s']:.1f} s), load {os.getloadavg()[0]:.2f}", flush=True)
            t_loop, l_loop = _median(tdem_runs, "loop_s"), _median(liggghts_runs, "loop_s")
            t_wall, l_wall = _median(tdem_runs, "wall_s"), _median(liggghts_runs, "wall_s")
            t_n, l_n = _median(tdem_runs, "particles"), _median(liggghts_runs, "particles")
            steps = tdem_runs[0]["steps"]
            total = steps + tdem_runs[0]["warmup"]
            assert liggghts_runs[0]["steps"] == steps, (liggghts_runs[0]["steps"], steps)
            label = f"{threads} (tdem serial path)" if any(run["serial"] for run in tdem_runs) else threads
            rows.append((names[scene], f"{t_n:.0f}" if t_n == l_n else f"{t_n:.0f} / {l_n:.0f}", label, steps,
                         _ns(t_loop, t_n, steps), _ns(l_loop, l_n, steps), t_loop / l_loop,
                         t_wall, l_wall, _ns(t_wall, t_n, total), _ns(l_wall, l_n, total), t_wall / l_wall))
    end_load = os.getloadavg()[0]
    print()
    print(f"Medians of {args.repeats} alternating runs each; {os.cpu_count()} cores; load average "
          f"{load:.2f} at start, {end_load:.2f} at end. Loop: ns per particle-step of the timed steps "
          f"(after the warm-up); whole: wall time of the process (start-up, set-up, compile, all steps). "
          "Beds a-c start from the lattice at rest (not settled by a run). Particles at the end of the run; "
          "'x / y' = tdem / LIGGGHTS where they differ (d: LIGGGHTS drops insertions it cannot place).")
    print()
    print("| scene | particles | threads = ranks | timed steps | tdem loop ns/p-step | LIGGGHTS loop ns/p-step "
          "| loop tdem/LIGGGHTS | tdem whole s | LIGGGHTS whole s | tdem whole ns/p-step "
          "| LIGGGHTS whole ns/p-step | whole tdem/LIGGGHTS |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        name, n, threads, steps, tl, ll, rl, tw, lw, twn, lwn, rw = row
        print(f"| {name} | {n} | {threads} | {steps} | {tl:.1f} | {ll:.1f} | {rl:.2f} | {tw:.1f} | {lw:.1f} "
              f"| {twn:.1f} | {lwn:.1f} | {rw:.2f} |")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
