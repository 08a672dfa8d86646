"""Transition phases of the running policy, measured while it steps in place (PRIOR_ART §1).

* start phase: the circular median of the (left-foot) clock phase at which the two feet's
  vertical ground reaction forces cross while carrying load. The crossings come in two kinds,
  half a cycle apart: "left loading" (F_L rises above F_R) and "right loading". The dash starts
  the running policy at the left-loading median (both medians are stored).
* apex phases: per foot, the circular median, in that foot's own phase (left = phase, right =
  phase + 0.5), of the phase of the foot's maximum height within each of its swings. A swing is a
  complete run of steps with the foot unloaded (GRF below `contact_force`); if a foot shows too
  few such swings (a shuffling gait) the clock's swing windows are used instead (recorded).
* stop clock: the dash may step in place at another clock frequency before the stop than the
  schedule's 0 m/s one (`stop_freq`; a quicker, lower step is easier for the standing policy
  to catch). The apex phases (and their lock) are then measured at that frequency, the start
  phase still on the schedule's stepping in place; the file carries the frequency, so the dash
  waits for the apexes of the gait it actually runs.
* apex lock: per foot, how tightly those apexes cluster on the clock (mean resultant length,
  [0, 1]). A gait that steps at the clock's rate gives ~1; one that steps at its own rate lets
  the apex drift through the cycle (~0), and a wait for the apex phase then picks a random foot
  state. Two swings per foot per cycle (stepping at twice the clock's rate) also give ~0.

Crossing phases are linearly interpolated between policy steps, apexes refined by a parabola
through the highest sample and its neighbours. The result is stored as JSON next to the policy.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cassie_dash.checks import check_ranges
from cassie_dash.gait import clock
from cassie_dash.gait.schedule import FREQ_RANGE, RATIO_RANGE
from cassie_dash.io import atomic_write_text, read_json

PHASES_FORMAT = "cassie_dash.phases/1"
MIN_SWINGS = 3
"""Fewer contact-detected swings per foot than this: fall back to the clock's swing windows."""


@dataclass(frozen=True)
class PhaseConfig:
    """How the phases are measured."""

    steps: int = 1200
    """Policy steps recorded per world (the paper: 1200), settle included."""
    settle_steps: int = 80
    """First steps left out of the statistics (the gait settling from the reset pose)."""
    worlds: int = 4
    """Parallel worlds (different start perturbations)."""
    contact_force: float = 30.0
    """Vertical GRF above which a foot counts as loaded [N]."""
    min_swing_steps: int = 2
    """Shortest unloaded run that counts as a swing [policy steps]."""
    seed: int = 0
    """Seed of the environment's generator (start perturbations)."""
    nthread: int = 2
    """Simulator threads."""
    stop_freq: float | None = None
    """Clock frequency of the dash's stepping in place before the stop [Hz]; the apex phases
    are measured at it. None: the schedule's 0 m/s frequency."""

    def __post_init__(self) -> None:
        check_stop_freq(self.stop_freq, "PhaseConfig.stop_freq")
        checks = {
            "steps": (self.steps, 10, 1_000_000),
            "worlds": (self.worlds, 1, 4096),
            "contact_force": (self.contact_force, 0.0, 1000.0),
            "min_swing_steps": (self.min_swing_steps, 1, 1000),
            "nthread": (self.nthread, 1, 1024),
        }
        check_ranges("PhaseConfig", checks)
        if not 0 <= self.settle_steps < self.steps - 1:
            raise ValueError(
                f"PhaseConfig.settle_steps={self.settle_steps}: allowed range [0, steps - 2]"
            )


