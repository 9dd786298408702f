"""The contact law in f32 against f64 (a benchmark, not a test): what an f32 law would save, and
what it would cost in accuracy, before building it into the engine (issue 33).

Each precision runs in its own process (Taichi starts once, with ``default_fp`` of that
precision, so that the law's literals are of it too; one thread; tdem's compile options). Both
evaluate tdem's own law (:func:`tdem.contact.laws.make_contact_law`, Hertz–Mindlin with
tangential history, the default slots) on the same ``--contacts`` random contact states:

- its cost per contact (ns, best of ``--repeats`` passes), beside what the whole step costs per
  particle on the settled 10k bed (``bench/threads.py``) to see the share a faster law could
  save;
- the largest relative difference of the f32 forces from the f64 ones;
- a resting contact's tangential spring built up over ``--steps`` steps of a slow creep (the
  history the f32 law would keep): its relative difference from f64.

    python bench/f32_law.py --contacts 200000 --repeats 20 --steps 20000
"""
import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# a Model F-like contact of two 5 mm glass beads (SI)
EFFECTIVE_RADIUS = 1.25e-3  # m
EFFECTIVE_YOUNGS = 3.8e8  # Pa (the shipped stiffness_scale 1e-2 of glass)
EFFECTIVE_SHEAR = 1.5e8  # Pa
EFFECTIVE_MASS = 1.4e-4  # kg
RESTITUTION_BETA = -0.2155  # ln e / sqrt(ln² e + π²) at e = 0.5
FRICTION = 0.5
TIME_STEP = 1.7e-6  # s
CREEP_SPEED = 1e-5  # m/s, the tangential speed of a resting contact creeping
CREEP_OVERLAP = 2e-6  # m


def parameters() -> dict:
    root_five_sixths = np.sqrt(5.0 / 6.0)
    return {"effective_radius": EFFECTIVE_RADIUS, "normal_stiffness": 4.0 / 3.0 * EFFECTIVE_YOUNGS,
            "normal_damping": -2.0 * root_five_sixths * RESTITUTION_BETA * np.sqrt(2.0 * EFFECTIVE_YOUNGS * EFFECTIVE_MASS),
            "tangential_stiffness": 8.0 * EFFECTIVE_SHEAR,
            "tangential_damping": -2.0 * root_five_sixths * RESTITUTION_BETA * np.sqrt(8.0 * EFFECTIVE_SHEAR * EFFECTIVE_MASS),
            "friction": FRICTION}


