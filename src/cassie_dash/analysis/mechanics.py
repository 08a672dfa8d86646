"""Running mechanics per speed, for comparison with humans (gait events: `analysis.events`).

Per speed: the mean over worlds that did not fall of each world's stride metrics.

Recording. The policy acts at 40 Hz; the simulator is stepped `hold` times per policy step with
the action held (physics unchanged), so forces are sampled every 25 / hold ms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from cassie_dash.analysis.batch import measurement_env, ramp_fn
from cassie_dash.analysis.events import (
    METRICS,
    WEIGHT,
    EventConfig,
    contacts,
    saturation,
    world_metrics,
)
from cassie_dash.analysis.rollout import ActorPolicy, Trace, rollout
from cassie_dash.analysis.search import check_speeds, speed_values
from cassie_dash.checks import check_ranges
from cassie_dash.model.constants import MOTOR_NAMES

__all__ = ["METRICS", "WEIGHT", "EventConfig", "MechanicsConfig", "run_mechanics"]


@dataclass(frozen=True)
class MechanicsConfig:
    """Speeds, timing and detection of the mechanics study."""

    speed_min: float = 2.0
    """Lowest speed [m/s]."""
    speed_max: float = 5.0
    """Highest speed [m/s]."""
    speed_step: float = 0.5
    """Speed spacing [m/s] (0.25 for a finer curve)."""
    settle: int = 240
    """Policy steps before the analysis window."""
    ramp: int = 160
    """Policy steps over which the speed command ramps up from 0."""
    window: int = 240
    """Policy steps analysed (6 s: about 10 strides)."""
    hold: int = 5
    """Records per policy step (5: forces every 5 ms)."""
    saturation: float = 0.98
    """A joint is at its torque limit when |tau| >= this fraction of the limit (the
    speed-dependent limit of the DC-motor drive: `events.torque_available`)."""
    max_worlds: int = 256
    """Most worlds per batch."""
    threads: int = 2
    """Simulator threads."""
    physics_dt: float = 0.0005
    """Physics step [s]."""
    events: EventConfig = field(default_factory=EventConfig)
    """Contact detection."""

    def __post_init__(self) -> None:
        checks = {
            "settle": (self.settle, 1, 100_000),
            "ramp": (self.ramp, 0, self.settle),  # the window starts at the target speed
            "window": (self.window, 1, 100_000),
            "hold": (self.hold, 1, 100),
            "saturation": (self.saturation, 0.0, 1.0),
            "max_worlds": (self.max_worlds, 1, 100_000),
            "threads": (self.threads, 1, 1024),
        }
        check_ranges("MechanicsConfig", checks, open_low=("saturation",))

    @classmethod
    def quick(cls, **overrides: Any) -> MechanicsConfig:
        """Seconds-long settings for tests: 2 speeds, 10 + 14 policy steps."""
        base = dict(speed_min=2.0, speed_max=4.0, speed_step=2.0, settle=10, ramp=5, window=14)
        return cls(**(base | overrides))


class HoldPolicy:
    """Calls the wrapped policy every `hold`-th act and repeats its action in between."""

    def __init__(self, policy: ActorPolicy, hold: int) -> None:
        self.policy, self.hold, self.count = policy, hold, 0
        self.action: torch.Tensor | None = None

    def reset(self, mask: torch.Tensor | None = None) -> None:
        self.policy.reset(mask)
        self.count, self.action = 0, None

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        if self.count % self.hold == 0 or self.action is None:
            self.action = self.policy.act(obs)
        self.count += 1
        return self.action


def trace_metrics(tr: Trace, start: int, cfg: MechanicsConfig) -> dict[str, np.ndarray]:
    """Per-world (N,) mechanics, mean speed, fall flag and (N, 10) saturation from a trace."""
    fz = tr.foot_force[..., 2].numpy()
    x = tr.foot_pos[..., 0].numpy()
    c = contacts(fz, tr.dt, cfg.events)
    n = fz.shape[1]
    rows = [
        world_metrics(c[:, i], fz[:, i], x[:, i], start, tr.dt, cfg.events.stride_tolerance)
        for i in range(n)
    ]
    out = {k: np.array([r[k] for r in rows], dtype=float) for k in (*METRICS, "n_strides")}
    alive = tr.alive.numpy()[start:]
    vx = tr.base_vel[start:, :, 0].numpy()
    out["mean_speed"] = (vx * alive).sum(0) / np.maximum(alive.sum(0), 1)
    out["saturation"] = saturation(
        tr.torque.numpy()[start:], alive, cfg.saturation, tr.motor_vel.numpy()[start:]
    )
    out["fell"] = tr.fell.numpy()
    return out


def chunk_mechanics(
    policy: ActorPolicy,
    speed: np.ndarray,
    ratio: np.ndarray,
    freq: np.ndarray,
    cfg: MechanicsConfig,
    on_step=None,
) -> dict[str, np.ndarray]:
    """Simulate one batch of (speed, ratio, freq) worlds and measure their mechanics."""
    env = measurement_env(len(speed), cfg.physics_dt, cfg.threads, cfg.hold, policy)
    v = torch.as_tensor(speed, dtype=torch.float32)
    ramp = torch.full_like(v, float(cfg.ramp * cfg.hold))
    steps = (cfg.settle + cfg.window) * cfg.hold
    tr = rollout(
        HoldPolicy(policy, cfg.hold),
        env,
        v,
        torch.as_tensor(ratio, dtype=torch.float32),
        torch.as_tensor(freq, dtype=torch.float32),
        steps,
        speed_fn=ramp_fn(v, ramp, on_step),
    )
    return trace_metrics(tr, cfg.settle * cfg.hold, cfg)


def aggregate(speed: np.ndarray, per_world: dict[str, np.ndarray], speeds: np.ndarray) -> dict:
    """Per-speed means over non-fallen worlds; counts; saturation per joint and its top motor."""
    cols: dict[str, list] = {k: [] for k in ("speed", "n_worlds", "n_fallen", "n_strides")}
    for k in ("mean_speed", *METRICS, *(f"sat_{m}" for m in MOTOR_NAMES)):
        cols[k] = []
    cols |= {"top_saturating": [], "top_saturation": []}
    fell = per_world["fell"].astype(bool)
    for v in speeds:
        at = np.abs(speed - v) < 1e-6
        ok = at & ~fell
        cols["speed"].append(float(v))
        cols["n_worlds"].append(int(at.sum()))
        cols["n_fallen"].append(int((at & fell).sum()))
        cols["n_strides"].append(int(np.nansum(per_world["n_strides"][ok])))
        for k in ("mean_speed", *METRICS):
            vals = per_world[k][ok]
            vals = vals[np.isfinite(vals)]
            cols[k].append(float(vals.mean()) if len(vals) else float("nan"))
        sat = per_world["saturation"][ok].mean(0) if ok.any() else np.full(10, np.nan)
        for m, s in zip(MOTOR_NAMES, sat, strict=True):
            cols[f"sat_{m}"].append(float(s))
        # no motor is named when none reaches its limit (argmax of zeros would name the first)
        peak = float(np.nanmax(sat)) if np.isfinite(sat).any() else float("nan")
        top = MOTOR_NAMES[int(np.nanargmax(sat))] if peak > 0 else ""
        cols["top_saturating"].append(top)
        cols["top_saturation"].append(peak)
    return {k: np.asarray(v) for k, v in cols.items()}


def mechanics_speeds(cfg: MechanicsConfig, allowed: tuple[float, float]) -> np.ndarray:
    """The study's speeds, checked against the policy's trained range."""
    v = speed_values(cfg.speed_min, cfg.speed_max, cfg.speed_step)
    check_speeds(v.tolist(), allowed)
    for name in ("settle", "window", "hold"):
        if getattr(cfg, name) < 1:
            raise ValueError(f"MechanicsConfig.{name}={getattr(cfg, name)}: need >= 1")
    return v


# --- the study -------------------------------------------------------------------------------
CHUNK_FORMAT = "mechanics/1"
"""Version of a saved chunk's layout (`trace_metrics`' columns)."""

SOURCES = ("hand", "optimized", "fitted")
"""Robot columns of mechanics.csv: hand-tuned schedule, the top-5 average, the fitted schedule."""


def study_worlds(
    speeds: np.ndarray, fitted=None, top5: dict | None = None
) -> dict[str, np.ndarray]:
    """One world per (source, speed, gait): hand-tuned and fitted schedules at every speed, and
    every top-5 combination of a search at the speeds it covers."""
    from cassie_dash.gait.schedule import HandTuned

    src, sp, ra, fr = [], [], [], []
    for name, sched in (("hand", HandTuned()), ("fitted", fitted)):
        if sched is None:
            continue
        r, f = sched(torch.tensor(speeds, dtype=torch.float64))
        src += [name] * len(speeds)
        sp, ra, fr = [*sp, *speeds], [*ra, *r.tolist()], [*fr, *f.tolist()]
    if top5 is not None:
        for v in speeds:
            at = np.flatnonzero(np.abs(top5["speed"] - v) < 1e-6)
            src += ["optimized"] * len(at)
            sp, ra, fr = [*sp, *[v] * len(at)], [*ra, *top5["ratio"][at]], [*fr, *top5["freq"][at]]
    cols = {"speed": sp, "ratio": ra, "freq": fr}
    return {"source": np.asarray(src)} | {k: np.asarray(v, dtype=float) for k, v in cols.items()}


def mechanics_table(worlds: dict, per: dict, speeds: np.ndarray, human: dict) -> dict:
    """mechanics.csv columns: one row per (schedule, speed), robot sources then human."""
    rows: list[dict[str, Any]] = []
    for name in SOURCES:
        sel = worlds["source"] == name
        if not sel.any():
            continue
        agg = aggregate(worlds["speed"][sel], {k: v[sel] for k, v in per.items()}, speeds)
        for i, v in enumerate(speeds):
            at = sel & (np.abs(worlds["speed"] - v) < 1e-6)
            row = {"schedule": name, "speed": float(v)}
            row |= {"ratio": float(worlds["ratio"][at].mean()) if at.any() else float("nan")}
            row |= {"freq": float(worlds["freq"][at].mean()) if at.any() else float("nan")}
            rows.append(row | {k: agg[k][i] for k in agg if k != "speed"})
    for i, v in enumerate(human["speed"]):
        rows.append({"schedule": "human", "speed": float(v)} | {k: human[k][i] for k in human})
    names = list(dict.fromkeys(k for r in rows for k in r))
    return {k: [r.get(k, float("nan")) for r in rows] for k in names}


def panel(table: dict, name: str) -> dict[str, np.ndarray] | None:
    """The figure curves of one schedule from mechanics.csv columns (None if absent)."""
    sel = [i for i, s in enumerate(table["schedule"]) if s == name]
    if not sel:
        return None
    return {k: np.asarray([table[k][i] for i in sel], dtype=float) for k in ("speed", *METRICS)}


def run_mechanics(
    policy: ActorPolicy,
    cfg: MechanicsConfig,
    out,
    fitted=None,
    top5: dict | None = None,
    progress: bool = True,
    ray_address: str | None = None,
    policy_id: str | None = None,
) -> dict[str, Any]:
    """Simulate the study, then write mechanics.csv and mechanics.png into `out`. With
    `policy_id` (the hash of the policy's weights) the study resumes: finished chunks wait in
    `out/.mechanics_chunks` until the outputs are written."""
    from dataclasses import asdict, replace
    from pathlib import Path

    import mujoco

    from cassie_dash.analysis.batch import concat, map_chunks
    from cassie_dash.analysis.chunk_cache import ChunkCache, study_key
    from cassie_dash.analysis.figures import mechanics_figure, write_table
    from cassie_dash.analysis.human import human_curves, human_points
    from cassie_dash.analysis.search import trained_speed_range

    speeds = mechanics_speeds(cfg, trained_speed_range(policy))
    worlds = study_worlds(speeds, fitted, top5)
    m = len(worlds["speed"])
    idx = [np.arange(i, min(i + cfg.max_worlds, m)) for i in range(0, m, cfg.max_worlds)]
    jobs = [{k: worlds[k][i] for k in ("speed", "ratio", "freq")} | {"cfg": cfg} for i in idx]
    steps = [(cfg.settle + cfg.window) * cfg.hold] * len(jobs)
    out, cache = Path(out), None
    if policy_id:
        key = study_key(policy=policy_id, cfg=asdict(replace(cfg, threads=1)), format=CHUNK_FORMAT,
                        mujoco=mujoco.__version__)  # fmt: skip
        cache = ChunkCache(out / ".mechanics_chunks", key)
    parts = map_chunks(
        chunk_mechanics, policy, jobs, steps, "mechanics", progress, ray_address, cache
    )
    per = concat(parts, idx, m)
    table = mechanics_table(worlds, per, speeds, human_curves())
    paths = {"csv": str(out / "mechanics.csv"), "figure": str(out / "mechanics.png")}
    write_table(paths["csv"], table)
    opt, fit = panel(table, "optimized"), panel(table, "fitted")
    panels = [
        ("hand-tuned", panel(table, "hand"), None),
        ("human", panel(table, "human"), None),
        (
            "optimized" if opt is None else "optimized: top-5 average",
            opt if opt is not None else fit,
            fit if opt is not None else None,
        ),
    ]
    mechanics_figure(paths["figure"], panels, human_points())
    if cache is not None:
        cache.clear()
    return {"paths": paths, "table": table}
