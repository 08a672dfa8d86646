"""Learning layer: PPO with a recurrent mirror loss on rsl_rl 5.5.1, checkpoints, policies, export.

Heavy pieces (runner, algorithm, ONNX export, bench) are imported lazily so that deployment code
importing ``Policy`` stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

from cassie_dash.learn.config import PPOConfig, TrainConfig, to_rsl_rl
from cassie_dash.learn.policy import Policy, PolicyNet, export_policy

_LAZY = {
    "Runner": "cassie_dash.learn.runner",
    "MirrorPPO": "cassie_dash.learn.mirror_ppo",
    "mirror_loss": "cassie_dash.learn.mirror_ppo",
    "export_onnx": "cassie_dash.learn.export",
    "OnnxPolicy": "cassie_dash.learn.export",
    "bench_train": "cassie_dash.learn.bench",
    "load_checkpoint": "cassie_dash.learn.checkpoint",
}

__all__ = ["PPOConfig", "Policy", "PolicyNet", "TrainConfig", "export_policy", "to_rsl_rl", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
