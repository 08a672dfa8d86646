"""Evaluation of a standing policy: from pose-library states (at a foot-apex phase, and at
random phases) the fraction of trials that reach a static stand within `reach_s` and hold it
for `hold_s` without falling; and how long the static nominal pose is held.

Static stand: both feet loaded (vertical force > `min_force`) and pelvis speed < `max_speed`.
One world per trial, batched; deterministic policy, randomization off unless `dr`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import torch

from cassie_dash.analysis.rollout import ActorPolicy
from cassie_dash.learn.interface import check_interface, policy_model
from cassie_dash.sim.randomize import RandomizationConfig
from cassie_dash.tasks.env import ACTION_CLIP_MAX, NoiseConfig
from cassie_dash.tasks.stand import StandTask, StandTaskConfig


@dataclass(frozen=True)
class StandCriteria:
    """What counts as standing still."""

    reach_s: float = 3.0
    """The stand must be reached within this time [s]."""
    hold_s: float = 5.0
    """... and then held for this long [s]."""
    max_speed: float = 0.05
    """Pelvis speed bound of a static stand [m/s]."""
    min_force: float = 20.0
    """Vertical force for a foot to count as planted [N]."""


def _cfg(n: int, dr: bool, seed: int, policy: Any = None) -> StandTaskConfig:
    base = StandTaskConfig()
    return replace(
        base,
        model=policy_model([policy] if policy is not None else [], base.model),
        num_envs=n,
        seed=seed,
        episode_steps=10_000_000,
        action_clip=ACTION_CLIP_MAX,  # the policy applies its own bound
        randomization=RandomizationConfig(enabled=dr),
        noise=NoiseConfig(enabled=dr),
    )


def run_stand_trials(
    policy: ActorPolicy,
    qpos: torch.Tensor,
    qvel: torch.Tensor,
    seconds: float,
    crit: StandCriteria = StandCriteria(),
    dr: bool = False,
    seed: int = 0,
) -> dict[str, torch.Tensor]:
    """Run one world per start state; return per-world `fell`, `held` (from some time
    `reached_at` <= reach_s on, static for >= 95 % of `hold_s`, and no fall), `reached_at`
    (the earliest such time [s], inf if none) and `up_s` (time before a fall, all of
    `seconds` without one [s])."""
    n = int(qpos.shape[0])
    env = StandTask(_cfg(n, dr, seed, policy))
    check_interface(policy, env.cfg)
    env.auto_reset = False
    env.reset()
    q = qpos.clone()
    q[:, 0:2] = 0.0
    env.sim.reset(torch.arange(n), q, qvel, env.neutral.expand(n, 10))
    env._state = env._make_state(env.sim.read())
    obs = env._observe(env._state)["policy"]
    policy.reset()
    steps = round(seconds / env.policy_dt)
    alive = torch.ones(n, dtype=torch.bool)
    static = torch.zeros(steps, n, dtype=torch.bool)
    up_steps = torch.zeros(n)
    for t in range(steps):
        with torch.no_grad():
            obs, _, _, extras = env.step(policy.act(obs))
            obs = obs["policy"]
        alive &= ~extras["terminated"]
        up_steps += alive.float()
        static[t] = static_now(env._state, alive, crit)  # the state after step t
    dt = env.policy_dt
    held, reached_at = stand_reached(static, dt, crit)
    return {"fell": ~alive, "reached_at": reached_at, "held": held & alive, "up_s": up_steps * dt}


def stand_reached(
    static: torch.Tensor, dt: float, crit: StandCriteria
) -> tuple[torch.Tensor, torch.Tensor]:
    """(T, N) static flags, `static[t]` of the state after policy step t (time (t + 1) dt) ->
    (held (N,), reached_at (N,) [s], inf where not held): the earliest time <= reach_s from
    which the stand is held (`held_within`)."""
    reach_steps, hold_steps = round(crit.reach_s / dt), round(crit.hold_s / dt)
    held, first = held_within(static, reach_steps, hold_steps)
    at = torch.where(held, (first + 1).float() * dt, torch.full(held.shape, float("inf")))
    return held, at


def static_now(st: Any, alive: torch.Tensor, crit: StandCriteria) -> torch.Tensor:
    """(N,) standing still at this step: both feet loaded, the pelvis slow, not fallen."""
    planted = (st.foot_force[..., 2] > crit.min_force).all(-1)
    still = st.base_vel_h.norm(dim=-1) < crit.max_speed
    return planted & still & alive


def left_clock_apexes(apex_phase: tuple[float, float]) -> tuple[float, float]:
    """The left foot's clock phases at each foot's apex: a pose library records the left clock,
    and the phases file gives each foot's apex in that foot's own clock (right = left + 0.5)."""
    return apex_phase[0], (apex_phase[1] - 0.5) % 1.0


def held_within(
    static: torch.Tensor, reach_steps: int, hold_steps: int, frac: float = 0.95
) -> tuple[torch.Tensor, torch.Tensor]:
    """(T, N) static flags -> (held (N,), first start step (N,), -1 if none): held if some start
    t0 < reach_steps begins a window of hold_steps that is static for >= frac of its steps.

    `static[t]` is the state after step t, at time (t + 1) dt: a window from t0 is reached at
    (t0 + 1) dt, within reach_steps steps for t0 <= reach_steps - 1 (none for reach_steps 0:
    the start state itself is not in the trace)."""
    steps, n = static.shape
    if steps < hold_steps:
        raise ValueError(f"{steps} steps are fewer than the hold window of {hold_steps}")
    cs = torch.cat([torch.zeros(1, n), static.float().cumsum(0)])  # (T + 1, N)
    t0 = torch.arange(0, min(reach_steps - 1, steps - hold_steps) + 1)
    if t0.numel() == 0:
        return torch.zeros(n, dtype=torch.bool), torch.full((n,), -1)
    window = cs[t0 + hold_steps] - cs[t0]  # static steps in [t0, t0 + hold)
    ok = window >= frac * hold_steps
    held = ok.any(0)
    return held, torch.where(held, ok.float().argmax(0), torch.full((n,), -1))


def select_starts(
    lib: dict[str, torch.Tensor],
    apex_phases: tuple[float, float] | None,
    n: int,
    g: torch.Generator,
    width: float = 0.03,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Library indices of `n` apex-phase states and `n` random states (no apex states if
    `apex_phases` is None; a library without phases cannot give them)."""
    k = lib["qpos"].shape[0]
    rand_idx = torch.randint(0, k, (n,), generator=g)
    if apex_phases is None:
        return rand_idx[:0], rand_idx
    if "phase" not in lib:
        raise ValueError("the pose library records no phase per state: no apex starts")
    ph = lib["phase"]
    near = torch.zeros(k, dtype=torch.bool)
    for a in apex_phases:
        d = torch.remainder(ph - a + 0.5, 1.0) - 0.5
        near |= d.abs() < width
    pool = torch.nonzero(near).squeeze(-1)
    if pool.numel() == 0:
        raise ValueError(f"no library state within {width} of the apex phases {apex_phases}")
    apex_idx = pool[torch.randint(0, pool.numel(), (n,), generator=g)]
    return apex_idx, rand_idx
