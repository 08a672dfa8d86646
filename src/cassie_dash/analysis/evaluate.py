"""Evaluation of a running policy: per commanded speed, the mean forward speed after a settle,
its error, the fall fraction, and the cost of transport. One world per (speed, episode).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import torch

from cassie_dash.analysis.batch import substeps_for
from cassie_dash.analysis.rollout import (
    ActorPolicy,
    Trace,
    cost_of_transport,
    eval_config,
    rollout,
)
from cassie_dash.checks import check_ranges
from cassie_dash.gait import clock
from cassie_dash.gait.schedule import GaitSchedule, HandTuned
from cassie_dash.model.mjcf import ModelConfig
from cassie_dash.sim.randomize import RandomizationConfig
from cassie_dash.tasks.env import POLICY_DT
from cassie_dash.tasks.run import RunTask
from cassie_dash.tasks.state import CONTACT_N


@dataclass(frozen=True)
class SpeedResult:
    """One row of the evaluation table."""

    command: float
    mean_speed: float
    """Mean forward speed over the alive steps after the settle [m/s] (NaN if none)."""
    error: float
    """|mean_speed - command| [m/s]."""
    fell_fraction: float
    cot: float
    """Cost of transport of the worlds that did not fall (NaN at under 0.5 m covered, e.g. at
    0 m/s: `rollout.cost_of_transport`)."""
    lateral_drift: float
    """Mean |y| at the end of the worlds that did not fall [m] (NaN if all fell): where a
    fallen robot lies says nothing of how straight the others ran."""
    clock_agreement: float
    """Fraction of feet and alive steps after the settle where a foot's contact matches the
    clock's stance (NaN if every world fell before the settle)."""
    clock_chance: float
    """The agreement a foot loaded as often but at random times would reach: s p + (1 - s)
    (1 - p) for the clock's stance fraction s and the loaded fraction p (0.5 when either is
    one half)."""


@dataclass
class Evaluation:
    """An evaluation's table and what produced it (for videos and further analysis)."""

    rows: list[SpeedResult]
    trace: Trace
    """The rollout: world i * episodes + e is speed i's episode e."""
    env: RunTask
    ratio: torch.Tensor
    """(N,) swing ratio per world, offsets applied."""
    freq: torch.Tensor
    """(N,) stride frequency per world [Hz]."""
    world_speed: torch.Tensor
    """(N,) each world's mean forward speed over its alive steps after the settle [m/s]."""
    world_agreement: torch.Tensor
    """(N,) each world's clock agreement (the rows average these over episodes)."""


def clock_stance(tr: Trace, ratio: torch.Tensor) -> torch.Tensor:
    """(T, N, 2) bool [left, right]: the clock puts the foot in stance (indicator > 0.5) at
    each step of the trace, for the worlds' swing ratios (N,)."""
    t, n = tr.phase.shape
    swing = clock.swing_indicator(clock.foot_phases(tr.phase.flatten()), ratio.repeat(t)[:, None])
    return swing.reshape(t, n, 2) < 0.5


def loaded(tr: Trace) -> torch.Tensor:
    """(T, N, 2) bool [left, right]: the foot carries more than `CONTACT_N`."""
    return tr.foot_force[..., 2] > CONTACT_N


def evaluate_run(policy: ActorPolicy, speeds: list[float], **kw: Any) -> list[SpeedResult]:
    """The table of `run_evaluation` (the same keyword arguments)."""
    return run_evaluation(policy, speeds, **kw).rows


