"""Gait clock: phase, and smooth swing/stance indicators per foot. Pure batched functions.

Phase `phi` in [0, 1) counts gait cycles and advances by `freq * dt`; the right foot runs half a
cycle behind the left. Each foot is in stance first, then swings for phi in [1 - ratio, 1).
The indicators use von Mises CDF edges (PRIOR_ART §3), approximated in closed form by a
logistic of the wrapped angle: smooth, exact 0/1 away from the edges, and cheap on a batch.
"""

from __future__ import annotations

import math

import torch

RIGHT_OFFSET = 0.5
"""Phase offset of the right foot [cycles]."""


def advance(phase: torch.Tensor, freq: torch.Tensor, dt: float) -> torch.Tensor:
    """Next phase: (phase + freq dt) mod 1."""
    return torch.remainder(phase + freq * dt, 1.0)


def foot_phases(phase: torch.Tensor) -> torch.Tensor:
    """(N,) -> (N, 2) per-foot phases [left, right]."""
    return torch.stack([phase, torch.remainder(phase + RIGHT_OFFSET, 1.0)], dim=-1)


def _scale(kappa: float) -> float:
    """Logistic scale [cycles] with the angular std of a von Mises of concentration kappa.

    The von Mises CDF with concentration kappa has angular std ~ 1/sqrt(kappa) rad; a logistic
    with the same std (scale s = std * sqrt(3) / pi) stands in for it, in closed form.
    """
    std_cycles = 1.0 / math.sqrt(kappa) / (2 * math.pi)
    return std_cycles * math.sqrt(3.0) / math.pi


def swing_indicator(phi: torch.Tensor, ratio: torch.Tensor, kappa: float = 100.0) -> torch.Tensor:
    """~1 during swing (phi in [1 - ratio, 1)), ~0 in stance; 0.5 on the edges.

    phi in [0, 1). The box [1 - ratio, 1) is summed with its copies one cycle earlier and
    one later, so the indicator is continuous across the wrap at phi = 0 and averages to
    `ratio` over a cycle at any kappa (the copies two cycles away add < 1e-9 for kappa >= 4).
    Shapes broadcast, e.g. (N, 2).
    """
    s = _scale(kappa)
    a = 1.0 - ratio
    out = torch.zeros_like(torch.as_tensor(phi - a))
    for k in (-1.0, 0.0, 1.0):  # the box shifted by -k cycles
        out = out + torch.sigmoid((phi - a + k) / s) - torch.sigmoid((phi - 1.0 + k) / s)
    return out.clamp(0.0, 1.0)


def stance_indicator(phi: torch.Tensor, ratio: torch.Tensor, kappa: float = 100.0) -> torch.Tensor:
    """1 - swing indicator."""
    return 1.0 - swing_indicator(phi, ratio, kappa)


def clock_features(phase: torch.Tensor) -> torch.Tensor:
    """(N,) -> (N, 2) [sin 2 pi phi, cos 2 pi phi] for the observation."""
    a = 2 * math.pi * phase
    return torch.stack([torch.sin(a), torch.cos(a)], dim=-1)
