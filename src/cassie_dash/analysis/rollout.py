"""Deterministic batched rollouts of a running policy with pinned commands, recorded per step.

Evaluation, the gait search and the mechanics study all run this: one world per (speed, gait)
combination, no time-outs, no auto-reset; a world that falls is frozen as fallen (its later
records are masked by `alive`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import torch
from rich.progress import Progress

from cassie_dash.learn.interface import check_interface, policy_model
from cassie_dash.model.constants import TOTAL_MASS
from cassie_dash.sim.randomize import RandomizationConfig
from cassie_dash.tasks.env import ACTION_CLIP_MAX, NoiseConfig
from cassie_dash.tasks.run import RunTask, RunTaskConfig


class ActorPolicy(Protocol):
    """What a rollout needs of a policy (cassie_dash.learn.policy.Policy satisfies it)."""

    def reset(self, mask: torch.Tensor | None = None) -> None: ...

    def act(self, obs: torch.Tensor) -> torch.Tensor: ...


@dataclass
class Trace:
    """Per-step records, (T, N, ...) tensors, and per-world fall information."""

    base_pos: torch.Tensor  # (T, N, 3)
    base_vel: torch.Tensor  # (T, N, 3) heading frame
    foot_pos: torch.Tensor  # (T, N, 2, 3)
    foot_force: torch.Tensor  # (T, N, 2, 3)
    torque: torch.Tensor  # (T, N, 10) joint side
    motor_vel: torch.Tensor  # (T, N, 10)
    action: torch.Tensor  # (T, N, 10) PD-target offsets the env applied (after its clip)
    phase: torch.Tensor  # (T, N)
    speed_cmd: torch.Tensor  # (T, N)
    alive: torch.Tensor  # (T, N) bool: not fallen at that step
    fell: torch.Tensor  # (N,) bool
    dt: float  # policy step [s]
    qpos: torch.Tensor | None = None  # (T, K, nq) of the worlds `rollout(record_qpos=...)` named

    @property
    def steps(self) -> int:
        return int(self.base_pos.shape[0])


def eval_config(
    n: int,
    dr: bool = False,
    seed: int = 0,
    policies: Sequence[Any] | Mapping[str, Any] = (),
    **overrides,
) -> RunTaskConfig:
    """A running-task config for measurement: no noise, no curriculum, no time limit;
    randomization only if `dr`; the widest action clip (the policy applies its own); the PD
    interface of `policies` (`policy_model`)."""
    cfg = RunTaskConfig(
        num_envs=n,
        seed=seed,
        episode_steps=10_000_000,
        curriculum=False,
        init_speed_prob=0.0,
        action_clip=ACTION_CLIP_MAX,
        randomization=RandomizationConfig(enabled=dr),
        noise=NoiseConfig(enabled=dr),
    )
    cfg = replace(cfg, **overrides)
    return replace(cfg, model=policy_model(policies, cfg.model)) if policies else cfg


def rollout(
    policy: ActorPolicy,
    env: RunTask,
    speed: torch.Tensor,
    ratio: torch.Tensor,
    freq: torch.Tensor,
    steps: int,
    ramp_s: float = 0.0,
    speed_fn: Callable[[int], torch.Tensor] | None = None,
    progress: bool = False,
    record_qpos: Sequence[int] = (),
) -> Trace:
    """Run `steps` policy steps from the env's reset state with commands pinned per world.

    The speed command ramps linearly from 0 to `speed` over `ramp_s` seconds (or follows
    `speed_fn(step)` if given); ratio and freq stay fixed. The full qpos of the worlds in
    `record_qpos` is kept too (for a video)."""
    check_interface(policy, env.cfg)
    n = env.num_envs
    env.auto_reset = False
    env.set_commands(speed * 0 if ramp_s > 0 else speed, ratio, freq)
    env.reset()
    policy.reset()
    skip = ("dt", "fell", "qpos")
    recs: dict[str, list[torch.Tensor]] = {k: [] for k in Trace.__annotations__ if k not in skip}
    kept = torch.as_tensor(list(record_qpos), dtype=torch.long)
    qpos: list[torch.Tensor] = []
    alive = torch.ones(n, dtype=torch.bool)
    ramp_steps = max(1, round(ramp_s / env.policy_dt))
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task("rollout", total=steps)
        for t in range(steps):
            if speed_fn is not None:
                cmd = speed_fn(t)
            elif ramp_s > 0:
                cmd = speed * min(1.0, (t + 1) / ramp_steps)
            else:
                cmd = speed
            env.set_commands(cmd, ratio, freq)
            obs = env.get_observations()["policy"]
            with torch.no_grad():
                action = policy.act(obs)
            _, _, _, extras = env.step(action)
            alive &= ~extras["terminated"]
            st = env._state
            recs["base_pos"].append(st.base_pos.clone())
            recs["base_vel"].append(st.base_vel_h.clone())
            recs["foot_pos"].append(st.foot_pos.clone())
            recs["foot_force"].append(st.foot_force.clone())
            recs["torque"].append(st.torque.clone())
            recs["motor_vel"].append(st.motor_vel.clone())
            recs["action"].append(env.action.clone())
            recs["phase"].append(env.phase.clone())
            recs["speed_cmd"].append(env.speed_cmd.clone())
            recs["alive"].append(alive.clone())
            if kept.numel():
                qpos.append(env.sim.read().qpos[kept].clone())
            bar.advance(task)
    out = {k: torch.stack(v) for k, v in recs.items()}
    kept_qpos = torch.stack(qpos) if qpos else None
    return Trace(**out, fell=~alive, dt=env.policy_dt, qpos=kept_qpos)


COT_MIN_DISTANCE = 0.5
"""Below this forward distance [m] the cost of transport is undefined (NaN): stepping in place
does work over no distance, and a few cm of drift would make it any number."""


def cost_of_transport(tr: Trace, start: int) -> torch.Tensor:
    """(N,) positive mechanical work of the motors / (m g distance) over steps [start, T);
    NaN where the distance is under `COT_MIN_DISTANCE`.

    Power is sampled once per policy step (the last physics substep's torque and speed)."""
    power = (tr.torque * tr.motor_vel).clamp(min=0.0).sum(-1)[start:]  # (T', N)
    work = power.sum(0) * tr.dt
    # base_pos[t] is recorded after step t: steps [start, T) go from base_pos[start - 1]
    dist = tr.base_pos[-1, :, 0] - tr.base_pos[max(start - 1, 0), :, 0]
    cot = work / (TOTAL_MASS * 9.81 * dist.clamp(min=COT_MIN_DISTANCE))
    return torch.where(dist >= COT_MIN_DISTANCE, cot, torch.nan)
