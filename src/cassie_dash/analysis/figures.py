"""Output files of the analysis layer: CSV tables, and figures drawn with matplotlib's object API
on the Agg canvas (no pyplot state).

`schedule_figure`: the searched gait schedule (freq on top, ratio below) vs speed.
`mechanics_figure`: running mechanics, hand-tuned | human | optimized, as in the paper's figure.
`gait_figure`: a gait diagram, clock stance vs measured foot contact (`eval run --out`).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cassie_dash.analysis.events import runs
from cassie_dash.gait.schedule import HandTuned, Polynomial
from cassie_dash.io import atomic_write, atomic_write_text


# --- tables ----------------------------------------------------------------------------------
def format_value(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return "nan" if not math.isfinite(v) else f"{float(v):.6g}"
    return str(v.item() if isinstance(v, np.generic) else v)


def write_table(path: str | Path, cols: Mapping[str, Sequence], rows: Sequence[int] | None = None):
    """Write columns (equal length) as CSV atomically, optionally only the given rows."""
    names = list(cols)
    n = len(next(iter(cols.values()))) if cols else 0
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    for i in rows if rows is not None else range(n):
        w.writerow([format_value(cols[c][i]) for c in names])
    atomic_write_text(path, buf.getvalue())


def read_table(path: str | Path, need: Sequence[str]) -> dict[str, np.ndarray]:
    """Read a CSV into float columns (where numeric); ValueError if a needed column is missing
    or not numeric."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    have = list(rows[0]) if rows else []
    missing = [c for c in need if c not in have]
    if not rows or missing:
        raise ValueError(f"table {path}: needs columns {list(need)}, missing {missing or need}")
    out = {}
    for c in have:
        vals = [r[c] for r in rows]
        try:
            out[c] = np.asarray([float(x) for x in vals])
        except (ValueError, TypeError):  # TypeError: a short row's cell is None
            if c in need:
                bad = next(x for x in vals if not _is_number(x))
                raise ValueError(
                    f"table {path}: column {c!r} must be numbers, got {bad!r}"
                ) from None
            out[c] = np.asarray(vals)
    return out


def _is_number(x: Any) -> bool:
    try:
        float(x)
    except (ValueError, TypeError):
        return False
    return True


def save_figure(fig: Figure, path: str | Path, dpi: int = 120) -> None:
    """Render on the Agg canvas and write the PNG atomically."""
    FigureCanvasAgg(fig)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))


def schedule_figure(
    path: str | Path,
    top: Mapping[str, np.ndarray],
    fit: Polynomial,
    speed_range: tuple[float, float],
) -> None:
    """freq (top) and ratio (bottom) vs speed: top-5 points, hand-tuned line, fitted curve."""
    v = np.linspace(min(speed_range[0], 0.0), speed_range[1], 200)
    hand_r, hand_f = (x.numpy() for x in HandTuned()(torch.tensor(v)))
    fit_r, fit_f = (x.numpy() for x in fit(torch.tensor(v)))
    inside = (v >= fit.speed_range[0]) & (v <= fit.speed_range[1])
    fig = Figure(figsize=(6.0, 6.0), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    rows = (
        ("freq", "stride frequency [Hz]", hand_f, fit_f),
        ("ratio", "swing ratio [-]", hand_r, fit_r),
    )
    for ax, (key, label, hand, curve) in zip(axes, rows, strict=True):
        ax.scatter(top["speed"], top[key], s=18, alpha=0.6, color="C0", label="top 5 per speed")
        ax.plot(v, hand, color="k", lw=1.2, ls="--", label="hand-tuned")
        ax.plot(v[inside], curve[inside], color="C3", lw=2.0, label="cubic fit")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[1].set_xlabel("speed [m/s]")
    fig.suptitle("Optimized gait schedule")
    save_figure(fig, path)


ROWS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("stride length [m] / frequency [Hz]",
     (("stride_length", "stride length"), ("stride_frequency", "stride frequency"))),
    ("time [s]",
     (("swing_time", "swing"), ("contact_time", "contact"), ("aerial_x2", "aerial x 2"))),
    ("GRF_eff [BW] / impulse [BW s]",
     (("grf_eff", "GRF_eff"), ("effective_impulse", "effective impulse"))),
)  # fmt: skip
"""Figure rows: y label and the (column, legend) pairs plotted in each."""


