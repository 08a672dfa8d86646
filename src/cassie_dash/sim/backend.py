"""The simulator contract every backend (CPU `mujoco.batch`, later MuJoCo Warp) implements.

Tasks talk to a `SimBackend` only. Everything crossing the boundary is a torch tensor with a
leading world dimension `(N, ...)`; nothing in a task knows which engine steps the worlds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import torch


@dataclass(frozen=True)
class SimState:
    """One read of all worlds after a step (float32 tensors, world-major).

    Sensor quantities come from the model's named sensors; see `cassie_dash.model.mjcf`.
    Acceleration-stage values (contact forces, accelerometer) describe the state before the
    last substep, i.e. they are at most one physics step (0.5 ms) old.
    """

    qpos: torch.Tensor
    """(N, nq) generalized positions; base = [x y z qw qx qy qz]."""
    qvel: torch.Tensor
    """(N, nv) generalized velocities; base linear velocity in world frame, angular in local."""
    sensors: dict[str, torch.Tensor]
    """Named sensor readings, each (N, dim)."""
    motor_torque: torch.Tensor
    """(N, 10) joint-side motor torque of the last substep [N m]."""
    time: torch.Tensor
    """(N,) simulated time since the world's last reset [s]."""
    diverged: torch.Tensor
    """(N,) bool: the world raised a MuJoCo warning/error or has a non-finite state this step.
    Such a world must be reset by the caller; the other worlds are unaffected."""


class SimBackend(Protocol):
    """A batch of `num_worlds` Cassie worlds with PD inside the model."""

    num_worlds: int
    device: torch.device
    physics_dt: float
    """Seconds per physics substep."""

    def reset(
        self, ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor, targets: torch.Tensor
    ) -> None:
        """Restore worlds `ids` to the given state, with PD targets `targets` (n, 10)."""

    def set_targets(self, targets: torch.Tensor) -> None:
        """Write joint-side PD targets (N, 10) [rad] for the next step."""

    def step(self, substeps: int) -> SimState:
        """Advance every world by `substeps` physics steps and read the new state."""

    def read(self) -> SimState:
        """Read the current state without stepping."""

    def push(self, ids: torch.Tensor, dv: torch.Tensor) -> None:
        """Add `dv` (n, 3) [m/s] to the base linear velocity (world frame) of worlds `ids`."""

    def randomize(self, ids: torch.Tensor, params: dict[str, torch.Tensor]) -> None:
        """Set per-world physical parameters for worlds `ids` (see `randomize.PARAM_SHAPES`)."""
