"""Episode bookkeeping and metric sinks (TensorBoard + an append-only ``metrics.csv``)."""

from __future__ import annotations

import csv
import math
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from cassie_dash.io import atomic_write_text

FALL_RATE_KEY = "/metrics/fall_rate"
SPEED_ERROR_KEY = "/metrics/speed_error"
EXTRA_KEYS = {  # env log keys copied into metrics.csv when the task reports them (new ones last:
    # a resume rewrites an older file under today's header, `truncate_csv`)
    "forward_speed": "/metrics/forward_speed",
    "speed_max": "/metrics/speed_max",
    "episode_speed_error": "/metrics/episode_speed_error",
    "curriculum_score": "/metrics/curriculum_score",  # what promotes speed_max (RunTask)
    "episode_settled_speed_error": "/metrics/episode_settled_speed_error",
    "diverged": "/metrics/diverged",  # worlds flagged per step, mean over the iteration
    "clock_agreement": "/metrics/clock_agreement",  # feet loaded as the clock says (RunTask)
    # of the episodes promotion judges (top band, settled): the fraction that fell, and the
    # settled speed error of those that ran the whole episode
    "curriculum_top_fell": "/metrics/curriculum_top_fell",
    "curriculum_top_error": "/metrics/curriculum_top_error",
}

CSV_COLUMNS = (
    "iteration",
    "samples",
    "wall_s",
    "mean_reward",
    "mean_episode_length",
    "fall_rate",
    "speed_error",
    "loss_value",
    "loss_surrogate",
    "loss_entropy",
    "loss_mirror",
    "learning_rate",
    "action_std",
    "samples_per_s",
    "collect_s",
    "env_s",
    "update_s",
    *EXTRA_KEYS,
)


def _sum_count(value: Any) -> tuple[float, int]:
    """A log value's finite sum and how many values it holds: a 0-d tensor or a number counts
    once, a vector once per element (per-episode values: each ended episode weighs the same,
    however many end on one step)."""
    if isinstance(value, torch.Tensor):
        v = value.detach().float().reshape(-1)
        v = v[torch.isfinite(v)]
        return float(v.sum()), int(v.numel())
    v = float(value)
    return (v, 1) if math.isfinite(v) else (0.0, 0)


class EpisodeStats:
    """Running episode returns/lengths and per-iteration means of ``extras["log"]``."""

    def __init__(self, num_envs: int, device: str | torch.device, window: int = 100) -> None:
        """Track ``num_envs`` worlds; means are over the last ``window`` finished episodes."""
        self.returns: deque[float] = deque(maxlen=window)
        self.lengths: deque[float] = deque(maxlen=window)
        self._ret = torch.zeros(num_envs, device=device)
        self._len = torch.zeros(num_envs, device=device)
        self._log_sum: dict[str, float] = {}
        self._log_n: dict[str, int] = {}

    def step(self, rewards: torch.Tensor, dones: torch.Tensor, extras: Mapping[str, Any]) -> None:
        """Account one env step."""
        self._ret += rewards.view(-1).float()
        self._len += 1
        done = dones.view(-1) > 0
        if done.any():
            self.returns.extend(self._ret[done].tolist())
            self.lengths.extend(self._len[done].tolist())
            self._ret[done] = 0.0
            self._len[done] = 0.0
        for key, value in (extras.get("log") or {}).items():
            v, n = _sum_count(value)
            if n:
                self._log_sum[key] = self._log_sum.get(key, 0.0) + v
                self._log_n[key] = self._log_n.get(key, 0) + n

    def pop_log(self) -> dict[str, float]:
        """Means of the env log since the last call: a per-step value (0-d) weighs once a step,
        a vector once an element (the tasks log per-episode values as vectors of the episodes
        that ended, so a step on which many time out together does not weigh as one)."""
        out = {k: self._log_sum[k] / self._log_n[k] for k in self._log_sum}
        self._log_sum.clear()
        self._log_n.clear()
        return out

    @property
    def mean_return(self) -> float:
        """Mean return of recent finished episodes (NaN before the first one)."""
        return sum(self.returns) / len(self.returns) if self.returns else math.nan

    @property
    def mean_length(self) -> float:
        """Mean length of recent finished episodes (NaN before the first one)."""
        return sum(self.lengths) / len(self.lengths) if self.lengths else math.nan

    def state_dict(self) -> dict[str, list[float]]:
        """Finished-episode windows (in-flight episodes are not kept)."""
        return {"returns": list(self.returns), "lengths": list(self.lengths)}

    def load_state_dict(self, state: Mapping[str, list[float]]) -> None:
        """Restore the finished-episode windows."""
        self.returns.clear()
        self.lengths.clear()
        self.returns.extend(float(x) for x in state.get("returns", []))
        self.lengths.extend(float(x) for x in state.get("lengths", []))


def tb_tag(key: str) -> str:
    """TensorBoard tag of an env log key: "/reward/speed" -> "reward/speed"."""
    key = key.lstrip("/")
    return key if "/" in key else f"Episode/{key}"


class MetricsLogger:
    """Append rows to ``metrics.csv`` (flushed per row) and scalars to TensorBoard."""

    def __init__(self, out_dir: str | Path, start_iteration: int = 0, tensorboard: bool = True):
        """Open sinks in ``out_dir``; rows/events after ``start_iteration`` are dropped (resume)."""
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.csv_path = self.out_dir / "metrics.csv"
        truncate_csv(self.csv_path, start_iteration)
        new = not self.csv_path.exists() or self.csv_path.stat().st_size == 0
        self._file = open(self.csv_path, "a", newline="", encoding="utf-8")  # noqa: SIM115
        self._csv = csv.DictWriter(self._file, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        if new:
            self._csv.writeheader()
            self._file.flush()
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(
                log_dir=str(self.out_dir / "tb"),
                purge_step=start_iteration + 1,
                flush_secs=30,
            )

    def write_row(self, row: Mapping[str, Any]) -> None:
        """Append one iteration to the CSV and flush."""
        self._csv.writerow({k: _fmt(row.get(k)) for k in CSV_COLUMNS})
        self._file.flush()

    def write_scalars(self, step: int, scalars: Mapping[str, float]) -> None:
        """Write finite scalars to TensorBoard at ``step``."""
        if self.tb is None:
            return
        for tag, value in scalars.items():
            if value is not None and math.isfinite(value):
                self.tb.add_scalar(tag, value, step)

    def close(self) -> None:
        """Flush and close both sinks."""
        if not self._file.closed:
            self._file.close()
        if self.tb is not None:
            self.tb.flush()
            self.tb.close()
            self.tb = None


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def truncate_csv(path: Path, last_iteration: int) -> None:
    """Keep the rows with ``iteration <= last_iteration`` (drop what a crashed run wrote later)."""
    if not path.exists():
        return
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    kept = [r for r in rows if r.get("iteration") and int(r["iteration"]) <= last_iteration]
    if len(kept) == len(rows) and rows and set(rows[0]) == set(CSV_COLUMNS):
        return
    lines = [",".join(CSV_COLUMNS)]
    lines += [",".join(_csv_cell(r.get(c, "")) for c in CSV_COLUMNS) for r in kept]
    atomic_write_text(path, "\n".join(lines) + "\n")


def _csv_cell(value: str | None) -> str:
    value = value or ""
    return f'"{value}"' if "," in value else value
