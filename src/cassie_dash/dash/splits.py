"""Split times of a dash, read the way sprints are: when the pelvis passed each 10 m mark, the
cruising speed, and what the start cost.

The start's cost (`start_loss`) is the race time less the time the whole course (start pelvis x
to the finish) would take at the cruising speed: what accelerating from a standstill costs
against a flying start. It splits a race time into the start and the running, which matters
because the two are trained and tuned apart (the dash's ramp and start phase vs the policy's
top speed; docs/RESULTS.md).

Cruising speed: the mean speed over the second half of the course (distance / 2 to the finish),
from the split times. All functions work on the controller's batched record, per mark (no
per-world loop).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

SPLIT_STEP_M = 10.0
"""Distance between split marks [m] (the sprint convention)."""


def split_marks(distance: float, step: float = SPLIT_STEP_M) -> list[float]:
    """Marks step, 2 step, ... below the finish, then the finish itself [m]."""
    if not distance > 0 or not step > 0:
        raise ValueError(f"distance={distance}, step={step}: both must be > 0")
    n = int(distance // step)
    marks = [step * (i + 1) for i in range(n) if step * (i + 1) < distance - 1e-9]
    return marks + [float(distance)]


def crossing_times(
    time: torch.Tensor,
    x: torch.Tensor,
    t0: torch.Tensor,
    marks: list[float],
    t_end: torch.Tensor | None = None,
) -> torch.Tensor:
    """(N, M) race time at which each world's x first reached each mark after its start t0.

    time (T,): record times; x (T, N): pelvis x at those times; t0 (N,): the start signal (NaN:
    never started); t_end (N,): the last record time that counts (a failure; NaN: none).
    Linear interpolation between records, as the finish line's time is; NaN where a mark was
    not reached between the start and the end."""
    started = time[:, None] >= t0[None, :] - 1e-9  # (T, N); NaN t0 compares False
    if t_end is not None:  # a NaN end compares False: nothing cut
        started &= ~(time[:, None] > t_end[None, :] + 1e-9)
    prev_x = torch.cat([x[:1], x[:-1]], 0)
    prev_t = torch.cat([time[:1], time[:-1]], 0)[:, None].expand_as(x)
    out = torch.full((x.shape[1], len(marks)), float("nan"), dtype=x.dtype)
    cols = torch.arange(x.shape[1])
    for j, m in enumerate(marks):
        hit = started & (x >= m)
        reached = hit.any(0)
        k = hit.to(torch.int8).argmax(0)  # first record at or past the mark
        x1, x0 = x[k, cols], prev_x[k, cols]
        t1, tp = time[k], prev_t[k, cols]
        # the previous record is only usable if it was after the start and short of the mark
        frac = ((m - x0) / (x1 - x0).clamp(min=1e-9)).clamp(0.0, 1.0)
        usable = (tp >= t0 - 1e-9) & (x0 < m)
        t = torch.where(usable, t1 - (1.0 - frac) * (t1 - tp), t1)
        out[:, j] = torch.where(reached, t - t0, torch.full_like(t, float("nan")))
    return out


@dataclass
class Splits:
    """Per-trial split times and the race time's two parts."""

    marks: list[float]
    """Split marks [m] (the last is the finish)."""
    times: torch.Tensor
    """(N, M) race time at each mark [s] (NaN: not reached)."""
    cruise_speed: torch.Tensor
    """(N,) mean speed over the second half of the course [m/s]."""
    start_loss: torch.Tensor
    """(N,) race time - course length / cruise speed [s]."""


def dash_splits(
    record, start_time: torch.Tensor, distance: float, end_time: torch.Tensor | None = None
) -> Splits:
    """Splits of every trial from a `DashRecord` (x at each policy step), the start times and
    the failure times (`end_time`, NaN where none: a failed trial's later records are not
    its race)."""
    marks, half = split_marks(distance), distance / 2.0
    both = crossing_times(record.time, record.x, start_time, marks + [half], end_time)
    times, t_half = both[:, :-1], both[:, -1]
    finish = times[:, -1]
    cruise = (distance - half) / (finish - t_half)
    # pelvis x at the start signal: the last record at or before it (the stand holds it still)
    before = record.time[:, None] <= start_time[None, :] + 1e-9
    k0 = (before.to(torch.int64).cumsum(0).argmax(0)).clamp(min=0)
    x0 = record.x[k0, torch.arange(record.x.shape[1])]
    loss = finish - (distance - x0) / cruise
    return Splits(marks, times, cruise, loss)