@dataclass(frozen=True)
class GaitPhases:
    """The dash's transition phases of one running policy (all in cycles, [0, 1))."""

    start_phase: float
    """Left-foot clock phase the running policy starts from (left-loading GRF crossing)."""
    apex_phase: tuple[float, float]
    """Per foot, the foot's own phase at its swing apex (left, right)."""
    crossing_left: float = float("nan")
    """Median left-loading crossing phase (F_L rises above F_R), left-foot clock."""
    crossing_right: float = float("nan")
    """Median right-loading crossing phase, left-foot clock."""
    n_crossings: tuple[int, int] = (0, 0)
    """Number of (left-loading, right-loading) crossings found."""
    n_swings: tuple[int, int] = (0, 0)
    """Number of swings found per foot (left, right)."""
    swing_source: str = "contact"
    """'contact' (unloaded runs) or 'clock' (the clock's swing windows; fallback)."""
    apex_lock: tuple[float, float] = (float("nan"), float("nan"))
    """Per foot, the mean resultant length of the apex phases in [0, 1]: ~1 when the feet
    step at the clock's rate, ~0 when the apex drifts through the clock's cycle (NaN: files
    written before this field existed)."""
    stop_freq: float | None = None
    """Clock frequency [Hz] the apex phases were measured at and the dash steps in place at
    before the stop (after the deceleration ramp); None: the schedule's 0 m/s frequency."""
    stop_ratio: float | None = None
    """Swing ratio of that stop gait (the hand-tuned 0 m/s ratio); the dash steps in place at it
    with the stop clock whatever its schedule, since the apex phases depend on the ratio. None
    (files without it): the schedule's 0 m/s ratio."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Provenance: policy path and hash, gait, steps, worlds, the regenerating command."""

    def __post_init__(self) -> None:
        check_stop_freq(self.stop_freq, "GaitPhases.stop_freq")
        lo, hi = RATIO_RANGE  # the clock's swing ratios (set_commands would refuse it mid-dash)
        if self.stop_ratio is not None and not lo <= self.stop_ratio <= hi:
            raise ValueError(
                f"GaitPhases.stop_ratio={self.stop_ratio}: allowed range [{lo}, {hi}] (or None)"
            )
        values = (self.start_phase, *self.apex_phase)
        if len(self.apex_phase) != 2 or not all(0.0 <= float(v) < 1.0 for v in values):
            raise ValueError(
                f"phases start={self.start_phase}, apex={self.apex_phase}: each in [0, 1)"
            )

    def save(self, path: str | Path) -> None:
        """Write as JSON, atomically."""
        atomic_write_text(path, json.dumps({"format": PHASES_FORMAT, **asdict(self)}, indent=2))

    @classmethod
    def load(cls, path: str | Path) -> GaitPhases:
        """Read a phases JSON; a missing file or field gives a clear error."""
        path = Path(path)
        if path.is_dir():
            raise FileNotFoundError(f"phases file {path} is a folder: give its phases JSON file")
        if not path.is_file():
            raise FileNotFoundError(
                f"phases file {path} is missing: make it with "
                f"`cassie-dash phases --policy POLICY --out {path}`"
            )
        raw = read_json(path, "phases file")
        if not isinstance(raw, dict) or raw.get("format") != PHASES_FORMAT:
            raise ValueError(f"{path}: not a phases file (format {PHASES_FORMAT!r})")
        for key in ("start_phase", "apex_phase"):
            if key not in raw:
                raise ValueError(f"{path}: missing field {key!r}")

        def get(key: str, parse: Any, default: Any) -> Any:  # a bad field named, no traceback
            try:
                return parse(raw[key]) if key in raw else default
            except (TypeError, ValueError, IndexError) as e:
                raise ValueError(f"{path}: field {key!r} = {raw[key]!r} ({e})") from None

        def pair(kind: type) -> Any:  # (left, right)
            def parse(v: Any) -> tuple:
                if len(v) != 2:
                    raise ValueError(f"want 2 values (left, right), got {len(v)}")
                return kind(v[0]), kind(v[1])

            return parse

        def opt(v: Any) -> float | None:
            return None if v is None else float(v)

        nan = float("nan")
        fields = dict(
            start_phase=get("start_phase", float, None),
            apex_phase=get("apex_phase", pair(float), None),
            crossing_left=get("crossing_left", float, nan),
            crossing_right=get("crossing_right", float, nan),
            n_crossings=get("n_crossings", pair(int), (0, 0)),
            n_swings=get("n_swings", pair(int), (0, 0)),
            swing_source=get("swing_source", str, "contact"),
            apex_lock=get("apex_lock", pair(float), (nan, nan)),
            stop_freq=get("stop_freq", opt, None),
            stop_ratio=get("stop_ratio", opt, None),
            meta=get("meta", dict, {}),
        )
        try:
            return cls(**fields)
        except ValueError as e:  # a value out of its range: the file named too
            raise ValueError(f"{path}: {e}") from None


def check_stop_freq(freq: float | None, name: str) -> None:
    """A stop clock frequency must be None or inside the schedule's frequency range."""
    lo, hi = FREQ_RANGE
    if freq is not None and not (lo <= freq <= hi):
        raise ValueError(f"{name}={freq} Hz: allowed range [{lo}, {hi}] (or None)")


# --- estimation (pure numpy on (T, N, ...) traces) ------------------------------------------------
def phase_lock(x: np.ndarray) -> float:
    """Mean resultant length of phases [cycles]: 1 all equal, ~0 spread uniformly; NaN if empty."""
    x = np.asarray(x, dtype=np.float64).ravel()
    if x.size == 0:
        return float("nan")
    return float(np.abs(np.exp(2j * np.pi * x).mean()))


def wrap01(x: np.ndarray | float) -> np.ndarray:
    """x mod 1 in [0, 1): `np.remainder` alone gives 1.0 for a tiny negative x (-1e-17)."""
    r = np.remainder(x, 1.0)
    return np.where(r >= 1.0, 0.0, r)


