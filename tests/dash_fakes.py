"""Scripted stand-ins for the dash layer's tests: an environment whose pelvis moves at the
speed command under the running policy and stands under the standing policy, and constant
policies that record their reset masks."""

from __future__ import annotations

from types import SimpleNamespace

import torch

from cassie_dash.dash.controller import EVENTS, DashConfig, DashController
from cassie_dash.dash.phases import GaitPhases

DT = 0.025
CFG = DashConfig(
    speed=2.0, distance=1.0, stand_s=0.25, accel_s=0.25, decel_s=0.25, settle_s=0.1,
    neg_min_s=0.2, hold_s=0.25, max_race_s=5.0,
)  # fmt: skip
PHASES = GaitPhases(start_phase=0.3, apex_phase=(0.8, 0.8))


class FakeEnv:
    """Scripted stand-in for RunTask: the pelvis moves at the speed command while the running
    policy acts (action 1), stands still with both feet loaded under the standing policy
    (action 0); the clock advances by freq * dt; `fall_at` world -> step makes it terminate."""

    def __init__(self, n: int, fall_at: dict[int, int] | None = None):
        self.num_envs, self.policy_dt = n, DT
        self.phase = torch.zeros(n)
        self.speed_cmd, self.freq, self.ratio = torch.zeros(n), torch.ones(n), torch.zeros(n)
        self.fall_at = fall_at or {}
        self.k = 0
        self.auto_reset = True
        self._state = SimpleNamespace(
            base_pos=torch.zeros(n, 3),
            base_vel_h=torch.zeros(n, 3),
            foot_pos=torch.zeros(n, 2, 3),
            foot_force=torch.zeros(n, 2, 3),
        )
        self.log: list[dict[str, torch.Tensor]] = []

    def place(self, x0: float) -> None:
        self._state.base_pos[:, 0] = x0
        self._state.base_pos[:, 2] = 1.0
        self._state.foot_pos[:, :, 0] = x0

    def set_commands(self, speed, ratio, freq) -> None:
        self.speed_cmd, self.freq, self.ratio = speed.clone(), freq.clone(), ratio.clone()

    def get_observations(self) -> dict[str, torch.Tensor]:
        return {"policy": torch.zeros(self.num_envs, 40)}

    def step(self, action: torch.Tensor):
        run = action[:, 0] > 0.5
        self.log.append(
            {
                "phase": self.phase.clone(),
                "cmd": self.speed_cmd.clone(),
                "freq": self.freq,
                "ratio": self.ratio,
                "run": run,
            }
        )
        v = torch.where(run, self.speed_cmd, torch.zeros_like(self.speed_cmd))
        st = self._state
        st.base_pos[:, 0] += v * DT
        st.base_vel_h[:, 0] = v
        st.foot_pos[:, :, 0] = st.base_pos[:, 0:1]
        st.foot_force[:, :, 2] = torch.where(run, 0.0, 150.0)[:, None]
        self.phase = torch.remainder(self.phase + self.freq * DT, 1.0)
        term = torch.tensor([self.k >= self.fall_at.get(i, 10**9) for i in range(self.num_envs)])
        self.k += 1
        return None, torch.zeros(self.num_envs), term, {"terminated": term}


class FakePolicy:
    """Constant action `value`; records reset masks and observation widths."""

    def __init__(self, value: float):
        self.value = value
        self.resets: list[torch.Tensor | None] = []
        self.obs_dims: set[int] = set()

    def reset(self, mask: torch.Tensor | None = None) -> None:
        self.resets.append(None if mask is None else mask.clone())

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        self.obs_dims.add(int(obs.shape[1]))
        return torch.full((obs.shape[0], 10), self.value)


def fake_controller(env, cfg=CFG, run=None, stand=None, phases=PHASES, **kw) -> DashController:
    """A controller over a fake env that starts each world where `env.place` puts it, with
    fake policies (run: a constant 1, stand: 0) unless given."""
    run, stand = run or FakePolicy(1.0), stand or FakePolicy(0.0)
    return DashController(env, run, stand, phases, cfg, place_start=lambda e, x: e.place(x), **kw)


def run_fake(strategies, cfg=CFG, fall_at=None, run_value=1.0, phases=PHASES):
    env = FakeEnv(len(strategies), fall_at)
    run, stand = FakePolicy(run_value), FakePolicy(0.0)
    ctrl = fake_controller(env, cfg, run, stand, phases, strategies=strategies)
    return ctrl.run(), env, run, stand


def ev(out, name: str) -> torch.Tensor:
    return out.times[:, EVENTS.index(name)]