def states(count: int):
    rng = np.random.default_rng(5)
    overlap = rng.uniform(1e-8, 1e-5, count)
    normal = rng.normal(size=(count, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    tangential = rng.normal(size=(count, 3))
    tangential -= np.sum(tangential * normal, axis=1, keepdims=True) * normal
    history = rng.normal(scale=1e-7, size=(count, 3))
    return overlap, normal, rng.uniform(-0.5, 0.5, count), tangential * rng.uniform(0.0, 0.5, (count, 1)), history


def child(precision: str, contacts: int, repeats: int, steps: int, out: Path) -> dict:
    from tdem.backend.taichi_api import ti  # started here, not by tdem.backend.runtime: default_fp is this bench's choice

    real = {"f32": ti.f32, "f64": ti.f64}[precision]
    ti.init(arch=ti.cpu, default_fp=real, cpu_max_num_threads=1, advanced_optimization=False, fast_math=False,
            offline_cache=True, log_level=ti.WARN)
    from tdem.contact import ContactSlots
    from tdem.contact.laws import make_contact_law
    from tdem.engine.views import TableRow

    slots = ContactSlots()
    law = make_contact_law(slots, real=real)
    names = slots.parameter_names
    table = parameters()
    row_values = np.array([table[name] for name in names])
    dtype = {"f32": np.float32, "f64": np.float64}[precision]

    @ti.kernel
    def evaluate(overlap: ti.types.ndarray(), normal: ti.types.ndarray(), normal_speed: ti.types.ndarray(),
                 tangential: ti.types.ndarray(), history: ti.types.ndarray(), row: ti.types.ndarray(),
                 time_step: real, force: ti.types.ndarray()):
        pair_values = ti.Vector([row[c] for c in ti.static(range(len(names)))], dt=real)
        pair = ti.static(TableRow((names, pair_values)))
        ti.loop_config(serialize=True)
        for k in range(overlap.shape[0]):
            n = ti.Vector([normal[k, 0], normal[k, 1], normal[k, 2]], dt=real)
            v_t = ti.Vector([tangential[k, 0], tangential[k, 1], tangential[k, 2]], dt=real)
            h = ti.Vector([history[k, 0], history[k, 1], history[k, 2]], dt=real)
            f, _, _, _ = law(overlap[k], n, normal_speed[k], v_t, ti.Vector([0.0, 0.0, 0.0], dt=real), pair, h,
                             time_step)
            for axis in ti.static(range(3)):
                force[k, axis] = f[axis]

    @ti.kernel
    def creep(n_steps: ti.i32, row: ti.types.ndarray(), time_step: real, spring: ti.types.ndarray()):
        pair_values = ti.Vector([row[c] for c in ti.static(range(len(names)))], dt=real)
        pair = ti.static(TableRow((names, pair_values)))
        n = ti.Vector([0.0, 0.0, 1.0], dt=real)
        v_t = ti.Vector([CREEP_SPEED, 0.0, 0.0], dt=real)
        h = ti.Vector([0.0, 0.0, 0.0], dt=real)
        overlap = ti.cast(CREEP_OVERLAP, real)
        resting = ti.cast(0.0, real)
        ti.loop_config(serialize=True)
        for step in range(n_steps):  # noqa: B007
            _, _, _, h_new = law(overlap, n, resting, v_t, ti.Vector([0.0, 0.0, 0.0], dt=real), pair, h,
                                 time_step)
            for c in ti.static(range(3)):
                h[c] = h_new[c]
        spring[0] = h[0]

    arrays = [np.ascontiguousarray(array, dtype=dtype) for array in states(contacts)]
    overlap, normal, normal_speed, tangential, history = arrays
    row = row_values.astype(dtype)
    force = np.zeros((contacts, 3), dtype=dtype)
    evaluate(overlap, normal, normal_speed, tangential, history, row, TIME_STEP, force)  # compile
    best = np.inf
    for _ in range(repeats):
        begin = time.perf_counter()
        evaluate(overlap, normal, normal_speed, tangential, history, row, TIME_STEP, force)
        ti.sync()
        best = min(best, time.perf_counter() - begin)
    spring = np.zeros(1, dtype=dtype)
    creep(steps, row, TIME_STEP, spring)
    np.save(out, force.astype(np.float64))
    return {"ns_per_contact": 1e9 * best / contacts, "spring": float(spring[0])}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--contacts", type=int, default=200000)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--steps", type=int, default=20000, help="steps of the resting contact's creep")
    parser.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        precision, contacts, repeats, steps, out = args.child
        print(json.dumps(child(precision, int(contacts), int(repeats), int(steps), Path(out))))
        return
    results, forces = {}, {}
    with tempfile.TemporaryDirectory() as folder:
        for precision in ("f64", "f32"):
            out = Path(folder) / f"{precision}.npy"
            output = subprocess.run([sys.executable, __file__, "--child", precision, str(args.contacts),
                                     str(args.repeats), str(args.steps), str(out)],
                                    capture_output=True, text=True, check=True).stdout
            results[precision] = json.loads(output.strip().splitlines()[-1])
            forces[precision] = np.load(out)
    magnitude = np.linalg.norm(forces["f64"], axis=1)
    difference = np.linalg.norm(forces["f32"] - forces["f64"], axis=1) / np.where(magnitude > 0, magnitude, 1.0)
    exact_spring = CREEP_SPEED * TIME_STEP * args.steps
    print(f"contact law, Hertz–Mindlin with history, {args.contacts} contacts, one thread, best of {args.repeats}:")
    for precision in ("f64", "f32"):
        spring = results[precision]["spring"]
        print(f"  {precision}: {results[precision]['ns_per_contact']:.2f} ns per contact; creep spring after "
              f"{args.steps} steps {spring:.9e} m (relative to v t: {abs(spring - exact_spring) / exact_spring:.2e})")
    print(f"  f64 / f32 time: {results['f64']['ns_per_contact'] / results['f32']['ns_per_contact']:.2f}x; "
          f"f32 forces differ from f64 by at most {difference.max():.2e} (median {np.median(difference):.2e}) relative")


if __name__ == "__main__":
    main()
