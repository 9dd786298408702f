"""Frames and videos of a run folder: one PNG per snapshot and, on request, an H.264 MP4.

Frames are rendered one snapshot at a time and streamed to the encoder (imageio with the
ffmpeg that imageio-ffmpeg ships), so memory does not grow with the length of the run.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .camera import DEFAULT_IMAGE_SIZE
from .scene import RunScene

#: Frames per second of the MP4 when none is given: snapshots every 0.1 s play in real time.
DEFAULT_FPS = 10.0
#: zlib level of the PNGs (1 fastest … 9 smallest); 3 is ~3× faster than 9 for ~15 % more bytes.
PNG_COMPRESS_LEVEL = 3
#: H.264 constant rate factor (0 lossless … 51 worst; 23 is x264's default, 18 near-transparent).
H264_CRF = 20


@dataclass
class RenderResult:
    frames_dir: Path | None
    video_path: Path | None
    n_frames: int
    seconds_per_frame: list = field(default_factory=list)


def value_range_for(run: RunScene, color_by: str, particle_bounds, speed_max: float):
    """The colour bar of a whole run, so that every frame of a video agrees."""
    if color_by == "speed":
        return (0.0, speed_max if speed_max > 0.0 else 1.0)
    if color_by == "height" and particle_bounds is not None:
        return (float(particle_bounds[0][2]), float(particle_bounds[1][2]))
    if color_by == "diameter":
        return run.types.diameter_range()
    return None


def _even(image: np.ndarray) -> np.ndarray:
    """Pad to even width and height by repeating the last row/column (H.264 in yuv420p needs
    even sizes)."""
    height, width = image.shape[:2]
    if height % 2 == 0 and width % 2 == 0:
        return image
    return np.pad(image, ((0, height % 2), (0, width % 2), (0, 0)), mode="edge")


def render_run(run_dir, view: str = "iso", color_by: str = "type", size=DEFAULT_IMAGE_SIZE, out_dir=None,
               video: bool = False, fps: float = DEFAULT_FPS, write_png: bool = True,
               progress=sys.stderr) -> RenderResult:
    """Render every complete snapshot of ``run_dir`` in ``view``.

    PNGs go to ``<out_dir>/<view>/<snapshot>.png`` and the MP4 to ``<out_dir>/<view>.mp4``;
    ``out_dir`` defaults to ``RUN_DIR/frames``. ``progress`` (a text stream, or None) gets one
    line per frame."""
    from PIL import Image

    from .frames import FrameRenderer  # Taichi starts to matter only here

    run = RunScene.open(run_dir)
    names = run.snapshot_names or (["final"] if run.has_final() else [])
    if not names:
        raise ValueError(f"{run_dir}: run.h5 holds no complete snapshot to render")
    particle_bounds, speed_max = run.survey()
    renderer = FrameRenderer(run.walls, view=view, size=size, types=run.types, color_by=color_by,
                             particle_bounds=particle_bounds,
                             value_range=value_range_for(run, color_by, particle_bounds, speed_max),
                             title=run.case_name, periodic=run.periodic)
    out_dir = Path(out_dir) if out_dir is not None else Path(run_dir) / "frames"
    frames_dir = out_dir / view if write_png else None
    if frames_dir is not None:
        frames_dir.mkdir(parents=True, exist_ok=True)
    video_path = out_dir / f"{view}.mp4" if video else None
    writer = None
    if video_path is not None:
        import imageio.v2 as imageio

        out_dir.mkdir(parents=True, exist_ok=True)
        writer = imageio.get_writer(video_path, format="FFMPEG", mode="I", fps=float(fps), codec="libx264",
                                    pixelformat="yuv420p", macro_block_size=1,
                                    ffmpeg_params=["-crf", str(H264_CRF)], ffmpeg_log_level="error")
    result = RenderResult(frames_dir, video_path, 0)
    started = time.perf_counter()
    try:
        for number, name in enumerate(names, start=1):
            tic = time.perf_counter()
            frame = run.read(name)
            image = renderer.render(frame)
            if frames_dir is not None:
                Image.fromarray(image).save(frames_dir / f"{name}.png", compress_level=PNG_COMPRESS_LEVEL)
            if writer is not None:
                writer.append_data(_even(image))
            result.n_frames += 1
            result.seconds_per_frame.append(time.perf_counter() - tic)
            if progress is not None:
                elapsed = time.perf_counter() - started
                left = elapsed / number * (len(names) - number)
                print(f"render {view}: frame {number}/{len(names)} (t = {frame.time:.3f} s, "
                      f"{frame.count} particles), {elapsed:.1f} s, ~{left:.0f} s left",
                      file=progress, flush=True)
    finally:
        if writer is not None:
            writer.close()
    return result
