"""MP4 of one dash trial: world 0's recorded qpos replayed through an MjData of its model, seen
by the pelvis-following `track` camera, with race time, speed and stage drawn on each frame.

Headless: set MUJOCO_GL=egl (or osmesa) before MuJoCo creates a context. 640x480, shadows,
reflections and multisampling off (~15-20 ms per frame). Needs an ffmpeg executable: on PATH,
or the one shipped by the `imageio-ffmpeg` package if that is installed.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cassie_dash.checks import check_ranges
from cassie_dash.dash.config import EVENTS, STAGES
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


def _overlay(frame: np.ndarray, lines: list[str], font_size: int) -> np.ndarray:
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


def render_dash(
    model: object,
    qpos: np.ndarray,
    race_time: np.ndarray,
    speed: np.ndarray,
    stage: list[str],
    path: str | Path,
    dt: float,
    cfg: VideoConfig = VideoConfig(),
    progress: bool = False,
) -> int:
    """Write the MP4 atomically; returns the number of frames.

    qpos (T, nq) per policy step; race_time (T,) [s] (shown clamped at 0 before the start and
    frozen after the finish by the caller); speed (T,) [m/s]; stage (T,) names."""
    import mediapy
    import mujoco
    from rich.progress import Progress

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
                    text = [
                        f"time  {race_time[k]:6.2f} s",
                        f"speed {speed[k]:5.2f} m/s",
                        f"x     {qpos[k, 0]:6.1f} m   {stage[k]}",
                    ]
                    vw.add_image(_overlay(renderer.render(), text, cfg.font_size))
                    bar.advance(task)
        finally:
            renderer.close()

    atomic_write(path, write)
    return len(frames)


def race_clock(outcome: Any, time: np.ndarray) -> np.ndarray:
    """Trial 0's race clock at each record time: 0 before the start, frozen at the finish."""
    t0 = float(outcome.times[0, EVENTS.index("accelerate")])
    race = time - t0 if np.isfinite(t0) else np.zeros_like(time)
    fin = float(outcome.finish_time[0])
    return np.clip(race, 0.0, fin if np.isfinite(fin) else None)


def render_outcome(outcome: Any, env: Any, path: Path, progress: bool = True) -> int:
    """Render a dash's recorded world 0 (`record_world=0`) on its own (randomized) model to
    `path`; returns the number of frames."""
    rec = outcome.record
    stage = [STAGES[s] if s < len(STAGES) else "done" for s in rec.stage[:, 0].tolist()]
    return render_dash(
        env.sim.model_of(0), rec.qpos.numpy().astype(np.float64),
        race_clock(outcome, rec.time.numpy()), rec.speed[:, 0].numpy(), stage, path,
        env.policy_dt, progress=progress,
    )  # fmt: skip
