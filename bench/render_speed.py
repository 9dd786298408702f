"""Frame time of the headless renderer: 60 000 spheres in the Model F container with the Model F
meshes (container, ramp, disruptors), 1920 x 1080, every view preset.

    python bench/render_speed.py [--spheres 60000] [--size 1920x1080] [--frames 7] [--threads 2]

The bed: a jittered cubic lattice filling the container (x 0-300 mm, y ±100 mm) up to the
settled Model F bed's height (175 mm), one sphere in four large, at the Model F size ratio 4:1;
the diameters (about 5.5 and 1.4 mm) are smaller than the thesis' since 60 000 spheres of 20 and
5 mm do not fit the container. Each view renders two warm-up frames (kernel
compilation, first-touch of the buffers), then ``--frames`` frames; the median is reported, with
the time of each phase, and of a full frame with colours and overlays (legend, time stamp, scale
bar) but without PNG encoding, which is timed apart.

The machine may be shared: the load average (os.getloadavg) before and after is printed, and
timings taken while other processes run are slower than on an idle machine.
"""
from __future__ import annotations

import argparse
import io
import os
import statistics
import sys
import time

import numpy as np

#: The settled Model F bed's surface height, m (README, "Running them").
MODEL_F_BED_HEIGHT_M = 0.175
#: Container of the thesis scenes (geometry/models.py): x in [0, 300] mm, y in [-100, 100] mm.
CONTAINER_MIN_M = np.array([0.0, -0.100, 0.0])
CONTAINER_MAX_M = np.array([0.300, 0.100, MODEL_F_BED_HEIGHT_M])
#: Diameters as fractions of the lattice spacing: large spheres almost touch their neighbours,
#: small ones are a quarter of the large (Model F: 20 mm and 5 mm).
LARGE_DIAMETER_PER_SPACING = 0.95
SMALL_DIAMETER_PER_SPACING = LARGE_DIAMETER_PER_SPACING / 4.0
LARGE_FRACTION = 0.25
#: Random displacement of each lattice site, as a fraction of the spacing.
JITTER_PER_SPACING = 0.04
SEED = 1


def lattice_bed(n_spheres: int, seed: int = SEED):
    """Positions (N, 3) m, radii (N,) m and type ids of a jittered lattice filling the bed."""
    extent = CONTAINER_MAX_M - CONTAINER_MIN_M
    spacing = (np.prod(extent) / n_spheres) ** (1.0 / 3.0)
    counts = np.maximum(np.floor(extent / spacing).astype(int), 1)
    counts[2] = int(np.ceil(n_spheres / (counts[0] * counts[1])))
    grid = np.stack(np.meshgrid(*(np.arange(c) for c in counts), indexing="ij"), axis=-1).reshape(-1, 3)[:n_spheres]
    rng = np.random.default_rng(seed)
    position = CONTAINER_MIN_M + (grid + 0.5) * spacing + rng.uniform(-1, 1, grid.shape) * JITTER_PER_SPACING * spacing
    large = rng.random(n_spheres) < LARGE_FRACTION
    radius = 0.5 * spacing * np.where(large, LARGE_DIAMETER_PER_SPACING, SMALL_DIAMETER_PER_SPACING)
    return position, radius, (~large).astype(np.int32), spacing


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spheres", type=int, default=60_000)
    parser.add_argument("--size", default="1920x1080")
    parser.add_argument("--frames", type=int, default=7, help="timed frames per view (after 2 warm-up frames)")
    parser.add_argument("--threads", type=int, default=os.cpu_count())
    parser.add_argument("--views", default="iso,side,top,ramp,section")
    args = parser.parse_args(argv)

    from tdem.backend.runtime import init_taichi

    init_taichi(arch="cpu", threads=args.threads)
    from PIL import Image
    from tdem.geometry.registry import build_scene_meshes
    from tdem.render.camera import parse_size
    from tdem.render.frames import FrameRenderer
    from tdem.render.scene import DrawnMesh, ParticleFrame, TypeTable

    width, height = parse_size(args.size)
    meshes = build_scene_meshes("model_F")
    walls = [DrawnMesh(name, np.asarray(mesh.vertices), np.asarray(mesh.faces)) for name, mesh in meshes.items()]
    position, radius, type_id, _ = lattice_bed(args.spheres)
    frame = ParticleFrame(position=position, radius=radius, type=type_id, id=np.arange(len(radius)),
                          velocity=np.zeros_like(position), time=1.0)
    types = TypeTable(("large", "small"), (2 * radius.max(), 2 * radius.min()))
    load_before = os.getloadavg()
    print(f"render_speed: {len(radius)} spheres (d = {2e3 * radius.max():.2f} / {2e3 * radius.min():.2f} mm), "
          f"{sum(len(w.faces) for w in walls)} wall triangles (Model F), {width}x{height} px, "
          f"{args.threads} threads of {os.cpu_count()} cores")
    print(f"load average before (1, 5, 15 min): {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}"
          " -- other processes on this machine slow the timings down")
    print(f"{'view':8s} {'frame s':>8s} {'splat':>7s} {'shade':>7s} {'walls+AA':>9s} {'+overlay':>9s} {'PNG':>6s}")
    all_frames = []
    for view in args.views.split(","):
        renderer = FrameRenderer(walls, view=view, size=(width, height), types=types,
                                 particle_bounds=frame.bounds())
        colours = np.zeros((len(radius), 3), np.float32)
        for _ in range(2):
            renderer.rasterizer.render(renderer.camera, position, radius, colours, renderer.walls_layer,
                                       renderer.style, renderer.clip)
            image = renderer.render(frame)
        raw, phases, full = [], [], []
        for _ in range(args.frames):
            tic = time.perf_counter()
            renderer.rasterizer.render(renderer.camera, position, radius, colours, renderer.walls_layer,
                                       renderer.style, renderer.clip)
            raw.append(time.perf_counter() - tic)
            phases.append(dict(renderer.rasterizer.last_timings))
            tic = time.perf_counter()
            image = renderer.render(frame)
            full.append(time.perf_counter() - tic)
        tic = time.perf_counter()
        Image.fromarray(image).save(io.BytesIO(), format="PNG", compress_level=3)
        png_s = time.perf_counter() - tic
        median = {key: statistics.median(p[key] for p in phases) for key in phases[0]}
        all_frames += raw
        print(f"{view:8s} {statistics.median(raw):8.3f} {median['splat_s']:7.3f} {median['shade_s']:7.3f} "
              f"{median['walls_and_composite_s']:9.3f} {statistics.median(full):9.3f} {png_s:6.3f}")
    load_after = os.getloadavg()
    print(f"median frame over all views: {statistics.median(all_frames):.3f} s (rasterizer only; '+overlay' adds "
          "colours, legend, time stamp and scale bar)")
    print(f"load average after (1, 5, 15 min): {load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