def circular_median(x: np.ndarray) -> float:
    """Median of phases [cycles] on the circle: unwrapped around the circular mean, in [0, 1)."""
    x = np.asarray(x, dtype=np.float64).ravel()
    if x.size == 0:
        return float("nan")
    ang = 2 * np.pi * x
    ref = np.arctan2(np.sin(ang).mean(), np.cos(ang).mean()) / (2 * np.pi)
    rel = np.remainder(x - ref + 0.5, 1.0) - 0.5
    return float(wrap01(ref + np.median(rel)))


def _wrap_step(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Forward phase advance from a to b [cycles], in [0, 1)."""
    return wrap01(b - a)


def grf_crossings(
    phase: np.ndarray, grf: np.ndarray, valid: np.ndarray, min_force: float
) -> tuple[np.ndarray, np.ndarray]:
    """Phases where F_L - F_R changes sign with both feet loaded (>= min_force at the crossing).

    phase (T, N), grf (T, N, 2) vertical forces, valid (T, N). Returns (left-loading,
    right-loading) crossing phases, linearly interpolated between steps."""
    d = grf[..., 0] - grf[..., 1]
    d0, d1 = d[:-1], d[1:]
    pair = valid[:-1] & valid[1:]
    rising = pair & (d0 < 0) & (d1 >= 0)
    falling = pair & (d0 > 0) & (d1 <= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.clip(d0 / (d0 - d1), 0.0, 1.0)
    s = np.nan_to_num(s)
    p = wrap01(phase[:-1] + s * _wrap_step(phase[:-1], phase[1:]))
    load = grf[:-1, :, 0] + s * (grf[1:, :, 0] - grf[:-1, :, 0])
    loaded = load >= min_force
    return p[rising & loaded], p[falling & loaded]


def swing_apexes(
    foot_phase: np.ndarray, z: np.ndarray, swinging: np.ndarray, valid: np.ndarray, min_steps: int
) -> np.ndarray:
    """Phase of the highest point of each complete swing of one foot.

    foot_phase, z, swinging, valid: (T, N). A swing is a run of swinging steps bounded on both
    sides by valid stance steps (runs cut by the window edges or a fall are dropped)."""
    T, N = z.shape
    pad = np.zeros((1, N), dtype=bool)
    sw = np.concatenate([pad, swinging & valid, pad]).T.ravel()  # (N * (T + 2),) world-major
    st = np.concatenate([pad, ~swinging & valid, pad]).T.ravel()
    zz = np.concatenate([np.zeros((1, N)), z, np.zeros((1, N))]).T.ravel()
    ph = np.concatenate([np.zeros((1, N)), foot_phase, np.zeros((1, N))]).T.ravel()
    starts = np.flatnonzero(sw[1:] & ~sw[:-1]) + 1
    ends = np.flatnonzero(sw[:-1] & ~sw[1:])  # inclusive last index
    keep = st[starts - 1] & st[ends + 1] & (ends - starts + 1 >= min_steps)
    starts, ends = starts[keep], ends[keep]
    if starts.size == 0:
        return np.zeros(0)
    seg = np.repeat(np.arange(starts.size), ends - starts + 1)
    idx = np.concatenate([np.arange(a, b + 1) for a, b in zip(starts, ends, strict=True)])
    order = np.lexsort((zz[idx], seg))
    last = np.flatnonzero(np.r_[seg[order][1:] != seg[order][:-1], True])
    k = idx[order][last]  # argmax sample of each swing
    inner = (k > starts) & (k < ends)
    km, kp = np.where(inner, k - 1, k), np.where(inner, k + 1, k)
    denom = zz[km] - 2 * zz[k] + zz[kp]
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(inner & (denom < 0), 0.5 * (zz[km] - zz[kp]) / denom, 0.0)
    dphi = 0.5 * _wrap_step(ph[km], ph[kp])
    return wrap01(ph[k] + np.clip(delta, -0.5, 0.5) * dphi)


def estimate_phases(
    phase: np.ndarray,
    grf: np.ndarray,
    foot_z: np.ndarray,
    valid: np.ndarray,
    ratio: float,
    contact_force: float = 30.0,
    min_swing_steps: int = 2,
) -> GaitPhases:
    """Start and apex phases from traces: phase (T, N) left-foot clock, grf (T, N, 2) vertical
    forces, foot_z (T, N, 2) foot heights, valid (T, N) steps to use, ratio the swing ratio."""
    phase, grf, foot_z = (np.asarray(a, dtype=np.float64) for a in (phase, grf, foot_z))
    valid = np.asarray(valid, dtype=bool)
    left, right = grf_crossings(phase, grf, valid, contact_force)
    if left.size == 0:
        raise ValueError(
            "no loaded GRF crossings found: the policy does not step in place on both feet"
        )
    foot_ph = np.stack([phase, np.remainder(phase + clock.RIGHT_OFFSET, 1.0)], axis=-1)
    unloaded = grf < contact_force
    apex = [swing_apexes(foot_ph[..., f], foot_z[..., f], unloaded[..., f], valid,
                         min_swing_steps) for f in (0, 1)]  # fmt: skip
    source = "contact"
    if min(a.size for a in apex) < MIN_SWINGS:
        source = "clock"
        window = foot_ph >= 1.0 - ratio
        apex = [swing_apexes(foot_ph[..., f], foot_z[..., f], window[..., f], valid,
                             min_swing_steps) for f in (0, 1)]  # fmt: skip
        if min(a.size for a in apex) == 0:
            raise ValueError("no complete swings found in the traces")
    return GaitPhases(
        start_phase=circular_median(left),
        apex_phase=(circular_median(apex[0]), circular_median(apex[1])),
        crossing_left=circular_median(left),
        crossing_right=circular_median(right),
        n_crossings=(int(left.size), int(right.size)),
        n_swings=(int(apex[0].size), int(apex[1].size)),
        swing_source=source,
        apex_lock=(phase_lock(apex[0]), phase_lock(apex[1])),
    )


# --- measurement ---------------------------------------------------------------------------------
@dataclass
class PhaseTraces:
    """The numpy traces the estimate came from (for the figures)."""

    phase: np.ndarray  # (T, N) left-foot clock
    grf: np.ndarray  # (T, N, 2) vertical
    foot_z: np.ndarray  # (T, N, 2)
    valid: np.ndarray  # (T, N) bool
    stop: PhaseTraces | None = None
    """The rollout at the stop clock the apex phases came from (None: these traces)."""


def _step_in_place(policy: Any, cfg: PhaseConfig, freq: float | None, progress: bool):
    """Roll the policy out at 0 m/s (hand-tuned gait, clock at `freq` if given) and estimate."""
    from cassie_dash.analysis.rollout import eval_config, rollout
    from cassie_dash.gait.schedule import HandTuned
    from cassie_dash.tasks.run import RunTask

    env = RunTask(eval_config(cfg.worlds, seed=cfg.seed, policies=[policy], nthread=cfg.nthread))
    speed = torch.zeros(cfg.worlds)
    ratio, f = HandTuned()(speed)
    f = f if freq is None else torch.full_like(f, freq)
    tr = rollout(policy, env, speed, ratio, f, cfg.steps, progress=progress)
    valid = tr.alive.numpy().copy()
    valid[: cfg.settle_steps] = False
    traces = PhaseTraces(
        phase=tr.phase.numpy(),
        grf=tr.foot_force[..., 2].numpy(),
        foot_z=tr.foot_pos[..., 2].numpy(),
        valid=valid,
    )
    fell = int(tr.fell.sum())
    try:
        est = estimate_phases(
            traces.phase, traces.grf, traces.foot_z, valid, float(ratio[0]),
            cfg.contact_force, cfg.min_swing_steps,
        )  # fmt: skip
    except ValueError as e:  # say why there was too little to measure, where it fell
        if fell:
            why = f"{fell} of {cfg.worlds} worlds fell while stepping in place"
            raise ValueError(f"{e} ({why})") from None
        raise
    gait = {"speed": 0.0, "ratio": float(ratio[0]), "freq": float(f[0])}
    return est, traces, gait, fell


def measure_phases(
    policy: Any, cfg: PhaseConfig = PhaseConfig(), progress: bool = False
) -> tuple[GaitPhases, PhaseTraces]:
    """Step in place (command 0 m/s, hand-tuned gait at 0 m/s) and estimate the phases; with
    `cfg.stop_freq` a second rollout at that clock gives the apex phases (`traces.stop`)."""
    est, traces, gait, fell = _step_in_place(policy, cfg, None, progress)
    meta: dict[str, Any] = {"gait": gait, "config": asdict(cfg), "fell_worlds": fell}
    if cfg.stop_freq is not None:
        stop, stop_tr, stop_gait, stop_fell = _step_in_place(policy, cfg, cfg.stop_freq, progress)
        traces.stop = stop_tr
        est = replace(
            est, apex_phase=stop.apex_phase, n_swings=stop.n_swings,
            swing_source=stop.swing_source, apex_lock=stop.apex_lock, stop_freq=cfg.stop_freq,
            stop_ratio=stop_gait["ratio"],
        )  # fmt: skip
        meta |= {"stop_gait": stop_gait, "fell_worlds": fell + stop_fell}
    return GaitPhases(**{**asdict(est), "meta": meta}), traces