def mechanics_figure(
    path: str | Path,
    panels: Sequence[tuple[str, Mapping[str, np.ndarray], Mapping[str, np.ndarray] | None]],
    human_points: Sequence[Mapping[str, float]] = (),
) -> None:
    """Three columns (e.g. hand-tuned, human, optimized) x three rows of mechanics vs speed.

    `panels`: (title, main curves, dashed overlay or None) per column; curves are column dicts
    with "speed" and the ROWS keys. `human_points`: labelled single measurements (speed, and any
    of contact_time, aerial_x2, grf_eff, label) drawn as markers in the column titled "human".
    """
    fig = Figure(figsize=(12.0, 9.0), layout="constrained")
    axes = fig.subplots(len(ROWS), len(panels), squeeze=False)
    for j, (title, main, overlay) in enumerate(panels):
        axes[0, j].set_title(title if overlay is None else f"{title}\n(dashed: fitted schedule)")
        for i, (ylabel, series) in enumerate(ROWS):
            ax = axes[i, j]
            for n, (key, name) in enumerate(series):
                for data, ls, suffix in ((main, "-", ""), (overlay, "--", " (fitted)")):
                    if data is None or key not in data:
                        continue
                    ax.plot(data["speed"], data[key], ls, marker="o", ms=3, color=f"C{n}",
                            label=name + suffix)  # fmt: skip
                if title == "human":
                    for p in human_points:
                        if key in p:
                            lab = p.get("label") if n == 0 else None
                            ax.plot(
                                p["speed"], p[key], "*", ms=9, color=f"C{n}", mec="k", label=lab
                            )
            ax.grid(alpha=0.3)
            if main is not None and len(main.get("speed", ())):
                lo, hi = float(np.min(main["speed"])), float(np.max(main["speed"]))
                pad = 0.05 * max(hi - lo, 1.0)
                ax.set_xlim(lo - pad, hi + pad)
            if j == 0:
                ax.set_ylabel(ylabel)
            if i == len(ROWS) - 1:
                ax.set_xlabel("speed [m/s]")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7, loc="best")
    for i in range(len(ROWS)):  # shared y-limits per row
        lims = [ax.get_ylim() for ax in axes[i]]
        lo, hi = min(a for a, _ in lims), max(b for _, b in lims)
        for ax in axes[i]:
            ax.set_ylim(lo, hi)
    save_figure(fig, path)


def _runs(mask: np.ndarray, t0: float, dt: float) -> list[tuple[float, float]]:
    """(start, width) in seconds of each run of True in a 1-D mask sampled every dt from t0."""
    starts, ends = runs(mask)
    return [(t0 + a * dt, (b - a) * dt) for a, b in zip(starts, ends, strict=True)]


def gait_figure(
    path: str | Path,
    t0: float,
    dt: float,
    stance: np.ndarray,
    contact: np.ndarray,
    titles: Sequence[str],
) -> None:
    """Gait diagram, one panel per world: for each foot the clock's stance windows (shaded) and
    the steps the foot was loaded (dark bars), so whether a policy steps on its clock shows at a
    glance. stance, contact: (T, K, 2) bool [left, right], sampled every dt from t0 [s]."""
    k = stance.shape[1]
    fig = Figure(figsize=(9.0, 1.2 + 1.1 * k), layout="constrained")
    axes = fig.subplots(k, 1, squeeze=False, sharex=True)[:, 0]
    for j, ax in enumerate(axes):
        for foot, y in ((0, 1.0), (1, 0.0)):
            lab = j == 0 and foot == 0
            ax.broken_barh(_runs(stance[:, j, foot], t0, dt), (y - 0.4, 0.8), color="0.85",
                           label="clock stance" if lab else None)  # fmt: skip
            ax.broken_barh(_runs(contact[:, j, foot], t0, dt), (y - 0.2, 0.4), color="k",
                           label="foot loaded" if lab else None)  # fmt: skip
        ax.set_yticks([1.0, 0.0], ["left", "right"])
        ax.set_ylim(-0.6, 1.6)
        ax.set_title(titles[j], fontsize=9, loc="left")
    axes[-1].set_xlim(t0, t0 + stance.shape[0] * dt)
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(fontsize=7, loc="upper right", ncols=2)
    save_figure(fig, path)
