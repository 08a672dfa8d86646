"""`collect_poses`: the standing task's start library from the running policy's rollouts."""

from __future__ import annotations

from pathlib import Path

import torch

from cassie_dash.dash.poses import PoseConfig, collect_poses
from cassie_dash.gait.schedule import HandTuned
from cassie_dash.learn.policy import Policy


class KnockOver:
    """The shipped running policy for even worlds; odd worlds throw every joint to the clip
    and fall."""

    def __init__(self) -> None:
        self.policy = Policy.load(Path(__file__).resolve().parents[1] / "policies" / "run")
        self.meta = self.policy.meta

    def reset(self, mask=None) -> None:
        self.policy.reset(mask)

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        a = self.policy.act(obs)
        a[1::2] = 3.0
        return a


def test_the_library_keeps_standing_worlds_only_at_the_stop_clock() -> None:
    cfg = PoseConfig(commands=(0.0, 0.5), repeats=2, steps=60, settle_steps=20, every=10,
                     stop_freq=2.5, nthread=1)  # fmt: skip
    lib = collect_poses(KnockOver(), cfg)
    # worlds 0 and 2 (0 and 0.5 m/s) stay up; 1 and 3 fall before the first sample at 20
    assert lib["qpos"].shape[0] == 2 * 4
    assert (lib["qpos"][:, 2] > 0.65).all()  # no pose of a fallen robot
    assert sorted(set(lib["command"].tolist())) == [0.0, 0.5]
    at_zero = lib["command"] == 0.0
    assert (lib["freq"][at_zero] == 2.5).all()  # 0 m/s steps at the stop clock
    f_half = float(HandTuned()(torch.tensor([0.5]))[1])
    assert abs(float(lib["freq"][~at_zero][0]) - f_half) < 1e-6