def run_evaluation(
    policy: ActorPolicy,
    speeds: list[float],
    seconds: float = 10.0,
    settle_s: float = 3.0,
    ramp_s: float = 2.0,
    episodes: int = 1,
    dr: bool = False,
    randomization: RandomizationConfig | None = None,
    schedule: GaitSchedule | None = None,
    ratio_delta: float = 0.0,
    freq_delta: float = 0.0,
    physics_dt: float = 0.0005,
    seed: int = 0,
    nthread: int = 2,
    progress: bool = False,
    record_qpos: Sequence[int] = (),
) -> Evaluation:
    """Evaluate at each speed (episodes worlds each); the mean speed is over (settle, end].
    With `dr`, `randomization` (default: the training's ranges) sets what is drawn; the
    worlds in `record_qpos` keep their full qpos in the trace (`first_episodes`)."""
    if not speeds:
        raise ValueError("speeds: need at least one speed")
    bad = [v for v in speeds if not 0.0 <= v <= 6.0]
    if bad:
        raise ValueError(f"speeds {bad}: allowed range [0, 6] m/s")
    check_ranges("eval", {"episodes": (episodes, 1, 100_000), "settle_s": (settle_s, 0, 3600)})
    check_ranges("eval", {"ramp_s": (ramp_s, 0, 3600), "seconds": (seconds, 0, 36_000)})
    if round(seconds / POLICY_DT) <= round(settle_s / POLICY_DT):  # at least one step to mean
        raise ValueError(
            f"seconds={seconds}: must exceed the {settle_s} s settle left out of the mean by "
            f"at least one {POLICY_DT * 1000:g} ms policy step (--seconds, --settle)"
        )
    substeps = substeps_for(physics_dt)  # 25 ms must be a whole number of physics steps
    schedule = schedule or HandTuned()
    cmd = torch.tensor(speeds, dtype=torch.float32).repeat_interleave(episodes)
    n = int(cmd.numel())
    model = ModelConfig(timestep=physics_dt)
    rc = replace(randomization or RandomizationConfig(), enabled=dr)
    env = RunTask(
        eval_config(
            n,
            dr=dr,
            seed=seed,
            policies=[policy],
            nthread=nthread,
            substeps=substeps,
            model=model,
            randomization=rc,
        )
    )
    ratio, freq = schedule(cmd)
    ratio = (ratio + ratio_delta).clamp(*env.cfg.ratio_range)
    freq = (freq + freq_delta).clamp(*env.cfg.freq_range)
    steps = round(seconds / env.policy_dt)
    tr = rollout(
        policy, env, cmd, ratio, freq, steps, ramp_s=ramp_s, progress=progress,
        record_qpos=record_qpos,
    )  # fmt: skip
    start = round(settle_s / env.policy_dt)
    # mean forward speed over each world's alive steps after the settle (NaN if none)
    alive = tr.alive[start:].float()
    vx = (tr.base_vel[start:, :, 0] * alive).sum(0) / alive.sum(0)
    cot = cost_of_transport(tr, start)
    stance, load = clock_stance(tr, ratio)[start:], loaded(tr)[start:]  # (T', N, 2)
    up = alive[..., None]  # a fallen robot's feet follow no clock
    agree = ((stance == load).float() * up).sum(0).mean(-1) / alive.sum(0)
    s_frac, p_frac = ((x.float() * up).sum(0) / up.sum(0) for x in (stance, load))
    chance = (s_frac * p_frac + (1 - s_frac) * (1 - p_frac)).mean(-1)
    rows = []
    for i, v in enumerate(speeds):
        sl = slice(i * episodes, (i + 1) * episodes)
        ok = ~tr.fell[sl]
        mean_speed = float(vx[sl].nanmean())
        rows.append(
            SpeedResult(
                command=float(v),
                mean_speed=mean_speed,
                error=abs(mean_speed - v),
                fell_fraction=float(tr.fell[sl].float().mean()),
                cot=float(cot[sl][ok].nanmean()) if ok.any() else float("nan"),
                lateral_drift=float(tr.base_pos[-1, sl, 1][ok].abs().mean())
                if ok.any()
                else float("nan"),
                clock_agreement=float(agree[sl].nanmean()),
                clock_chance=float(chance[sl].nanmean()),
            )
        )
    return Evaluation(rows, tr, env, ratio, freq, vx, agree)


def first_episodes(n_speeds: int, episodes: int) -> list[int]:
    """The world of each speed's first episode."""
    return [i * episodes for i in range(n_speeds)]


def as_dicts(rows: list[SpeedResult]) -> list[dict]:
    """Rows as JSON-able dicts (rounded; NaN -> None, so the JSON stays valid)."""

    def clean(v: object) -> object:
        if isinstance(v, float):
            return None if math.isnan(v) else round(v, 4)
        return v

    return [{k: clean(v) for k, v in asdict(r).items()} for r in rows]
