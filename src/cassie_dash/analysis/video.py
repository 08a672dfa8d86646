"""MP4 of a recorded world: its qpos per policy step replayed through an MjData of its model,
seen by the pelvis-following `track` camera, with text lines drawn on each frame.

The dash (`dash/video.py`) and `eval run --video` both render through this. Headless: set
MUJOCO_GL=egl (or osmesa) before MuJoCo creates a context. 640x480, shadows, reflections and
multisampling off (~15-20 ms per frame). Needs an ffmpeg executable: on PATH, or the one
shipped by the `imageio-ffmpeg` package if that is installed.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cassie_dash.checks import check_ranges
from cassie_dash.io import atomic_write


@dataclass(frozen=True)
class VideoConfig:
    """Rendering options."""

    width: int = 640
    """Frame width [px]."""
    height: int = 480
    """Frame height [px]."""
    every: int = 2
    """Render every `every`-th policy step (40 Hz / 2 = 20 fps)."""
    camera: str = "track"
    """Model camera to render from."""
    font_size: int = 20
    """Overlay text size [px]."""

    def __post_init__(self) -> None:
        check_ranges(
            "VideoConfig",
            {
                "width": (self.width, 16, 4096),
                "height": (self.height, 16, 4096),
                "every": (self.every, 1, 1000),
                "font_size": (self.font_size, 6, 200),
            },
        )


def ensure_ffmpeg() -> str:
    """Path of an ffmpeg executable for mediapy; a clear error if there is none."""
    import mediapy

    found = shutil.which("ffmpeg")
    if found is None:
        try:
            import imageio_ffmpeg  # type: ignore[import-not-found]

            found = imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            found = None
    if found is None:
        raise RuntimeError(
            "--video needs ffmpeg: none on PATH and imageio-ffmpeg is not installed "
            "(apt-get install ffmpeg, or pip install imageio-ffmpeg)"
        )
    mediapy.set_ffmpeg(found)
    return found


def check_video() -> None:
    """ValueError unless a video can be rendered here: a GL backend (or display) and ffmpeg."""
    if not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY"):
        raise ValueError("--video without a display needs MUJOCO_GL=egl (or osmesa) set")
    try:
        ensure_ffmpeg()
    except RuntimeError as err:
        raise ValueError(str(err)) from err


def overlay(frame: np.ndarray, lines: list[str], font_size: int) -> np.ndarray:
    """Draw text lines in a dark box at the top-left corner."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img, "RGBA")
    font = ImageFont.load_default(size=font_size)
    pad, gap = 8, 4
    sizes = [draw.textbbox((0, 0), s, font=font) for s in lines]
    w = max(b[2] for b in sizes) + 2 * pad
    h = sum(b[3] for b in sizes) + gap * (len(lines) - 1) + 2 * pad
    draw.rectangle((0, 0, w, h), fill=(0, 0, 0, 150))
    y = pad
    for s, b in zip(lines, sizes, strict=True):
        draw.text((pad, y), s, fill=(255, 255, 255, 255), font=font)
        y += b[3] + gap
    return np.asarray(img)


def render(
    model: object,
    qpos: np.ndarray,
    text: Callable[[int], list[str]],
    path: str | Path,
    dt: float,
    cfg: VideoConfig | None = None,
    progress: bool = False,
) -> int:
    """Write the MP4 of qpos (T, nq), one row per policy step of `dt` seconds, atomically;
    `text(k)` gives frame k's overlay lines. Returns the number of frames."""
    import mediapy
    import mujoco
    from rich.progress import Progress

    cfg = cfg or VideoConfig()
    ensure_ffmpeg()
    model.vis.quality.offsamples = 0
    data = mujoco.MjData(model)
    frames = range(0, int(qpos.shape[0]), cfg.every)
    fps = 1.0 / (dt * cfg.every)

    def write(tmp: str) -> None:
        renderer = mujoco.Renderer(model, cfg.height, cfg.width)
        try:
            with (
                mediapy.VideoWriter(
                    tmp, (cfg.height, cfg.width), fps=fps, ffmpeg_args=["-f", "mp4"]
                ) as vw,
                Progress(disable=not progress, transient=True) as bar,
            ):
                task = bar.add_task("video", total=len(frames))
                for k in frames:
                    data.qpos[:] = qpos[k]
                    mujoco.mj_forward(model, data)
                    renderer.update_scene(data, camera=cfg.camera)
                    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
                    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
                    vw.add_image(overlay(renderer.render(), text(k), cfg.font_size))
                    bar.advance(task)
        finally:
            renderer.close()

    atomic_write(path, write)
    return len(frames)
