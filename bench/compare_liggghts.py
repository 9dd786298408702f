"""tdem against LIGGGHTS 3.8 and LAMMPS on the same work, side by side, in one invocation.

For each scene, size and thread count the same particles, time step, neighbour skin and number of
steps run in tdem (``--threads T``, one process per run) and in each peer (1 process, or
``mpirun -np T``), in turn, round after round; the table gives medians over the repeats of

* the stepping loop: tdem's ``Simulation.advance(STEPS)`` after ``advance(WARMUP)`` (compilation,
  first neighbour list); the peer's "Loop time" of ``run STEPS`` after ``run WARMUP``;
* the whole process (wall time of the subprocess: start-up, set-up, compilation, both runs),

as ns per particle-step and tdem's speed over the peer's (> 1: tdem is faster).

Scenes (beds "at rest": the positions are handed to every code unsettled by it; the fcc bed
only sags elastically by ~1e-7 m in the warm-up; no dumps in any code):

  a  fcc bed of monosized spheres (tests/scenes.py: lattice_bed_case, d = 10 mm, E = 60 GPa,
     nu = 0.25, e = 0.3, mu = 0.5, rho = 2500 kg/m^3, dt = 0.2 T_R), box of five plane walls
  b  the same bed in the same box given as a triangle mesh (lattice_bed_case(walls="mesh"))
  c  binary bed, size ratio 4: the fcc bed of d = 10 mm spheres with D = 40 mm spheres embedded on
     a coarse lattice (small spheres inside them removed, each large one lowered until it
     touches a small one): about 1 large per 120 small by number, a third of the solid volume;
     --sizes is the total count
  e  a settled random bed: 10 000 spheres of scene a's material in a box of five plane
     walls 21 x 1.1 d wide, poured and settled by tdem once (settle_random_bed: a jittered loose
     lattice settled soft, then stiffer, in stretches from rest; cached in ~/.cache/tdem-bench):
     3.7 contacts a sphere among spheres (a frictional random packing, its surface included; the
     fcc bed has 12), 12.6 neighbour-list entries; every code starts from the same centres at rest.
     The only scene run in LAMMPS too: ``pair_style gran/hertz/history`` with ``fix wall/gran
     hertz/history`` (Kn, Kt from the same E and nu, see lammps_coefficients), and in the pair
     floor (``--peers pair-floor``, one thread): bench/pair_floor.c, tdem's contact arithmetic
     over the same half neighbour list in plain C, one pass, each pair's force added to both
     particles as LAMMPS does, no walls and no integration: the least a step's pairs cost here
  d  the first 0.5 s of Model F (cases/model_F.toml, shipped settings: insertion, ramp,
     disruptors, container); --sizes does not apply; run 1 step as warm-up, then the rest;
     ns per particle-step uses the particle count at the end of the run (each code's own)

    python bench/compare_liggghts.py                                   # defaults (~15 min)
    python bench/compare_liggghts.py --scenes a --sizes 10000 --threads 1 2 --repeats 3
    python bench/compare_liggghts.py --scenes e --steps 5000 --repeats 5          # against LAMMPS
    python bench/compare_liggghts.py --scenes e --peers lammps pair-floor --threads 1 --repeats 5
    python bench/compare_liggghts.py --scenes a b c d --sizes 2000 --steps 200 --repeats 1  # smoke

LIGGGHTS and LAMMPS are installed with apt-get (packages ``liggghts``, ``lammps``) when missing.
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
# Debian's packages liggghts, lammps and gcc (the last compiles the pair floor)
PEER_COMMANDS = {"liggghts": "liggghts", "lammps": "lmp", "pair-floor": "gcc"}
PEER_PACKAGES = {"liggghts": "liggghts", "lammps": "lammps", "pair-floor": "gcc"}
PEER_NAMES = {"liggghts": "LIGGGHTS 3.8", "lammps": "LAMMPS gran/hertz/history",
              "pair-floor": "the pairs alone in C (one pass, gcc -O2)"}
PAIR_FLOOR_SOURCE = ROOT / "bench" / "pair_floor.c"
PAIR_FLOOR_RE = re.compile(r"(\d+) particles, .* (\d+) steps: ([0-9.]+) s")
LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


# ----------------------------------------------------------------------------- scenes
def _materials():
    from tdem.study.verification import ElasticMaterial

    grain = ElasticMaterial(6e10, 0.25, 2500.0)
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
    from tdem.study.verification import case_dict, material_entry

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


# scene e: the settled random bed (issue 40): its spheres poured into the box by tdem once and cached
RANDOM_BED_SPACING = 1.1  # the loose start: a lattice of this many diameters, each centre jittered
RANDOM_BED_JITTER = 0.04  # diameters, either way along each axis
# the settling: (stiffness scale, s each stretch, stretches) — fast when soft (a 10x longer time
# step), then stiffer; each stretch starts at rest (a quench), so the bed, buzzing after the
# overlaps of the softer one are released, comes to rest with five or six contacts a sphere
RANDOM_BED_SETTLING = ((0.01, 0.5, 1), (0.01, 0.02, 3), (0.1, 0.005, 4), (1.0, 0.002, 6))
RANDOM_BED_CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "tdem-bench"


def _random_bed_box(size: int) -> tuple[int, float]:
    """(columns of the loose lattice, the box's inner width in m) for ``size`` spheres."""
    columns = max(2, round((size / 1.0) ** (1 / 3) * 0.97))
    return columns, columns * RANDOM_BED_SPACING * DIAMETER


def _box_case(positions, width: float, stiffness_scale: float = 1.0, name: str = "random_bed"):
    """Spheres of DIAMETER at ``positions`` in a box of five plane walls, ``width`` wide (m)."""
    from tdem.case import parse_case
    from tdem.study.verification import case_dict, material_entry

    grain, wall = _materials()
    d = DIAMETER
    top = float(np.max(positions[:, 2])) + d
    planes = [("floor", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
              ("x_min", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)), ("x_max", (width, 0.0, 0.0), (-1.0, 0.0, 0.0)),
              ("y_min", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)), ("y_max", (0.0, width, 0.0), (0.0, -1.0, 0.0))]
    raw = case_dict(1.0, 0.2, (0.0, 0.0, -9.81), ([-d, -d, -d], [width + d, width + d, top + d]),
                    [material_entry("grain", grain), material_entry("wall", wall)],
                    [{"materials": ["grain", "grain"], "restitution": 0.3, "friction": 0.5},
                     {"materials": ["grain", "wall"], "restitution": 0.3, "friction": 0.5}],
                    [{"name": "grain", "diameter": d, "material": "grain"}],
                    [{"name": n, "material": "wall", "plane": {"point": list(p), "normal": list(v)}}
                     for n, p, v in planes],
                    [{"particle_type": "grain", "positions": np.asarray(positions).tolist()}])
    raw["simulation"].update(name=name, stiffness_scale=stiffness_scale)
    return parse_case(raw, source=f"<{name}>")


