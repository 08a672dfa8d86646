"""Random pushes: a velocity kick to the pelvis of each world at random intervals.

Training with pushes teaches recovery from the stumbles that randomized dynamics cause (a
world that is pushed and recovers has seen the states a trip leads to). Each world carries a
countdown in policy steps; when it runs out the world's base linear velocity gets a uniform
kick of at most `speed` per horizontal axis and a new interval is drawn. Off by default, and
then no random numbers are drawn, so the random streams of unpushed runs stay as they were.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class PushConfig:
    """Random horizontal velocity kicks to the pelvis during training."""

    speed: float = 0.0
    """Largest kick per horizontal axis (uniform in [-speed, speed], x and y) [m/s]; 0 = off."""
    interval_s: tuple[float, float] = (4.0, 8.0)
    """Time between kicks of one world, uniform in this range [s]."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.speed <= 3.0:
            raise ValueError(f"PushConfig.speed={self.speed}: allowed range [0, 3] m/s")
        lo, hi = self.interval_s
        if not 0.1 <= lo <= hi:
            raise ValueError(f"PushConfig.interval_s={self.interval_s}: need 0.1 <= lo <= hi [s]")

    @property
    def enabled(self) -> bool:
        return self.speed > 0.0


class Pusher:
    """Per-world push countdowns; `step()` kicks the worlds whose countdown ran out."""

    def __init__(self, cfg: PushConfig, n: int, policy_dt: float, gen: torch.Generator):
        self.cfg, self.policy_dt, self.gen = cfg, policy_dt, gen
        self.countdown = torch.zeros(n)

    def _intervals(self, n: int) -> torch.Tensor:
        lo, hi = self.cfg.interval_s
        return (lo + (hi - lo) * torch.rand(n, generator=self.gen)) / self.policy_dt

    def reset(self, ids: torch.Tensor) -> None:
        """Start a fresh countdown for worlds `ids` (at reset)."""
        if self.cfg.enabled and ids.numel():
            self.countdown[ids.cpu()] = self._intervals(int(ids.numel()))

    def step(self) -> tuple[torch.Tensor, torch.Tensor] | None:
        """Count one policy step down; (ids, (n, 3) velocity kicks) of the worlds due, or None."""
        if not self.cfg.enabled:
            return None
        self.countdown -= 1.0
        ids = (self.countdown <= 0).nonzero().squeeze(-1)
        if ids.numel() == 0:
            return None
        n = int(ids.numel())
        self.countdown[ids] = self._intervals(n)
        dv = torch.zeros(n, 3)
        dv[:, :2] = self.cfg.speed * (2 * torch.rand(n, 2, generator=self.gen) - 1)
        return ids, dv
