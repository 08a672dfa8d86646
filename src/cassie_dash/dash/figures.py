"""Figures of the dash layer: matplotlib's object API on the Agg canvas (no pyplot state),
written atomically as PNG by `analysis.figures.save_figure`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cassie_dash.analysis.figures import save_figure


def _binned(x: np.ndarray, y: np.ndarray, bins: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Median of y in equal bins of x in [0, 1)."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    k = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
    med = np.array([np.median(y[k == b]) if np.any(k == b) else np.nan for b in range(bins)])
    return 0.5 * (edges[1:] + edges[:-1]), med


def plot_phase_grf(
    phase: np.ndarray, grf: np.ndarray, crossings: tuple[float, float], path: str | Path
) -> None:
    """Vertical GRF of both feet vs the left-foot phase, with the crossing phases.

    phase (M,), grf (M, 2) over valid steps; crossings = (left-loading = start, right-loading)."""
    fig = Figure(figsize=(7, 4), layout="tight")
    ax = fig.subplots()
    for f, (name, col) in enumerate((("left", "tab:blue"), ("right", "tab:orange"))):
        ax.scatter(phase, grf[:, f], s=2, alpha=0.15, color=col)
        c, m = _binned(phase, grf[:, f])
        ax.plot(c, m, color=col, lw=2, label=f"{name} foot (median)")
    labels = ("start phase (left loading)", "right loading")
    for x, lab, ls in zip(crossings, labels, ("-", "--"), strict=True):
        if np.isfinite(x):
            ax.axvline(x, color="k", ls=ls, lw=1.2, label=f"{lab}: {x:.3f}")
    ax.set_xlabel("phase (left foot) [cycles]")
    ax.set_ylabel("vertical GRF [N]")
    ax.set_xlim(0, 1)
    ax.set_title("Stepping in place: GRF crossings")
    ax.legend(fontsize=8, loc="upper right")
    save_figure(fig, path)


def plot_phase_height(
    foot_phase: np.ndarray, z: np.ndarray, apex: tuple[float, float], path: str | Path
) -> None:
    """Foot height vs each foot's own phase, with the apex phases. foot_phase, z: (M, 2)."""
    fig = Figure(figsize=(7, 4), layout="tight")
    ax = fig.subplots()
    for f, (name, col) in enumerate((("left", "tab:blue"), ("right", "tab:orange"))):
        ax.scatter(foot_phase[:, f], z[:, f], s=2, alpha=0.15, color=col)
        c, m = _binned(foot_phase[:, f], z[:, f])
        ax.plot(c, m, color=col, lw=2, label=f"{name} foot (median)")
        ax.axvline(apex[f], color=col, ls="--", lw=1.2, label=f"{name} apex: {apex[f]:.3f}")
    ax.set_xlabel("phase (own foot) [cycles]")
    ax.set_ylabel("foot height [m]")
    ax.set_xlim(0, 1)
    ax.set_title("Stepping in place: swing apex")
    ax.legend(fontsize=8, loc="upper left")
    save_figure(fig, path)


def plot_speed(
    time: np.ndarray,
    speed: np.ndarray,
    cmd: np.ndarray,
    switches: list[tuple[float, str]],
    finish: float,
    path: str | Path,
    others: np.ndarray | None = None,
) -> None:
    """Forward speed vs race time (0 = start signal) of one trial.

    time (T,) the end of each policy step, speed (T,) at it, cmd (T,) the command applied
    during the step (drawn over the step it held, hence steps-pre); switches = [(time, label)]
    of policy switches (dots); finish = race time at the finish line (vertical line; NaN =
    none); others (T, M) faint."""
    fig = Figure(figsize=(9, 4), layout="tight")
    ax = fig.subplots()
    if others is not None and others.size:
        ax.plot(time, others, color="0.75", lw=0.6)
    ax.plot(
        time, cmd, color="tab:gray", ls="--", lw=1.2, label="speed command", drawstyle="steps-pre"
    )
    ax.plot(time, speed, color="tab:blue", lw=1.2, label="pelvis forward speed")
    for t, label in switches:
        if np.isfinite(t):
            v = float(np.interp(t, time, speed))
            ax.plot([t], [v], "o", ms=7, color="tab:red", zorder=5)
            ax.annotate(label, (t, v), textcoords="offset points", xytext=(4, 8), fontsize=8)
    if np.isfinite(finish):
        ax.axvline(finish, color="k", lw=1.2, label=f"finish line: {finish:.2f} s")
    ax.set_xlabel("race time [s] (0 = start signal)")
    ax.set_ylabel("forward speed [m/s]")
    ax.set_title("100 m dash")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    save_figure(fig, path)


PAPER_SIM_DASH = ((4.0, 24.53), (4.0, 24.38), (4.0, 24.43), (5.0, 22.0))
"""(speed command [m/s], race time [s]) of the paper's simulated dashes (Crowley et al.,
ICRA 2023): three at 4 m/s; at 5 m/s it reports about 22 s."""


def plot_speed_study(rows: list[dict], path: str | Path, distance: float = 100.0) -> None:
    """Race time vs speed command (`studies.speed_study` rows): the mean race time, the course
    at the cruising speed alone (race time less the start's cost), `distance` at the command,
    and (for 100 m) the paper's simulated dashes."""
    v = np.array([r["speed"] for r in rows], dtype=float)
    nan = float("nan")
    t = np.array([nan if r["finish_time_s"] is None else r["finish_time_s"] for r in rows])
    loss = np.array([nan if r["start_loss_s"] is None else r["start_loss_s"] for r in rows])
    fig = Figure(figsize=(7, 4.5), layout="tight")
    ax = fig.subplots()
    vv = np.linspace(v.min(), v.max(), 50)
    ax.plot(vv, distance / vv, color="0.6", ls=":", label=f"{distance:g} m at the command")
    ax.plot(v, t - loss, "s--", color="tab:green", ms=4, label="course at the cruising speed")
    ax.plot(v, t, "o-", color="tab:blue", label="race time (mean of the trials)")
    if distance == 100.0:
        pv, pt = zip(*PAPER_SIM_DASH, strict=True)
        ax.plot(pv, pt, "x", color="tab:red", ms=8, mew=2, label="paper, simulated")
    for r, x, y in zip(rows, v, t, strict=True):
        ax.annotate(f"{r['success']}/{r['trials']}", (x, y), textcoords="offset points",
                    xytext=(4, 6), fontsize=7)  # fmt: skip
    ax.set_xlabel("speed command [m/s]")
    ax.set_ylabel("race time [s]")
    ax.set_title(f"{distance:g} m dash vs speed command (labels: successful trials)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path)
