"""Left/right mirror maps of Cassie's state and motor vectors (reflection y -> -y).

A mirror swaps the legs and flips the sign of every angle whose hinge axis lies in the
sagittal plane (hip roll about x, hip yaw about z); the distal hinges turn about lateral axes
and keep their sign. Vectors map (x, y, z) -> (x, -y, z); angular velocities (pseudo-vectors)
and quaternion vector parts map (x, y, z) -> (-x, y, -z). The achilles ball joint lives in the
hip-pitch frame, whose lateral axis is z: its quaternion maps (w, x, y, z) -> (w, -x, -y, z).
Every map here is an involution (applying it twice is the identity).
"""

from __future__ import annotations

import torch

MOTOR_SIGN = (-1.0, -1.0, 1.0, 1.0, 1.0)
"""Sign of each motor of a leg under the mirror (hip roll, hip yaw, hip pitch, knee, foot)."""


def swap_legs(x: torch.Tensor, sign: tuple[float, ...]) -> torch.Tensor:
    """(..., 2k) [left k | right k] -> [right*sign | left*sign]."""
    k = len(sign)
    s = torch.tensor(sign, dtype=x.dtype, device=x.device)
    return torch.cat([x[..., k : 2 * k] * s, x[..., :k] * s], dim=-1)


def mirror_motors(x: torch.Tensor) -> torch.Tensor:
    """(..., 10) motor positions/velocities/targets/torques."""
    return swap_legs(x, MOTOR_SIGN)


def mirror_passive(x: torch.Tensor) -> torch.Tensor:
    """(..., 4) [L shin, L tarsus, R shin, R tarsus]."""
    return swap_legs(x, (1.0, 1.0))


def mirror_vec(x: torch.Tensor) -> torch.Tensor:
    """(..., 3) polar vector."""
    return x * torch.tensor((1.0, -1.0, 1.0), dtype=x.dtype, device=x.device)


def mirror_pseudo(x: torch.Tensor) -> torch.Tensor:
    """(..., 3) angular velocity / axis."""
    return x * torch.tensor((-1.0, 1.0, -1.0), dtype=x.dtype, device=x.device)


def mirror_quat(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) w x y z orientation in a frame with y lateral."""
    return q * torch.tensor((1.0, -1.0, 1.0, -1.0), dtype=q.dtype, device=q.device)


# qpos layout (35): base 0:7, left leg 7:21, right leg 21:35. Per leg (14): hip roll, hip yaw,
# hip pitch, achilles quat (4), knee, shin, tarsus, heel spring, foot crank, plantar rod, foot.
_LEG_QPOS_SIGN = (-1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
# qvel layout (32): base 0:6, left leg 6:19, right 19:32. Per leg (13): roll, yaw, pitch,
# achilles angular velocity (3, hip-pitch frame: lateral z), knee, shin, tarsus, heel, crank,
# plantar rod, foot.
_LEG_QVEL_SIGN = (-1.0, -1.0, 1.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)


def mirror_qpos(q: torch.Tensor) -> torch.Tensor:
    """(..., 35) full generalized position."""
    base = torch.cat([mirror_vec(q[..., 0:3]), mirror_quat(q[..., 3:7])], dim=-1)
    return torch.cat([base, swap_legs(q[..., 7:35], _LEG_QPOS_SIGN)], dim=-1)


def mirror_qvel(v: torch.Tensor) -> torch.Tensor:
    """(..., 32) full generalized velocity (free joint: world linear, local angular)."""
    base = torch.cat([mirror_vec(v[..., 0:3]), mirror_pseudo(v[..., 3:6])], dim=-1)
    return torch.cat([base, swap_legs(v[..., 6:32], _LEG_QVEL_SIGN)], dim=-1)
