"""The reward manager: weights, kernels, per-term logging and the NaN guard, in one place.

reward = sum_i w_i * exp(-s_i * q_i), with q_i >= 0 the cost of term i and sum_i w_i = 1, so
every reward lies in [0, 1]. A non-finite kernel is replaced by 0 and counted; the counter
must stay 0 (the tests check it), and NaN never reaches the learner.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

from cassie_dash.tasks.state import TaskState

CostFn = Callable[[TaskState], torch.Tensor]


@dataclass(frozen=True)
class TermWeight:
    """Weight and kernel scale of one reward term."""

    weight: float
    """Share of the reward [-]; the manager normalizes all weights to sum to 1."""
    scale: float
    """Kernel scale s in exp(-s q) [1/unit of the cost]."""


class RewardManager:
    """Evaluates named cost terms and combines them into one bounded reward."""

    def __init__(self, terms: dict[str, CostFn], weights: dict[str, TermWeight]):
        unknown = sorted(set(weights) - set(terms))
        if unknown:
            raise ValueError(f"unknown reward term(s) {unknown}; known terms: {sorted(terms)}")
        for name, tw in weights.items():
            if not (0 <= tw.weight < math.inf and 0 <= tw.scale < math.inf):  # NaN fails too
                raise ValueError(
                    f"reward term {name!r}: weight and scale must be finite and >= 0, got {tw}"
                )
        active = {k: v for k, v in weights.items() if v.weight > 0}
        total = sum(v.weight for v in active.values())
        if total <= 0:
            raise ValueError("reward weights: at least one term needs a positive weight")
        self.names = list(active)
        self.fns = [terms[k] for k in self.names]
        self.weights = torch.tensor([active[k].weight / total for k in self.names])
        self.scales = torch.tensor([active[k].scale for k in self.names])
        self.nonfinite_count = 0

    def compute(self, st: TaskState) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """(N,) reward in [0, 1] and a log of each term's mean weighted kernel and raw cost."""
        costs = torch.stack([fn(st) for fn in self.fns], dim=-1)  # (N, T)
        if self.scales.device != costs.device:
            self.scales, self.weights = self.scales.to(costs.device), self.weights.to(costs.device)
        kernels = torch.exp(-self.scales * costs)
        bad = ~torch.isfinite(kernels)
        if bad.any():
            self.nonfinite_count += int(bad.sum())
            kernels = torch.where(bad, torch.zeros_like(kernels), kernels)
        weighted = kernels * self.weights
        reward = weighted.sum(-1)
        log: dict[str, torch.Tensor] = {}
        means = weighted.mean(0)
        cost_means = torch.nan_to_num(costs, nan=0.0, posinf=0.0).mean(0)
        for i, name in enumerate(self.names):
            log[f"/reward/{name}"] = means[i]
            log[f"/cost/{name}"] = cost_means[i]
        return reward, log
