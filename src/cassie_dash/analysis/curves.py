"""Learning curves of training runs side by side (`cassie-dash curves`).

A run's `metrics.csv` (one row per PPO iteration, `learn/metrics.py`) is binned along samples,
iterations or wall-clock hours, and each bin's mean is drawn: one panel per column, one line
per run, so that recipes and seeds compare at matched sample counts (per-iteration rows are
noisy, and runs differ in samples per iteration). `curve_table` gives the same means at chosen
marks, for the text of a report. Empty cells (a metric a run did not log then) are skipped.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cassie_dash.analysis.figures import save_figure

DEFAULT_COLUMNS = (
    "mean_episode_length",
    "fall_rate",
    "episode_settled_speed_error",
    "speed_max",
    "clock_agreement",
    "action_std",
)
"""What `cassie-dash curves` draws unless told: how long episodes last, falls per step, the
speed error once a command has settled, the curriculum's top speed, whether the feet follow
the clock, and the exploration noise."""

X_AXES = {
    "samples": ("samples", 1e-6, "samples [M]"),
    "iteration": ("iteration", 1.0, "PPO iteration"),
    "hours": ("wall_s", 1.0 / 3600.0, "training wall-clock [h]"),
}
"""x axis name -> (metrics.csv column, scale to the shown unit, axis label)."""


@dataclass(frozen=True)
class Curve:
    """One run's metrics.csv as float columns (NaN where a cell is empty)."""

    name: str
    """Label of the run in the figure and the table."""
    path: str
    """The metrics.csv it was read from."""
    cols: dict[str, np.ndarray]
    """Column name -> values, one per logged iteration."""


def _cell(value: str) -> float:
    try:
        return float(value) if value else math.nan
    except ValueError:
        return math.nan


def load_curve(path: str | Path, name: str | None = None) -> Curve:
    """Read a run's metrics.csv (or the run folder that holds one); `name` defaults to the
    folder's name. ValueError for a missing, empty or foreign file."""
    p = Path(path)
    if p.is_dir():
        p = p / "metrics.csv"
    if not p.is_file():
        raise ValueError(f"{path}: no metrics.csv there (give a run folder or its metrics.csv)")
    with open(p, newline="") as fh:
        rows = list(csv.DictReader(fh))
    have = list(rows[0]) if rows else []
    if not rows or "iteration" not in have or "samples" not in have:
        raise ValueError(f"{p}: not a training metrics.csv with rows (needs iteration, samples)")
    cols = {c: np.asarray([_cell(r[c]) for r in rows]) for c in have}
    label = name or (p.parent.name if p.name == "metrics.csv" else p.stem)
    return Curve(label, str(p), cols)


def check_columns(curves: Sequence[Curve], columns: Sequence[str], x: str) -> None:
    """ValueError naming an x axis outside `X_AXES` or a column no run has."""
    if x not in X_AXES:
        raise ValueError(f"x={x!r}: allowed {sorted(X_AXES)}")
    known = set().union(*(c.cols for c in curves)) if curves else set()
    unknown = [c for c in columns if c not in known]
    if unknown:
        raise ValueError(f"columns {unknown}: in none of the runs; they have {sorted(known)}")


def binned(x: np.ndarray, y: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Means of the finite `y` in bins [k w, (k + 1) w) of `x`: (bin centres, means), bins
    without a finite value left out."""
    if not width > 0:
        raise ValueError(f"bin width={width}: must be > 0")
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        return np.empty(0), np.empty(0)
    k = np.floor(x[ok] / width).astype(np.int64)
    keys, inverse = np.unique(k, return_inverse=True)
    means = np.bincount(inverse, weights=y[ok]) / np.bincount(inverse)
    return (keys + 0.5) * width, means


def _x(curve: Curve, x: str) -> np.ndarray:
    col, scale, _ = X_AXES[x]
    return curve.cols.get(col, np.full(len(curve.cols["iteration"]), math.nan)) * scale


def auto_width(
    curves: Sequence[Curve], x: str, x_max: float | None = None, bins: int = 100
) -> float:
    """A bin width that splits the longest run (up to `x_max`) into about `bins` bins."""
    span = max(
        (float(np.nanmax(_x(c, x))) for c in curves if np.isfinite(_x(c, x)).any()), default=1.0
    )
    span = min(span, x_max) if x_max is not None else span
    return span / bins if span > 0 else 1.0


def curves_figure(
    path: str | Path,
    curves: Sequence[Curve],
    columns: Sequence[str] = DEFAULT_COLUMNS,
    x: str = "samples",
    width: float | None = None,
    x_max: float | None = None,
) -> None:
    """One panel per column (two panels a row), each run's binned mean a line in one colour
    across the panels; the x axis up to `x_max` (default: the longest run); PNG at `path`."""
    check_columns(curves, columns, x)
    width = width or auto_width(curves, x, x_max)
    colors = [f"C{i % 10}" for i in range(len(curves))]
    ncol = 2 if len(columns) > 1 else 1
    nrow = math.ceil(len(columns) / ncol)
    fig = Figure(figsize=(5.2 * ncol, 2.6 * nrow + 0.4), layout="constrained")
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    for ax, col in zip(axes, columns, strict=False):
        for c, color in zip(curves, colors, strict=True):
            xv = _x(c, x)
            xs, ys = binned(xv, c.cols.get(col, np.full_like(xv, math.nan)), width)
            keep = xs <= x_max if x_max is not None else slice(None)
            one = np.size(xs[keep]) == 1  # a run within one bin: a dot, not an empty line
            ax.plot(
                xs[keep], ys[keep], lw=1.2, color=color, label=c.name, marker="o" if one else ""
            )
        ax.set_xlim(0.0, x_max)  # every panel on the same axis, also where a run logs late
        ax.set_title(col, fontsize=10)
        ax.set_xlabel(X_AXES[x][2])
        ax.grid(alpha=0.3)
    for ax in axes[len(columns) :]:
        ax.set_visible(False)
    axes[0].legend(fontsize=8)
    unit = X_AXES[x][2].split("[")[-1].rstrip("]") if "[" in X_AXES[x][2] else ""
    fig.suptitle(f"learning curves (means per {width:.3g} {unit or x})".replace("  ", " "))
    save_figure(fig, path)


def curve_table(
    curves: Sequence[Curve],
    columns: Sequence[str],
    marks: Sequence[float],
    x: str = "samples",
    width: float | None = None,
    x_max: float | None = None,
) -> list[dict[str, object]]:
    """Per mark and run: the mean of each column over the rows within width / 2 of the mark
    (x in the axis' shown unit); NaN where a run has no such row."""
    check_columns(curves, columns, x)
    width = width or auto_width(curves, x, x_max)
    rows: list[dict[str, object]] = []
    for m in marks:
        for c in curves:
            near = np.abs(_x(c, x) - m) <= width / 2
            row: dict[str, object] = {x: m, "run": c.name}
            for col in columns:
                v = c.cols.get(col, np.full(near.shape, math.nan))[near]
                v = v[np.isfinite(v)]
                row[col] = float(v.mean()) if v.size else math.nan
            rows.append(row)
    return rows
