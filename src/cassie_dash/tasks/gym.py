"""Single-world Gymnasium view of a registered task (`CassieRun-v0`).

The batched task with one world and auto-reset off: `step` reports `terminated` (a fall) and
`truncated` (the time limit) separately, and `reset(seed=...)` reseeds the task's generator.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from cassie_dash.tasks import registry


class CassieGym(gym.Env):
    """One Cassie world; observation = the actor group, float32."""

    metadata = {"render_modes": []}

    def __init__(self, task: str = "run", **cfg_overrides: Any):
        spec = registry.get(task)
        cfg = replace(spec.config_cls(), num_envs=1, nthread=1, **cfg_overrides)
        self.task = spec.task_cls(cfg)
        self.task.auto_reset = False
        dim = self.task.obs_dim
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        clip = cfg.action_clip
        self.action_space = gym.spaces.Box(-clip, clip, (10,), np.float32)

    def _obs(self) -> np.ndarray:
        return self.task.get_observations()["policy"][0].numpy().astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.task.gen.manual_seed(seed)
        self.task.reset()
        return self._obs(), {}

    def step(self, action):
        a = torch.as_tensor(np.asarray(action, dtype=np.float32)).reshape(1, 10)
        _, rew, _, extras = self.task.step(a)
        terminated = bool(extras["terminated"][0])
        truncated = bool(extras["time_outs"][0])
        return self._obs(), float(rew[0]), terminated, truncated, {}


gym.register(
    id="CassieRun-v0", entry_point="cassie_dash.tasks.gym:CassieGym", kwargs={"task": "run"}
)
