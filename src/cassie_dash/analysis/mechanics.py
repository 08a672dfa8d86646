"""Running mechanics from simulated contact forces, per speed, for comparison with humans.

Gait events. Each foot's vertical floor force is thresholded with hysteresis (contact starts when
it rises above `force_on`, ends when it falls below `force_off`); gaps shorter than `min_gap_s`
between two contacts are filled (a bounce or double contact) and contacts shorter than
`min_contact_s` are dropped (a scuff). A stride runs from one touchdown of a foot to its next;
a step from a touchdown of one foot to the next touchdown of the other. Strides and steps whose
duration is off their median by more than `stride_tolerance` are dropped (a missed contact makes
a double-length stride), as are steps ending where the other foot made no touchdown in between.

Per stride: stride time and length (displacement of the foot between its touchdowns), contact
(stance) time, swing time, mean vertical force during contact F; GRF_eff = (F - W) / W with W
the body weight; effective impulse = GRF_eff x contact time [BW s]. Per step: aerial time (both
feet off the ground). Per world: the means over its valid strides (both feet) and steps;
stride frequency = 1 / mean stride time. Per speed: the mean over worlds that did not fall.

Recording. The policy acts at 40 Hz; the simulator is stepped `hold` times per policy step with
the action held (physics unchanged), so forces are sampled every 25 / hold ms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from cassie_dash.analysis.batch import measurement_env, ramp_fn
from cassie_dash.analysis.rollout import ActorPolicy, Trace, rollout
from cassie_dash.analysis.search import check_speeds, speed_values
from cassie_dash.model.constants import JOINT_TORQUE_LIMIT, MOTOR_NAMES, TOTAL_MASS

WEIGHT = TOTAL_MASS * 9.81
"""Body weight [N]."""
METRICS = (
    "stride_length", "stride_frequency", "swing_time", "contact_time", "aerial_time",
    "aerial_x2", "grf_eff", "effective_impulse",
)  # fmt: skip
"""Per-speed mechanics, in mechanics.csv order."""


@dataclass(frozen=True)
class EventConfig:
    """Contact detection from the vertical foot force."""

    force_on: float = 50.0
    """Contact starts when the vertical force rises above this [N]."""
    force_off: float = 25.0
    """Contact ends when the vertical force falls below this [N]."""
    min_contact_s: float = 0.03
    """Contacts shorter than this are dropped (a scuff) [s]."""
    min_gap_s: float = 0.04
    """Gaps between contacts shorter than this are filled (a bounce) [s]."""
    stride_tolerance: float = 0.4
    """Strides and steps off their median duration by more than this fraction are dropped."""

    def __post_init__(self) -> None:
        if not 0 <= self.force_off <= self.force_on:
            raise ValueError(
                f"force_off={self.force_off}, force_on={self.force_on}: need 0 <= off <= on"
            )
        if self.min_contact_s < 0 or self.min_gap_s < 0 or self.stride_tolerance <= 0:
            raise ValueError("min_contact_s, min_gap_s must be >= 0 and stride_tolerance > 0")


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
    """A joint is at its torque limit when |tau| >= this fraction of the limit."""
    max_worlds: int = 256
    """Most worlds per batch."""
    nthread: int = 2
    """Simulator threads."""
    physics_dt: float = 0.0005
    """Physics step [s]."""
    events: EventConfig = field(default_factory=EventConfig)
    """Contact detection."""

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


# --- events ----------------------------------------------------------------------------------
def hysteresis(force: np.ndarray, on: float, off: float) -> np.ndarray:
    """(T, ...) force -> (T, ...) contact: on once force > on, off once force < off."""
    force = np.asarray(force, dtype=float)
    out = np.zeros(force.shape, dtype=bool)
    state = force[0] > on
    for t in range(force.shape[0]):
        state = np.where(state, force[t] >= off, force[t] > on)
        out[t] = state
    return out


def runs(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends) of the True runs of a 1-D boolean array (ends exclusive)."""
    d = np.diff(np.concatenate([[0], np.asarray(c, dtype=np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def debounce(c: np.ndarray, min_contact: int, min_gap: int) -> np.ndarray:
    """1-D contact with interior gaps < min_gap samples filled, then runs < min_contact dropped."""
    c = np.asarray(c, dtype=bool).copy()
    s, e = runs(c)
    for a, b in zip(e[:-1], s[1:], strict=True):
        if b - a < min_gap:
            c[a:b] = True
    s, e = runs(c)
    for a, b in zip(s, e, strict=True):
        if b - a < min_contact:
            c[a:b] = False
    return c


def contacts(fz: np.ndarray, dt: float, cfg: EventConfig) -> np.ndarray:
    """(T, ...) vertical forces -> (T, ...) debounced contact flags."""
    c = hysteresis(fz, cfg.force_on, cfg.force_off)
    flat = c.reshape(c.shape[0], -1)
    n_c, n_g = round(cfg.min_contact_s / dt), round(cfg.min_gap_s / dt)
    for j in range(flat.shape[1]):
        flat[:, j] = debounce(flat[:, j], n_c, n_g)
    return flat.reshape(c.shape)


def near_median(d: np.ndarray, tol: float) -> np.ndarray:
    """Mask of durations within tol x median of the median."""
    if len(d) == 0:
        return np.zeros(0, dtype=bool)
    med = np.median(d)
    return np.abs(d - med) <= tol * med


def foot_strides(c, fz, x, start: int, dt: float, tol: float) -> dict[str, np.ndarray]:
    """Per valid stride of one foot (1-D series): time, length, contact, swing, mean force."""
    s, e = runs(c)
    keep = s > 0  # a contact under way at the first sample has no touchdown
    s, e = s[keep], e[keep]
    k = np.flatnonzero(s[:-1] >= start)
    s0, e0, s1 = s[k], e[k], s[k + 1]
    ok = near_median((s1 - s0).astype(float), tol)
    s0, e0, s1 = s0[ok], e0[ok], s1[ok]
    return {
        "stride_time": (s1 - s0) * dt,
        "stride_length": x[s1] - x[s0],
        "contact_time": (e0 - s0) * dt,
        "swing_time": (s1 - e0) * dt,
        "force": np.array([fz[a:b].mean() for a, b in zip(s0, e0, strict=True)]),
    }


def step_aerial(c: np.ndarray, start: int, dt: float, tol: float) -> np.ndarray:
    """(T, 2) contacts -> aerial time of each valid step (touchdown of one foot to the next
    touchdown of the other, both after `start`): samples with both feet off x dt."""
    ev = []
    for foot in (0, 1):
        s, _ = runs(c[:, foot])
        ev += [(int(t), foot) for t in s if t > 0 and t >= start]
    ev.sort()
    pairs = [(a, b) for (a, fa), (b, fb) in zip(ev[:-1], ev[1:], strict=True) if fa != fb]
    if not pairs:
        return np.zeros(0)
    dur = np.array([b - a for a, b in pairs], dtype=float)
    ok = near_median(dur, tol)
    both_off = ~c[:, 0] & ~c[:, 1]
    return np.array([both_off[a:b].sum() * dt for (a, b), g in zip(pairs, ok, strict=True) if g])


def world_metrics(c, fz, x, start: int, dt: float, tol: float, weight: float = WEIGHT) -> dict:
    """Mechanics of one world from (T, 2) contacts, vertical forces and foot x positions."""
    st = [foot_strides(c[:, f], fz[:, f], x[:, f], start, dt, tol) for f in (0, 1)]
    p = {k: np.concatenate([s[k] for s in st]) for k in st[0]}
    aer = step_aerial(c, start, dt, tol)
    n = len(p["stride_time"])
    if n == 0:
        return {m: float("nan") for m in METRICS} | {"n_strides": 0}
    grf = (p["force"] - weight) / weight
    t_a = float(aer.mean()) if len(aer) else float("nan")
    return {
        "stride_length": float(p["stride_length"].mean()),
        "stride_frequency": 1.0 / float(p["stride_time"].mean()),
        "swing_time": float(p["swing_time"].mean()),
        "contact_time": float(p["contact_time"].mean()),
        "aerial_time": t_a,
        "aerial_x2": 2.0 * t_a,
        "grf_eff": float(grf.mean()),
        "effective_impulse": float((grf * p["contact_time"]).mean()),
        "n_strides": n,
    }


def saturation(torque: np.ndarray, alive: np.ndarray, frac: float) -> np.ndarray:
    """(T, N, 10) torques, (T, N) alive -> (N, 10) fraction of alive samples at the limit."""
    at = np.abs(torque) >= frac * np.asarray(JOINT_TORQUE_LIMIT)
    a = np.asarray(alive, dtype=float)[..., None]
    return (at * a).sum(0) / np.maximum(a.sum(0), 1.0)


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
    out["saturation"] = saturation(tr.torque.numpy()[start:], alive, cfg.saturation)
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
    env = measurement_env(len(speed), cfg.physics_dt, cfg.nthread, cfg.hold)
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
        top = int(np.nanargmax(sat)) if np.isfinite(sat).any() else None
        cols["top_saturating"].append(MOTOR_NAMES[top] if top is not None else "")
        cols["top_saturation"].append(float(sat[top]) if top is not None else float("nan"))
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
) -> dict[str, Any]:
    """Simulate the study, then write mechanics.csv and mechanics.png into `out`."""
    from pathlib import Path

    from cassie_dash.analysis.batch import concat, map_chunks
    from cassie_dash.analysis.figures import mechanics_figure, write_table
    from cassie_dash.analysis.human import human_curves, human_points
    from cassie_dash.analysis.search import trained_speed_range

    speeds = mechanics_speeds(cfg, trained_speed_range(policy))
    worlds = study_worlds(speeds, fitted, top5)
    m = len(worlds["speed"])
    idx = [np.arange(i, min(i + cfg.max_worlds, m)) for i in range(0, m, cfg.max_worlds)]
    jobs = [{k: worlds[k][i] for k in ("speed", "ratio", "freq")} | {"cfg": cfg} for i in idx]
    steps = [(cfg.settle + cfg.window) * cfg.hold] * len(jobs)
    parts = map_chunks(chunk_mechanics, policy, jobs, steps, "mechanics", progress, ray_address)
    per = concat(parts, idx, m)
    table = mechanics_table(worlds, per, speeds, human_curves())
    out = Path(out)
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
    return {"paths": paths, "table": table}