def settle_random_bed(size: int) -> np.ndarray:
    """The centres of ``size`` spheres poured into the box and settled (m): a jittered loose
    lattice (seed 0) falls and settles at 1 % of the stiffness, then at 10 % and at the real one
    in stretches that each start at rest (RANDOM_BED_SETTLING); cached in RANDOM_BED_CACHE
    (about a minute to make at 10 000 on two threads)."""
    cached = RANDOM_BED_CACHE / f"random_bed_{size}.npy"
    if cached.exists():
        return np.load(cached)
    from tdem.run.simulation import Simulation

    columns, width = _random_bed_box(size)
    spacing = RANDOM_BED_SPACING * DIAMETER
    layers = -(-size // columns ** 2)
    grid = np.stack(np.meshgrid(np.arange(columns), np.arange(columns), np.arange(layers), indexing="ij"),
                    axis=-1).reshape(-1, 3)
    grid = grid[np.lexsort((grid[:, 1], grid[:, 0], grid[:, 2]))][:size]  # the lowest layers first
    rng = np.random.default_rng(0)
    positions = (grid + 0.5) * spacing + rng.uniform(-RANDOM_BED_JITTER, RANDOM_BED_JITTER, grid.shape) * DIAMETER
    for scale, seconds, stretches in RANDOM_BED_SETTLING:
        for _ in range(stretches):
            sim = Simulation(_box_case(positions, width, scale))
            sim.advance(round(seconds / sim.time_step))
            data = sim.particles(["position", "particle_id"])
            positions = data["position"][np.argsort(data["particle_id"])]
    RANDOM_BED_CACHE.mkdir(parents=True, exist_ok=True)
    np.save(cached, positions)
    return positions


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
    if scene == "e":
        return _box_case(settle_random_bed(size), _random_bed_box(size)[1])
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
    from tdem.backend.runtime import init_taichi

    init_taichi(threads=threads)
    from tdem.run.simulation import Simulation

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

    lx.check_supported(case)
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
                rows.append(f"{len(rows) + 1} {particle_type_of[kind.name]} {lx.deck_number(kind.diameter)} "
                            f"{lx.deck_number(density)} " + " ".join(map(lx.deck_number, position)))
        (folder / "data.bench").write_text(
            "LIGGGHTS data file written by bench/compare_liggghts.py\n\n"
            f"{len(rows)} atoms\n{len(materials)} atom types\n\n"
            + "".join(f"{lx.deck_number(low[i])} {lx.deck_number(high[i])} {'xyz'[i]}lo {'xyz'[i]}hi\n" for i in range(3))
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


def run_peer(peer: str, deck: Path, ranks: int) -> dict:
    """Run a deck in LIGGGHTS (``peer = "liggghts"``) or LAMMPS (``"lammps"``): one process, or
    ``mpirun -np ranks``; its last "Loop time" (the timed run) and the process's wall time."""
    command = [PEER_COMMANDS[peer], "-in", deck.name, "-log", "log.bench", "-echo", "none"]
    if ranks > 1:
        root = ["--allow-run-as-root", "--oversubscribe"] if os.geteuid() == 0 else []
        command = ["mpirun", *root, "-np", str(ranks), *command]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    start = time.perf_counter()
    done = subprocess.run(command, cwd=deck.parent, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    loops = LOOP_RE.findall(done.stdout)
    if done.returncode or len(loops) < 2:
        raise RuntimeError(f"{peer} failed ({' '.join(command)} in {deck.parent}):\n"
                           f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    seconds, procs, steps, atoms = loops[-1]
    return {"loop_s": float(seconds), "steps": int(steps), "particles": int(atoms), "procs": int(procs),
            "wall_s": wall}


def write_pair_floor(scene: str, case, steps: int, folder: Path) -> Path:
    """The pair floor of scene e in ``folder``: pair_floor.c compiled, and ``bed.bin`` as it
    reads it — n, pairs (i32); R* (m), 4/3 E* (Pa), 8 G* (Pa), the normal and tangential damping
    factors, friction, time step (s), radius (m) (f64); centres (n x 3 f64, m); the half list
    within d + skin (row starts, n + 1 i32; neighbours with larger index, i32, each row sorted).
    ``steps``: the timed steps (the program's own timer)."""
    from scipy.spatial import cKDTree

    from tdem.scene import build_scene

    if scene != "e":
        raise ValueError("the pair floor runs scene e only")
    folder.mkdir(parents=True, exist_ok=True)
    program = folder / "pair_floor"
    subprocess.run(["gcc", "-O2", "-o", str(program), str(PAIR_FLOOR_SOURCE), "-lm"], check=True)
    coefficients = lammps_coefficients(case)
    reach = DIAMETER + coefficients["skin"]  # m: the list's cut-off
    positions = np.asarray(case.particles[0].positions, dtype=float)
    cells = np.floor((positions - positions.min(axis=0)) / reach).astype(int)
    positions = positions[np.lexsort((cells[:, 0], cells[:, 1], cells[:, 2]))]  # cell order, as tdem and LAMMPS keep
    radius = 0.5 * DIAMETER
    pairs = cKDTree(positions).query_pairs(reach, output_type="ndarray")
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    first = np.searchsorted(pairs[:, 0], np.arange(len(positions) + 1)).astype(np.int32)
    grain, _ = _materials()
    mass = grain.density * math.pi / 6 * DIAMETER ** 3
    # tdem's damping factors: F_n = k_n(δ) δ − c_n (R* δ)^¼ v_n, c_n = −2 √(5/6) β √(2 E* m*) (c_t: 8 G*)
    beta = coefficients["beta"]
    damping = lambda modulus: -2 * math.sqrt(5 / 6) * beta * math.sqrt(modulus * mass / 2)  # noqa: E731
    header = np.array([radius / 2, coefficients["Kn"], coefficients["Kt"], damping(1.5 * coefficients["Kn"]),
                       damping(coefficients["Kt"]), coefficients["friction"], coefficients["time_step"], radius])
    with open(folder / "bed.bin", "wb") as out:
        np.array([len(positions), len(pairs)], np.int32).tofile(out)
        header.tofile(out)
        np.ascontiguousarray(positions).tofile(out)
        first.tofile(out)
        np.ascontiguousarray(pairs[:, 1], np.int32).tofile(out)
    (folder / "steps").write_text(str(steps))
    return program


def run_pair_floor(program: Path) -> dict:
    """The pair floor's timed steps (its own timer) and the process's wall time."""
    start = time.perf_counter()
    done = subprocess.run([str(program), "bed.bin", (program.parent / "steps").read_text()], cwd=program.parent,
                          capture_output=True, text=True, check=True)
    wall = time.perf_counter() - start
    particles, steps, seconds = PAIR_FLOOR_RE.search(done.stdout).groups()
    return {"loop_s": float(seconds), "steps": int(steps), "particles": int(particles), "procs": 1, "wall_s": wall}


# ----------------------------------------------------------------------------- LAMMPS side
def lammps_coefficients(case) -> dict:
    """LAMMPS' ``gran/hertz/history`` coefficients for the case's one material and pair law
    (docs.lammps.org/pair_gran.html): the force is ``sqrt(delta R_eff) (Kn delta - m_eff gamma_n
    v_n)`` normally and Mindlin's ``sqrt(delta R_eff) Kt`` on the shear displacement, so
    ``Kn = 4/3 E*`` (Pa) and ``Kt = 8 G*`` (Pa) are tdem's Hertz-Mindlin stiffness exactly.
    LAMMPS' damping ``m_eff gamma_n sqrt(delta R_eff) v_n`` grows with the overlap as sqrt(delta)
    where Hertz-Mindlin's grows as delta^(1/4), so gamma_n (1/(m s)) is matched at the bed's
    typical overlap, that of a sphere carrying ten spheres' weight; gamma_t = gamma_n / 2
    (LAMMPS' default). The speed compared does not depend on the damping."""
    from tdem.scene import build_scene

    scene = build_scene(case)
    grain = case.material("grain")
    pair = case.interaction("grain", "grain")
    E = grain.youngs_modulus * case.simulation["stiffness_scale"]
    nu = grain.poisson_ratio
    effective_modulus = E / (2 * (1 - nu ** 2))  # E* of two equal spheres, Pa
    effective_shear = E / (2 * (1 + nu)) / (2 * (2 - nu))  # G* of two equal spheres, Pa
    radius = 0.5 * DIAMETER
    mass = grain.density * math.pi / 6 * DIAMETER ** 3
    r_eff, m_eff = radius / 2, mass / 2
    overlap = (10 * mass * 9.81 / (4 / 3 * effective_modulus * math.sqrt(r_eff))) ** (2 / 3)
    log_e = math.log(pair.restitution)
    beta = log_e / math.sqrt(log_e ** 2 + math.pi ** 2)
    stiffness_n = 2 * effective_modulus * math.sqrt(r_eff * overlap)  # S_n, N/m
    damping = -2 * math.sqrt(5 / 6) * beta * math.sqrt(stiffness_n * m_eff)  # Hertz-Mindlin's, N s/m
    gamma_n = damping / (m_eff * math.sqrt(r_eff * overlap))
    return {"Kn": 4 / 3 * effective_modulus, "Kt": 8 * effective_shear, "gamma_n": gamma_n,
            "gamma_t": 0.5 * gamma_n, "friction": pair.friction, "beta": beta, "time_step": float(scene.step.time_step),
            "skin": float(scene.skin)}


def write_lammps(scene: str, case, steps: int, folder: Path) -> Path:
    """The same bed for LAMMPS' classic granular pair: ``pair_style gran/hertz/history`` and one
    ``fix wall/gran hertz/history`` per axis (the box of five plane walls), read from a data file,
    tdem's time step and skin, ``run WARMUP`` + ``run STEPS``, no dumps."""
    if scene != "e":
        raise ValueError("the LAMMPS deck is written for the settled random bed (scene e) only")
    c = lammps_coefficients(case)
    grain = case.material("grain")
    low, high = case.simulation["domain_min"], case.simulation["domain_max"]
    positions = case.particles[0].positions
    width = _random_bed_box(len(positions))[1]
    folder.mkdir(parents=True, exist_ok=True)
    rows = [f"{k + 1} 1 {DIAMETER!r} {grain.density!r} " + " ".join(repr(float(v)) for v in position)
            for k, position in enumerate(positions)]
    (folder / "data.lammps").write_text(
        "LAMMPS data file written by bench/compare_liggghts.py\n\n"
        f"{len(rows)} atoms\n1 atom types\n\n"
        + "".join(f"{float(low[i])!r} {float(high[i])!r} {'xyz'[i]}lo {'xyz'[i]}hi\n" for i in range(3))
        + "\nAtoms # sphere\n\n" + "\n".join(rows) + "\n", encoding="ascii")
    coefficients = f"{c['Kn']!r} {c['Kt']!r} {c['gamma_n']!r} {c['gamma_t']!r} {c['friction']!r} 1"
    lines = ["units           si", "atom_style      sphere", "boundary        f f f", "newton          off",
             "comm_modify     vel yes", "read_data       data.lammps",
             f"neighbor        {c['skin']!r} bin", "neigh_modify    delay 0",
             f"pair_style      gran/hertz/history {coefficients}", "pair_coeff      * *",
             f"timestep        {c['time_step']!r}",
             f"fix             walls_x all wall/gran hertz/history {coefficients} xplane 0.0 {width!r}",
             f"fix             walls_y all wall/gran hertz/history {coefficients} yplane 0.0 {width!r}",
             f"fix             floor all wall/gran hertz/history {coefficients} zplane 0.0 NULL",
             "fix             gravity all gravity 9.81 vector 0 0 -1",
             "fix             integrate all nve/sphere",
             "thermo_style    custom step atoms ke", f"thermo          {max(WARMUP_STEPS, steps)}",
             "thermo_modify   lost ignore norm no", f"run             {WARMUP_STEPS}", f"run             {steps}"]
    deck = folder / "in.lammps"
    deck.write_text("\n".join(lines) + "\n", encoding="ascii")
    return deck


def ensure_peer(command: str, package: str, need_mpirun: bool) -> None:
    """``command`` on PATH, installing Debian's ``package`` (and openmpi-bin) with apt-get if not."""
    packages = ([] if shutil.which(command) else [package]) + (
        ["openmpi-bin"] if need_mpirun and not shutil.which("mpirun") else [])
    if not packages:
        return
    print(f"missing: installing {' '.join(packages)} with apt-get ...", flush=True)
    prefix = [] if os.geteuid() == 0 else (["sudo", "-n"] if shutil.which("sudo") else [])
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for step in (prefix + ["apt-get", "update"], prefix + ["apt-get", "install", "-y", *packages]):
        try:
            done = subprocess.run(step, env=env, capture_output=True, text=True)
        except OSError as error:
            print(f"`{' '.join(step)}` could not run: {error}")
            break
        if done.returncode:
            print(f"`{' '.join(step)}` failed:\n{done.stderr[-2000:]}")
            break
    if not shutil.which(command) or (need_mpirun and not shutil.which("mpirun")):
        sys.exit(f"{command} is not installed and could not be installed here. Install it by hand:\n"
                 f"  sudo apt-get update && sudo apt-get install -y {package} openmpi-bin\n"
                 "then run this script again.")


# ----------------------------------------------------------------------------- driver
def _median(runs: list[dict], key: str) -> float:
    return statistics.median(run[key] for run in runs)


def _ns(seconds: float, particles: float, steps: float) -> float:
    return 1e9 * seconds / max(particles * steps, 1)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", nargs="+", default=["a", "b", "c", "d", "e"], choices=["a", "b", "c", "d", "e"])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10000, 50000],
                        help="particles in scenes a-c and e (50 000 is run for a and b only unless --big-all)")
    parser.add_argument("--big-all", action="store_true", help="run every size for scenes c and e too")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                        help="tdem threads = the peers' MPI ranks (1 = one process, N = mpirun -np N)")
    parser.add_argument("--peers", nargs="+", default=["liggghts", "lammps"], choices=list(PEER_COMMANDS),
                        help="the codes to compare with (LAMMPS and the pair floor on scene e only, the pair "
                        "floor on one thread)")
    parser.add_argument("--repeats", type=int, default=3, help="alternating rounds per configuration (median)")
    parser.add_argument("--steps", type=int, default=STEPS, help=f"timed steps after {WARMUP_STEPS} warm-up "
                        "steps (scenes a-c, e; scene d runs its 0.5 s)")
    parser.add_argument("--keep", help="folder to keep the decks and logs in")
    parser.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        scene, size, threads, steps = args.child
        print(json.dumps(tdem_child(scene, int(size), int(threads), int(steps))))
        return

    for peer in args.peers:
        ensure_peer(PEER_COMMANDS[peer], PEER_PACKAGES[peer], need_mpirun=max(args.threads) > 1 and peer != "pair-floor")
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="tdem_vs_peers_"))
    load = os.getloadavg()[0]
    print(f"# tdem vs {', '.join(PEER_NAMES[peer] for peer in args.peers)}: {os.cpu_count()} cores, load average "
          f"{load:.2f} at start, {time.strftime('%Y-%m-%d %H:%M:%S %Z')}; decks in {work}", flush=True)
    configs = []
    for scene in args.scenes:
        sizes = [0] if scene == "d" else (args.sizes if scene not in "ce" or args.big_all else args.sizes[:1])
        configs.extend((scene, size) for size in sizes)
    rows = []
    names = {"a": "a: fcc bed, plane walls", "b": "b: fcc bed, mesh box", "c": "c: binary bed 1:4",
             "d": "d: Model F, first 0.5 s", "e": "e: settled random bed, plane walls"}
    writers = {"liggghts": write_liggghts, "lammps": write_lammps, "pair-floor": write_pair_floor}
    for scene, size in configs:
        if scene == "e":  # the bed is poured once (cached), before any timing
            settle_random_bed(size)
        case = build_case(scene, size)
        peers = [peer for peer in args.peers if peer == "liggghts" or scene == "e"]
        decks = {peer: writers[peer](scene, case, args.steps, work / f"{scene}_{size}_{peer}") for peer in peers}
        for threads in args.threads:
            peers_here = [peer for peer in peers if peer != "pair-floor" or threads == 1]
            runs = {code: [] for code in ["tdem", *peers_here]}
            for repeat in range(args.repeats):  # tdem, then each peer, round after round
                runs["tdem"].append(run_tdem(scene, size, threads, args.steps))
                for peer in peers_here:
                    runs[peer].append(run_pair_floor(decks[peer]) if peer == "pair-floor"
                                      else run_peer(peer, decks[peer], threads))
                print(f"  {scene} n={runs['tdem'][-1]['particles']} threads/ranks={threads} #{repeat + 1}: "
                      + ", ".join(f"{code} loop {runs[code][-1]['loop_s']:.3f} s (wall {runs[code][-1]['wall_s']:.1f} s)"
                                  for code in runs) + f", load {os.getloadavg()[0]:.2f}", flush=True)
            tdem_runs = runs["tdem"]
            steps, total = tdem_runs[0]["steps"], tdem_runs[0]["steps"] + tdem_runs[0]["warmup"]
            t_n, t_loop, t_wall = (_median(tdem_runs, key) for key in ("particles", "loop_s", "wall_s"))
            label = f"{threads} (tdem serial path)" if any(run["serial"] for run in tdem_runs) else threads
            for peer in peers_here:
                p_n, p_loop, p_wall = (_median(runs[peer], key) for key in ("particles", "loop_s", "wall_s"))
                assert runs[peer][0]["steps"] == steps, (peer, runs[peer][0]["steps"], steps)
                t_ns, p_ns = _ns(t_loop, t_n, steps), _ns(p_loop, p_n, steps)
                rows.append((names[scene], PEER_NAMES[peer], f"{t_n:.0f}" if t_n == p_n else f"{t_n:.0f} / {p_n:.0f}",
                             label, steps, t_ns, p_ns, p_ns / t_ns, t_wall, p_wall,
                             _ns(t_wall, t_n, total), _ns(p_wall, p_n, total)))
    end_load = os.getloadavg()[0]
    print()
    print(f"Medians of {args.repeats} alternating runs each; {os.cpu_count()} cores; load average "
          f"{load:.2f} at start, {end_load:.2f} at end. Loop: ns per particle-step of the timed steps "
          f"(after the warm-up), each code's own timer; speed: the peer's loop ns / tdem's (> 1: tdem is "
          "faster); whole: wall time of the process (start-up, set-up, compile, all steps). Beds a-c start "
          "from the lattice at rest; e from the bed tdem poured and settled (the same centres for every "
          "code). Particles at the end of the run; 'x / y' = tdem / the peer where they differ (d: LIGGGHTS "
          "drops insertions it cannot place).")
    print()
    print("| scene | peer | particles | threads = ranks | timed steps | tdem loop ns/p-step | peer loop ns/p-step "
          "| tdem speed / peer's | tdem whole s | peer whole s | tdem whole ns/p-step | peer whole ns/p-step |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, peer, n, threads, steps, tl, pl, speed, tw, pw, twn, pwn in rows:
        print(f"| {name} | {peer} | {n} | {threads} | {steps} | {tl:.1f} | {pl:.1f} | {speed:.2f} | {tw:.1f} "
              f"| {pw:.1f} | {twn:.1f} | {pwn:.1f} |")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
