"""Command-line entries of the renderer: ``tdem render`` and ``tdem export vtk``.

:func:`add_render_command` and :func:`add_export_target` register them on the ``tdem`` parser
(:func:`tdem.cli.build_parser`); each sets ``handler=function`` with ``function(args) -> int``
(the exit status).
"""
from __future__ import annotations

import sys

from tdem.backend.runtime import ensure_taichi, init_taichi
from tdem.cli.common import at_least_one
# light imports only: the parser is built for every tdem command; the renderer loads in the handlers
from tdem.render.camera import DEFAULT_IMAGE_SIZE, parse_size
from tdem.render.colors import COLOR_KEYS
from tdem.render.video import DEFAULT_FPS
from tdem.render.views import VIEW_NAMES


def _start_taichi(args) -> None:
    if getattr(args, "threads", None):
        init_taichi(arch="cpu", threads=args.threads)
    else:
        ensure_taichi()


def command_render(args) -> int:
    """``tdem render RUN_DIR``: one PNG per snapshot (and an MP4 with ``--video``) per view."""
    from tdem.render.video import render_run

    size = parse_size(args.size)
    _start_taichi(args)
    views = VIEW_NAMES if args.view == "all" else (args.view,)
    for view in views:
        result = render_run(args.run_dir, view=view, color_by=args.color_by, size=size, out_dir=args.out,
                            video=args.video, fps=args.fps, write_png=not args.no_png,
                            progress=None if args.quiet else sys.stderr)
        where = [str(path) for path in (result.frames_dir, result.video_path) if path is not None]
        mean = sum(result.seconds_per_frame) / max(len(result.seconds_per_frame), 1)
        print(f"{view}: {result.n_frames} frames ({mean:.2f} s each) -> {', '.join(where)}")
    return 0


def command_export_vtk(args) -> int:
    """``tdem export vtk RUN_DIR``: .vtu per snapshot, walls as .vtp/.stl, a .pvd time series."""
    from tdem.render.vtk import export_run_vtk

    result = export_run_vtk(args.run_dir, out_dir=args.out, contact_tolerance=args.contact_tolerance,
                            progress=None if args.quiet else sys.stderr)
    print(f"{len(result.particle_files)} particle files, {len(result.wall_files)} wall files -> {result.pvd}")
    return 0


def add_render_command(subparsers) -> None:
    """Register ``tdem render`` on ``subparsers`` (what ``add_subparsers`` returned)."""
    width, height = DEFAULT_IMAGE_SIZE
    render = subparsers.add_parser("render", help="frames (PNG) and a video (MP4) of a run's snapshots, headless")
    render.add_argument("run_dir", metavar="RUN_DIR")
    render.add_argument("--view", default="iso", choices=VIEW_NAMES + ("all",),
                        help="iso (the whole scene), side (the whole scene from the side), container (the "
                             "container alone from the side), top, ramp (looking down the ramp), section (the "
                             "bed cut at the container's middle), or all of them (default iso)")
    render.add_argument("--color-by", default="type", choices=COLOR_KEYS,
                        help="particle colours: type, speed (m/s), height (m), diameter (m) or cn (contacts); "
                             "default type")
    render.add_argument("--video", action="store_true", help="also encode the frames as an H.264 MP4")
    render.add_argument("--size", default=f"{width}x{height}", metavar="WxH", help=f"image size in pixels (default {width}x{height})")
    render.add_argument("--out", metavar="DIR", help="output folder (default RUN_DIR/frames): DIR/<view>/*.png, DIR/<view>.mp4")
    render.add_argument("--fps", type=float, default=DEFAULT_FPS, help=f"video frames per second (default {DEFAULT_FPS:g})")
    render.add_argument("--no-png", action="store_true", help="with --video: write only the MP4")
    render.add_argument("--threads", type=at_least_one, metavar="N", help="CPU threads for the kernels (default: all)")
    render.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    render.set_defaults(handler=command_render)


def add_export_target(export_subparsers) -> None:
    """Register ``vtk`` under ``tdem export`` (``export_subparsers``: its sub-commands)."""
    vtk = export_subparsers.add_parser(
        "vtk", help="particles per snapshot (.vtu), walls (.vtp, .stl) and a .pvd time series for ParaView")
    vtk.add_argument("run_dir", metavar="RUN_DIR")
    vtk.add_argument("--out", metavar="DIR", help="output folder (default RUN_DIR/vtk)")
    vtk.add_argument("--contact-tolerance", type=float, default=0.0,
                     help="relative gap still counted as a contact for the cn array (default 0)")
    vtk.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    vtk.set_defaults(handler=command_export_vtk)
