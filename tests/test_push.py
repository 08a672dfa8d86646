"""Random pushes: the backend kick, the countdown, and that a disabled push changes nothing."""

from __future__ import annotations

import pytest
import torch

from cassie_dash.sim.cpu import CpuSim
from cassie_dash.tasks.push import PushConfig, Pusher
from cassie_dash.tasks.run import RunTask, RunTaskConfig


def test_backend_push_adds_to_base_velocity_of_the_given_worlds() -> None:
    sim = CpuSim(3, 1)
    before = sim.read().qvel.clone()
    dv = torch.tensor([[0.5, -0.25, 0.0]])
    sim.push(torch.tensor([1]), dv)
    after = sim.read().qvel
    assert torch.allclose(after[1, :3], before[1, :3] + dv[0])
    assert torch.equal(after[[0, 2]], before[[0, 2]])
    assert torch.equal(after[1, 3:], before[1, 3:])


def test_pusher_countdown_matches_a_plain_loop() -> None:
    cfg = PushConfig(speed=0.7, interval_s=(0.1, 0.3))
    dt, n, steps = 0.025, 5, 60
    p = Pusher(cfg, n, dt, torch.Generator().manual_seed(3))
    p.reset(torch.arange(n))
    # oracle: each world kicked exactly when its own countdown reaches zero
    g = torch.Generator().manual_seed(3)
    lo, hi = cfg.interval_s
    left = ((lo + (hi - lo) * torch.rand(n, generator=g)) / dt).tolist()
    for _ in range(steps):
        kick = p.step()
        left = [c - 1.0 for c in left]
        due = [i for i in range(n) if left[i] <= 0]
        got = [] if kick is None else kick[0].tolist()
        assert got == due
        if due:
            new = (lo + (hi - lo) * torch.rand(len(due), generator=g)) / dt
            dv = cfg.speed * (2 * torch.rand(len(due), 2, generator=g) - 1)
            for j, i in enumerate(due):
                left[i] = new[j].item()
            assert kick is not None
            assert torch.allclose(kick[1][:, :2], dv) and (kick[1][:, 2] == 0).all()
            assert (kick[1].abs() <= cfg.speed).all()


def test_a_disabled_pusher_draws_no_random_numbers() -> None:
    """Off, the pusher neither kicks nor draws from the env's generator (an unpushed run's
    random streams stay as they were)."""
    g = torch.Generator().manual_seed(0)
    before = g.get_state()
    p = Pusher(PushConfig(), 4, 0.025, g)
    p.reset(torch.arange(4))
    assert all(p.step() is None for _ in range(5))
    assert torch.equal(g.get_state(), before)


def test_a_fixed_interval_kicks_every_that_many_policy_steps() -> None:
    """0.25 s at 25 ms: a kick on steps 10, 20, 30 (the step the countdown runs out)."""
    p = Pusher(PushConfig(speed=0.5, interval_s=(0.25, 0.25)), 2, 0.025, torch.Generator())
    p.reset(torch.arange(2))
    kicked = [k for k in range(1, 31) if p.step() is not None]
    assert kicked == [10, 20, 30]


def test_disabled_push_changes_nothing_and_enabled_push_kicks() -> None:
    def run(push: PushConfig) -> torch.Tensor:
        env = RunTask(RunTaskConfig(num_envs=4, nthread=1, seed=1, push=push))
        for _ in range(12):
            env.step(torch.zeros(4, 10))
        return env.sim.read().qvel

    base = run(PushConfig())
    assert torch.equal(base, run(PushConfig(speed=0.0, interval_s=(0.1, 0.1))))
    pushed = run(PushConfig(speed=1.0, interval_s=(0.1, 0.2)))
    assert not torch.allclose(pushed[:, :2], base[:, :2], atol=1e-3)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"speed": -0.1}, "speed=-0.1"),
        ({"speed": 3.5}, "speed=3.5"),
        ({"interval_s": (0.0, 1.0)}, "interval_s"),
        ({"interval_s": (2.0, 1.0)}, "interval_s"),
    ],
)
def test_bad_push_config_is_rejected(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PushConfig(**kw)
