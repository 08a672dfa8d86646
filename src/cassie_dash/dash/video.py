"""MP4 of one dash trial: world 0's recorded qpos with race time, speed, x and stage drawn on
each frame (rendered by `analysis.video`; headless with MUJOCO_GL=egl)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cassie_dash.analysis.video import VideoConfig, render
from cassie_dash.dash.config import EVENTS, STAGES


def render_dash(
    model: object,
    qpos: np.ndarray,
    race_time: np.ndarray,
    speed: np.ndarray,
    stage: list[str],
    path: str | Path,
    dt: float,
    cfg: VideoConfig | None = None,
    progress: bool = False,
) -> int:
    """Write the MP4 atomically; returns the number of frames.

    qpos (T, nq) per policy step; race_time (T,) [s] (shown clamped at 0 before the start and
    frozen after the finish by the caller); speed (T,) [m/s]; stage (T,) names."""

    def text(k: int) -> list[str]:
        return [
            f"time  {race_time[k]:6.2f} s",
            f"speed {speed[k]:5.2f} m/s",
            f"x     {qpos[k, 0]:6.1f} m   {stage[k]}",
        ]

    return render(model, qpos, text, path, dt, cfg, progress)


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
