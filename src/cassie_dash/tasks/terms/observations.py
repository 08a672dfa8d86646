"""Observation terms. The actor sees what the robot has; the critic also gets privileged state.

Actor layout (the paper's inputs), in order:
  robot state (35) = pelvis quaternion in the heading frame (4), pelvis angular velocity (3),
  motor positions (10), motor velocities (10), shin+tarsus positions (4) and velocities (4);
  then task inputs appended by the task (e.g. running: clock sin/cos (2), ratio, freq, speed).
"""

from __future__ import annotations

import torch

from cassie_dash.model import mirror
from cassie_dash.tasks.state import TaskState

ROBOT_STATE_LAYOUT = (
    ("pelvis_quat_h", 4),
    ("pelvis_gyro", 3),
    ("motor_pos", 10),
    ("motor_vel", 10),
    ("passive_pos", 4),
    ("passive_vel", 4),
)
ROBOT_STATE_DIM = sum(d for _, d in ROBOT_STATE_LAYOUT)  # 35

PRIVILEGED_LAYOUT = (
    ("base_vel_h", 3),
    ("base_height", 1),
    ("foot_force", 6),
    ("foot_vel", 6),
    ("foot_height", 2),
    ("swing", 2),
)
PRIVILEGED_DIM = sum(d for _, d in PRIVILEGED_LAYOUT)


def robot_state(
    st: TaskState,
    noise: torch.Tensor | None = None,
    encoder_offset: torch.Tensor | None = None,
) -> torch.Tensor:
    """(N, 35) robot state; `noise` (N, 35) is added as is, encoder offsets to motor positions."""
    motor_pos = st.motor_pos if encoder_offset is None else st.motor_pos + encoder_offset
    obs = torch.cat(
        [st.base_quat_h, st.gyro, motor_pos, st.motor_vel, st.passive_pos, st.passive_vel], dim=-1
    )
    return obs if noise is None else obs + noise


def privileged(st: TaskState) -> torch.Tensor:
    """(N, 20) what only the simulator knows: true velocity, height, foot loads and motion."""
    return torch.cat(
        [
            st.base_vel_h,
            st.base_pos[:, 2:3],
            st.foot_force.flatten(1) / 300.0,
            st.foot_vel.flatten(1),
            st.foot_pos[:, :, 2],
            st.swing,
        ],
        dim=-1,
    )


def mirror_robot_state(x: torch.Tensor) -> torch.Tensor:
    """Mirror the (..., 35) robot state."""
    return torch.cat(
        [
            mirror.mirror_quat(x[..., 0:4]),
            mirror.mirror_pseudo(x[..., 4:7]),
            mirror.mirror_motors(x[..., 7:17]),
            mirror.mirror_motors(x[..., 17:27]),
            mirror.mirror_passive(x[..., 27:31]),
            mirror.mirror_passive(x[..., 31:35]),
        ],
        dim=-1,
    )


def mirror_privileged(x: torch.Tensor) -> torch.Tensor:
    """Mirror the (..., 20) privileged block."""

    def feet3(v: torch.Tensor) -> torch.Tensor:  # [L xyz, R xyz] -> [R', L']
        return torch.cat([mirror.mirror_vec(v[..., 3:6]), mirror.mirror_vec(v[..., 0:3])], -1)

    return torch.cat(
        [
            mirror.mirror_vec(x[..., 0:3]),
            x[..., 3:4],
            feet3(x[..., 4:10]),
            feet3(x[..., 10:16]),
            x[..., 16:18].flip(-1),
            x[..., 18:20].flip(-1),
        ],
        dim=-1,
    )


def noise_sample(
    n: int, scales: tuple[float, float, float, float], g: torch.Generator
) -> torch.Tensor:
    """(n, 35) Gaussian sensor noise: (orientation, gyro, motor pos, motor vel) sigmas;
    the passive joints get the motor sigmas."""
    so, sg, sp, sv = scales
    sigma = torch.tensor([so] * 4 + [sg] * 3 + [sp] * 10 + [sv] * 10 + [sp] * 4 + [sv] * 4)
    return torch.randn((n, ROBOT_STATE_DIM), generator=g) * sigma
