"""Gait events and per-stride mechanics from vertical foot-force traces (numpy, per world).

Each foot's vertical floor force is thresholded with hysteresis (contact starts when it rises
above `force_on`, ends when it falls below `force_off`); gaps shorter than `min_gap_s` between
two contacts are filled (a bounce or double contact) and contacts shorter than `min_contact_s`
are dropped (a scuff). A stride runs from one touchdown of a foot to its next; a step from a
touchdown of one foot to the next touchdown of the other. Strides and steps whose duration is
off their median by more than `stride_tolerance` are dropped (a missed contact makes a
double-length stride), as are steps ending where the other foot made no touchdown in between.

Per stride: stride time and length (displacement of the foot between its touchdowns), contact
(stance) time, swing time, mean vertical force during contact F; GRF_eff = (F - W) / W with W
the body weight; effective impulse = GRF_eff x contact time [BW s]. Per step: aerial time (both
feet off the ground). Per world: the means over its valid strides (both feet) and steps;
stride frequency = 1 / mean stride time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cassie_dash.checks import check_ranges
from cassie_dash.model.constants import JOINT_TORQUE_LIMIT, NOLOAD_SPEED_JOINT, TOTAL_MASS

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
        checks = {
            "min_contact_s": (self.min_contact_s, 0.0, 10.0),
            "min_gap_s": (self.min_gap_s, 0.0, 10.0),
            "stride_tolerance": (self.stride_tolerance, 0.0, 10.0),
        }
        check_ranges("EventConfig", checks, open_low=("stride_tolerance",))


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


def torque_available(torque: np.ndarray, motor_vel: np.ndarray) -> np.ndarray:
    """(..., 10) joint-side torque limit at the given speeds, as the model's DC-motor drive
    delivers it: motoring (torque and speed of one sign) 2 tmax (1 - |w| / w0) capped at tmax
    and floored at 0; braking the full tmax (`model/mjcf.py`)."""
    tmax = np.asarray(JOINT_TORQUE_LIMIT)
    motoring = np.clip(2.0 * tmax * (1.0 - np.abs(motor_vel) / NOLOAD_SPEED_JOINT), 0.0, tmax)
    return np.where(torque * motor_vel > 0.0, motoring, tmax)


def saturation(
    torque: np.ndarray, alive: np.ndarray, frac: float, motor_vel: np.ndarray | None = None
) -> np.ndarray:
    """(T, N, 10) torques, (T, N) alive -> (N, 10) fraction of alive samples at the limit:
    the static limit, or with `motor_vel` (T, N, 10) the speed-dependent one."""
    if motor_vel is None:
        lim = np.asarray(JOINT_TORQUE_LIMIT)
    else:
        lim = torque_available(torque, motor_vel)
    at = np.abs(torque) >= frac * lim
    a = np.asarray(alive, dtype=float)[..., None]
    return (at * a).sum(0) / np.maximum(a.sum(0), 1.0)
