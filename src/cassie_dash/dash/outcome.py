"""What a batch of dashes leaves behind: per-step records and per-world results (the rows of
trials.csv)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from cassie_dash.dash.config import EVENTS, REASONS, STAGES, STOP_STRATEGIES


@dataclass
class DashRecord:
    """Per-step records after each policy step (time = (k + 1) dt since the controller start)."""

    time: torch.Tensor  # (T,)
    x: torch.Tensor  # (T, N) pelvis x [m]
    speed: torch.Tensor  # (T, N) pelvis forward speed [m/s]
    cmd: torch.Tensor  # (T, N) speed command applied in the step [m/s]
    stage: torch.Tensor  # (T, N) stage code during the step (DONE after the end)
    mode: torch.Tensor  # (T, N) active policy: RUN 0, STAND 1
    qpos: torch.Tensor | None  # (T, nq) of the recorded world, for rendering


@dataclass
class DashOutcome:
    """Per-world results."""

    success: torch.Tensor  # (N,) bool
    finish_time: torch.Tensor  # (N,) race time at the finish line [s], NaN if not reached
    times: torch.Tensor  # (N, len(EVENTS)) controller time of each event [s], NaN if not reached
    fell_stage: torch.Tensor  # (N,) stage code where it fell, -1 if it did not
    fall: torch.Tensor  # (N, 2) controller time [s] and pelvis x [m] of the fall, NaN if none
    reason: torch.Tensor  # (N,) failure reason code (REASONS), 0 on success
    strategy: torch.Tensor  # (N,) stop strategy code
    speed: torch.Tensor  # (N,) target speed command [m/s]
    distance: float
    record: DashRecord | None = None
    failed_at: torch.Tensor | None = None  # (N,) controller time of the failure [s], NaN if none

    @property
    def avg_speed(self) -> torch.Tensor:
        """(N,) distance / race time [m/s] (NaN if the line was not reached)."""
        return self.distance / self.finish_time

    def rows(self) -> list[dict[str, Any]]:
        """One dict per trial (the trials.csv columns)."""
        out = []
        for i in range(int(self.success.numel())):
            row: dict[str, Any] = {
                "trial": i,
                "time_s": float(self.finish_time[i]),
                "avg_speed": float(self.avg_speed[i]),
                "success": bool(self.success[i]),
                "speed": float(self.speed[i]),
                "stop": STOP_STRATEGIES[int(self.strategy[i])],
            }
            row |= {f"t_{e}": float(self.times[i, j]) for j, e in enumerate(EVENTS)}
            fs = int(self.fell_stage[i])
            row["fell_stage"] = STAGES[fs] if fs >= 0 else ""
            row["t_fall"], row["x_fall"] = (float(v) for v in self.fall[i])
            row["fail_reason"] = REASONS[int(self.reason[i])]
            out.append(row)
        return out
