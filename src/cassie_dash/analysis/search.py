"""Gait-parameter search (paper §IV): per speed, a grid of (swing ratio, stride frequency) around
the hand-tuned schedule, scored by deterministic rollouts; top 5 per speed; cubic fit.

Protocol. Every combination is one world of a batch (or of chunks of at most `max_worlds`,
optionally spread over a Ray cluster); all worlds start from the same state (nominal stand, at
rest, phase 0), with no randomization and no noise, and run the policy deterministically. The
speed command ramps from 0 to its target over the first `ramp_frac` of a settling period that
grows linearly with speed (50 policy steps at 0.5 m/s to 250 at 5 m/s by default); the costs are
measured over the `window` (100) policy steps that follow.

Costs per combination (all kept raw in grid.csv):
  speed_error  |mean forward speed - target| [m/s]
  cot          positive mechanical motor work / (m g distance) [-]; undefined (NaN) where the
               window covers less than `rollout.COT_MIN_DISTANCE` (0.5 m) forward
  torque       mean |tau| / joint torque limit, over joints and steps [-]
  motor_speed  mean |joint speed| / no-load speed, over joints and steps [-]

Score. Each cost c_k is divided by its mean over all combinations of all speeds that did not
fall (and, for cot, where it is defined), so the four weigh alike across speeds:
c~_k = c_k / mean(c_k). A survivor whose cot is undefined gets the worst normalized cot of the
survivors (`scoring.normalize_costs`): it cannot win on cot, and its other costs still rank it.
Then
``score = 1 / (1 + sum_k c~_k)``: in (0, 1], strictly decreasing in every cost, 1 only for a
costless run. A fall (at any step up to the end of the combination's window) scores 0, below
every surviving combination.

Top 5 per speed: the 5 best-scoring combinations that did not fall (fewer if fewer survived).
Schedule: ratio(v) and freq(v) are least-squares polynomials (degree 3, lowered to the number of
distinct speeds minus 1 if fewer than 4 speeds have survivors) through all top-5 points.
Table: the mean ratio and freq of each speed's top 5, linear in between (`Interpolated`).
The scoring and the fits are `analysis.scoring`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cassie_dash.analysis.batch import (
    chunks_by_settle,
    concat,
    map_chunks,
    measurement_env,
    ramp_fn,
    substeps_for,
)
from cassie_dash.analysis.chunk_cache import ChunkCache, study_key
from cassie_dash.analysis.figures import schedule_figure, write_table
from cassie_dash.analysis.rollout import COT_MIN_DISTANCE, ActorPolicy, rollout
from cassie_dash.analysis.scoring import fit_schedule, score_table, table_schedule
from cassie_dash.gait.schedule import FREQ_RANGE, RATIO_RANGE, HandTuned, Polynomial
from cassie_dash.model.constants import JOINT_TORQUE_LIMIT, NOLOAD_SPEED_JOINT, TOTAL_MASS

MAX_SPEEDS = 1000
"""Most target speeds in one search (each is up to 101 x 101 rollouts)."""

CHUNK_FORMAT = "search-costs/2"
"""What a saved chunk's costs mean; change it with `window_costs` / `chunk_costs`, so that an
interrupted search resumed by newer code runs its chunks again (`chunk_cache`)."""

TRAINED_SPEED_RANGE = (0.0, 5.0)
"""Forward speeds [m/s] the running policy is trained on, when its metadata does not say."""


@dataclass(frozen=True)
class SearchConfig:
    """What the search covers and how each combination is measured."""

    speed_min: float = 0.5
    """Lowest target speed [m/s]."""
    speed_max: float = 5.0
    """Highest target speed [m/s] (included when on the step grid)."""
    speed_step: float = 0.5
    """Spacing of the target speeds [m/s]."""
    ratio_points: int = 9
    """Swing-ratio grid points per speed."""
    freq_points: int = 9
    """Stride-frequency grid points per speed."""
    ratio_offset: float = 0.2
    """Half-width of the ratio grid around the hand-tuned ratio [-] (the paper's training
    spectrum; the search says where a policy's training drew a narrower one)."""
    freq_offset: float = 0.625
    """Half-width of the frequency grid around the hand-tuned frequency [Hz] (the paper's
    training spectrum; the search says where a policy's training drew a narrower one)."""
    settle_min: int = 50
    """Settling policy steps at `settle_speeds[0]`."""
    settle_max: int = 250
    """Settling policy steps at `settle_speeds[1]` (linear in between, clamped outside)."""
    settle_speeds: tuple[float, float] = (0.5, 5.0)
    """Speeds [m/s] at which the settling period is `settle_min` and `settle_max`; the first
    below the second."""
    ramp_frac: float = 0.6
    """Fraction of the settling period over which the speed command ramps up from 0."""
    window: int = 100
    """Policy steps of cost measurement after the settling period."""
    top_k: int = 5
    """Best combinations kept per speed."""
    degree: int = 3
    """Degree of the fitted ratio(v) and freq(v) polynomials."""
    max_worlds: int = 256
    """Most worlds per batch; combinations are chunked in speed order."""
    threads: int = 2
    """Simulator threads per batch."""
    physics_dt: float = 0.0005
    """Physics step [s] (2 kHz as in the paper and the evaluation; 0.001 halves the cost)."""

    @classmethod
    def quick(cls, **overrides: Any) -> SearchConfig:
        """A seconds-long search for tests: 2 speeds, 3 x 3 grid, 10 + 10 steps."""
        base = dict(speed_min=2.0, speed_max=4.0, speed_step=2.0, ratio_points=3, freq_points=3)
        base |= dict(settle_min=10, settle_max=10, window=10, top_k=5)
        return cls(**(base | overrides))


# --- the grid ------------------------------------------------------------------------------
def speed_values(lo: float, hi: float, step: float) -> np.ndarray:
    """lo, lo + step, ... up to hi (inclusive within 1e-9); ValueError if empty."""
    for name, v in (("speed_min", lo), ("speed_max", hi), ("speed_step", step)):
        if not math.isfinite(v):
            raise ValueError(f"{name}={v}: need a finite speed [m/s]")
    if not step > 0:
        raise ValueError(f"speed step {step}: must be > 0 m/s")
    if hi < lo:
        raise ValueError(f"empty speed grid: speed_max={hi} < speed_min={lo}")
    k = math.floor((hi - lo) / step + 1e-9) + 1
    return np.round(lo + step * np.arange(k), 9)


def trained_speed_range(policy: object) -> tuple[float, float]:
    """The speed-command range [m/s] in a policy's metadata, else (0, 5)."""
    meta = getattr(policy, "meta", None) or {}
    env = (meta.get("config") or {}).get("env") or {}
    rng = env.get("speed_range") or meta.get("speed_range")
    return (float(rng[0]), float(rng[1])) if rng else TRAINED_SPEED_RANGE


def wider_than_trained(policy: object, cfg: SearchConfig) -> list[str]:
    """The grid half-widths that exceed the gait offsets the policy's training drew (its
    recorded ratio_offset / freq_offset): combinations out there are gaits it never saw."""
    meta = getattr(policy, "meta", None) or {}
    env = (meta.get("config") or {}).get("env") or {}
    out = []
    for k, unit in (("ratio_offset", ""), ("freq_offset", " Hz")):
        t = env.get(k)
        if t is not None and getattr(cfg, k) > float(t) + 1e-9:
            out.append(
                f"{k}: the grid spans +-{getattr(cfg, k):g}{unit}, the training +-{t:g}{unit}"
            )
    return out


def check_speeds(speeds: Sequence[float], allowed: tuple[float, float]) -> None:
    """ValueError naming the first speed outside `allowed`, or if there are none."""
    if len(speeds) == 0:
        raise ValueError("empty speed grid: need at least one speed")
    for v in speeds:
        if not allowed[0] - 1e-9 <= v <= allowed[1] + 1e-9:
            raise ValueError(
                f"speed {v:g} m/s: outside the policy's trained range "
                f"[{allowed[0]:g}, {allowed[1]:g}] m/s"
            )


def axis_values(center: float, offset: float, points: int, valid: tuple[float, float]):
    """`points` values evenly over center +- offset, clipped to `valid`, duplicates dropped."""
    if points < 1:
        raise ValueError(f"grid points {points}: need >= 1")
    vals = np.linspace(center - offset, center + offset, points) if points > 1 else [center]
    return np.unique(np.round(np.clip(vals, *valid), 9))


def gait_grid(cfg: SearchConfig) -> dict[str, np.ndarray]:
    """Columns speed, ratio, freq of every (speed, ratio, freq) combination, speed-major."""
    speeds = speed_values(cfg.speed_min, cfg.speed_max, cfg.speed_step)
    r0, f0 = HandTuned()(torch.tensor(speeds, dtype=torch.float64))
    cols: dict[str, list[float]] = {"speed": [], "ratio": [], "freq": []}
    for v, rc, fc in zip(speeds, r0.tolist(), f0.tolist(), strict=True):
        rs = axis_values(rc, cfg.ratio_offset, cfg.ratio_points, RATIO_RANGE)
        fs = axis_values(fc, cfg.freq_offset, cfg.freq_points, FREQ_RANGE)
        for r in rs:
            for f in fs:
                cols["speed"].append(float(v))
                cols["ratio"].append(float(r))
                cols["freq"].append(float(f))
    return {k: np.asarray(v) for k, v in cols.items()}


def settle_steps(speed: np.ndarray, cfg: SearchConfig) -> np.ndarray:
    """(M,) settling policy steps, linear in speed between the two anchors, clamped."""
    (v0, v1), (s0, s1) = cfg.settle_speeds, (cfg.settle_min, cfg.settle_max)
    u = np.clip((np.asarray(speed) - v0) / max(v1 - v0, 1e-9), 0.0, 1.0)
    return np.maximum(1, np.round(s0 + u * (s1 - s0))).astype(int)


def window_costs(tr, start: torch.Tensor, window: int, target: torch.Tensor) -> dict:
    """Raw costs (N,) over steps [start, start + window) of each world, alive steps only; cot
    is NaN where the window covers under `COT_MIN_DISTANCE` forward (as in the evaluation's
    `rollout.cost_of_transport`): work in place or backward has no cost of transport, and a
    few cm of drift would make it any number. `fell`: fallen by the end of the world's own
    window (a chunk runs to its longest settle + window: a fall in the steps past a world's
    window would make its result depend on the worlds it was batched with)."""
    t = torch.arange(tr.steps)[:, None]
    m = ((t >= start) & (t < start + window) & tr.alive).float()  # (T, N)
    cnt = m.sum(0).clamp(min=1.0)
    vx = (tr.base_vel[..., 0] * m).sum(0) / cnt
    power = (tr.torque * tr.motor_vel).clamp(min=0.0).sum(-1)
    end = (start + window - 1).clamp(max=tr.steps - 1)
    x = tr.base_pos[..., 0]
    cols = torch.arange(x.shape[1])
    fell = ~tr.alive[end, cols]
    dist = x[end, cols] - x[(start - 1).clamp(min=0), cols]
    cot = (power * m).sum(0) * tr.dt / (TOTAL_MASS * 9.81 * dist.clamp(min=COT_MIN_DISTANCE))
    lim = torch.as_tensor(JOINT_TORQUE_LIMIT, dtype=tr.torque.dtype)
    w0 = torch.as_tensor(NOLOAD_SPEED_JOINT, dtype=tr.motor_vel.dtype)
    out = {
        "mean_speed": vx,
        "speed_error": (vx - target).abs(),
        "cot": torch.where(dist >= COT_MIN_DISTANCE, cot, torch.nan),
        "torque": ((tr.torque.abs() / lim).mean(-1) * m).sum(0) / cnt,
        "motor_speed": ((tr.motor_vel.abs() / w0).mean(-1) * m).sum(0) / cnt,
    }
    return {k: v.double().numpy() for k, v in out.items()} | {"fell": fell.numpy()}


def chunk_costs(
    policy: ActorPolicy,
    speed: np.ndarray,
    ratio: np.ndarray,
    freq: np.ndarray,
    settle: np.ndarray,
    cfg: SearchConfig,
    on_step: Callable[[], None] | None = None,
) -> dict[str, np.ndarray]:
    """Simulate one chunk of combinations as one batch and return its raw costs."""
    n = len(speed)
    env = measurement_env(n, cfg.physics_dt, cfg.threads, policy=policy)
    v = torch.as_tensor(speed, dtype=torch.float32)
    s = torch.as_tensor(settle, dtype=torch.long)
    ramp = torch.round(s.float() * cfg.ramp_frac)
    tr = rollout(
        policy,
        env,
        v,
        torch.as_tensor(ratio, dtype=torch.float32),
        torch.as_tensor(freq, dtype=torch.float32),
        int(s.max()) + cfg.window,
        speed_fn=ramp_fn(v, ramp, on_step),
    )
    return window_costs(tr, s, cfg.window, v)


# --- running ---------------------------------------------------------------------------------
def simulate_grid(
    policy: ActorPolicy,
    grid: Mapping[str, np.ndarray],
    cfg: SearchConfig,
    progress: bool = True,
    ray_address: str | None = None,
    cache: ChunkCache | None = None,
) -> dict[str, np.ndarray]:
    """Raw costs (plus mean_speed, fell, settle) of every grid combination, in grid order
    (chunks found in `cache` are not simulated again)."""
    settle = settle_steps(grid["speed"], cfg)
    idx = chunks_by_settle(settle, cfg.max_worlds)
    jobs = [
        dict(speed=grid["speed"][i], ratio=grid["ratio"][i], freq=grid["freq"][i],
             settle=settle[i], cfg=cfg)
        for i in idx
    ]  # fmt: skip
    steps = [int(settle[i].max()) + cfg.window for i in idx]
    parts = map_chunks(chunk_costs, policy, jobs, steps, "search", progress, ray_address, cache)
    return concat(parts, idx, len(settle)) | {"settle_steps": settle}


def validate(cfg: SearchConfig, allowed: tuple[float, float]) -> None:
    """ValueError on settings that cannot make a search."""
    speeds = speed_values(cfg.speed_min, cfg.speed_max, cfg.speed_step)
    check_speeds(speeds.tolist(), allowed)
    if len(speeds) > MAX_SPEEDS:
        raise ValueError(
            f"SearchConfig.speed_step={cfg.speed_step}: {len(speeds)} speeds from "
            f"{cfg.speed_min} to {cfg.speed_max} m/s, more than {MAX_SPEEDS} (a larger step)"
        )
    for name in ("ratio_points", "freq_points"):
        if not 1 <= getattr(cfg, name) <= 101:
            raise ValueError(f"SearchConfig.{name}={getattr(cfg, name)}: allowed range [1, 101]")
    if not 0 < cfg.ratio_offset <= 0.9:  # also NaN
        raise ValueError(f"SearchConfig.ratio_offset={cfg.ratio_offset}: allowed range (0, 0.9]")
    if not 0 < cfg.freq_offset <= 2.5:
        raise ValueError(f"SearchConfig.freq_offset={cfg.freq_offset}: allowed range (0, 2.5] Hz")
    if cfg.top_k > cfg.ratio_points * cfg.freq_points:
        raise ValueError(
            f"SearchConfig.top_k={cfg.top_k}: more than the {cfg.ratio_points * cfg.freq_points} "
            "combinations per speed"
        )
    for name, lo in (("window", 1), ("settle_min", 1), ("settle_max", 1), ("top_k", 1)):
        if getattr(cfg, name) < lo:
            raise ValueError(f"SearchConfig.{name}={getattr(cfg, name)}: need >= {lo}")
    v0, v1 = cfg.settle_speeds
    if not (math.isfinite(v0) and math.isfinite(v1) and v0 < v1):
        raise ValueError(
            f"SearchConfig.settle_speeds={tuple(cfg.settle_speeds)}: need two finite speeds "
            "[m/s], the first (where settle_min applies) below the second (settle_max)"
        )
    if not 0.0 <= cfg.ramp_frac <= 1.0:
        raise ValueError(f"SearchConfig.ramp_frac={cfg.ramp_frac}: allowed range [0, 1]")
    if not 0 <= cfg.degree <= 5:
        raise ValueError(f"SearchConfig.degree={cfg.degree}: allowed range [0, 5]")
    for name, hi in (("threads", 1024), ("max_worlds", 100_000)):
        if not 1 <= getattr(cfg, name) <= hi:
            raise ValueError(f"SearchConfig.{name}={getattr(cfg, name)}: allowed range [1, {hi}]")
    substeps_for(cfg.physics_dt)


@dataclass
class SearchResult:
    """What a search produced."""

    table: dict[str, np.ndarray]
    """grid.csv columns."""
    schedule: Polynomial | None
    """The fitted schedule (None if fewer than 2 speeds had a surviving combination)."""
    paths: dict[str, str]
    """Output files by name."""


def run_search(
    policy: ActorPolicy,
    cfg: SearchConfig,
    out: str | Path,
    progress: bool = True,
    ray_address: str | None = None,
    fitted_on: dict | None = None,
) -> SearchResult:
    """Search, then write grid.csv, top5.csv, schedule.json, table.json and schedule.png;
    `fitted_on` ({path, sha256, weights} of the policy file) is recorded in the two schedules
    and makes the search resumable: finished chunks wait in `out/.search_chunks` until the
    outputs are written (a policy object without a file has nothing to key them by)."""
    validate(cfg, trained_speed_range(policy))
    out = Path(out)
    grid = gait_grid(cfg)
    cache = None
    if fitted_on:
        import mujoco

        ident = fitted_on.get("weights") or fitted_on.get("sha256")
        key = study_key(policy=ident, cfg=asdict(replace(cfg, threads=1)), format=CHUNK_FORMAT,
                        mujoco=mujoco.__version__)  # fmt: skip
        cache = ChunkCache(out / ".search_chunks", key)
    raw = simulate_grid(policy, grid, cfg, progress, ray_address, cache)
    table = score_table(grid, raw, cfg.top_k) | {"settle_steps": raw["settle_steps"]}
    paths = {"grid": str(out / "grid.csv"), "top5": str(out / "top5.csv")}
    write_table(paths["grid"], table)
    top = np.flatnonzero(table["rank"] > 0)
    top = top[np.lexsort((table["rank"][top], table["speed"][top]))]
    first = ["speed", "rank", "ratio", "freq", "score"]
    write_table(paths["top5"], {c: table[c] for c in first} | table, rows=top)
    schedule = None
    if len(np.unique(table["speed"][top])) >= 2:
        s = table["speed"][top]
        schedule = fit_schedule(s, table["ratio"][top], table["freq"][top], cfg.degree)
        paths["schedule"] = str(out / "schedule.json")
        paths["figure"] = str(out / "schedule.png")
        schedule.save(paths["schedule"], policy=fitted_on)
        paths["table"] = str(out / "table.json")
        fit = table_schedule(s, table["ratio"][top], table["freq"][top])
        fit.save(paths["table"], policy=fitted_on)
        top_pts = {c: table[c][top] for c in ("speed", "ratio", "freq")}
        schedule_figure(paths["figure"], top_pts, schedule, (cfg.speed_min, cfg.speed_max))
    else:  # no fit: an earlier search's schedule in --out would pass for this one's
        for name in ("schedule.json", "table.json", "schedule.png"):
            (out / name).unlink(missing_ok=True)
    if cache is not None:
        cache.clear()
    return SearchResult(table=table, schedule=schedule, paths=paths)
