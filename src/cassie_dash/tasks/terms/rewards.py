"""Reward terms: each returns a non-negative cost q (N,) that the manager turns into
w * exp(-s * q). Costs are 0 at the ideal, so every kernel lies in (0, 1].
"""

from __future__ import annotations

import torch

from cassie_dash.model.constants import JOINT_TORQUE_LIMIT
from cassie_dash.tasks.state import TaskState, quat_dist, quat_mul, yaw_quat

_TAU_LIMIT = torch.tensor(JOINT_TORQUE_LIMIT, dtype=torch.float32)


def forward_speed(st: TaskState, dead_zone: float = 0.05) -> torch.Tensor:
    """|v_x - v*| beyond a dead zone [m/s] (heading frame)."""
    return ((st.base_vel_h[:, 0] - st.speed_cmd).abs() - dead_zone).clamp(min=0.0)


def speed_shortfall(st: TaskState) -> torch.Tensor:
    """max(v* - v_x, 0) [m/s] (heading frame): one-sided, so with a gentle kernel it still
    pays for every m/s gained while far below the command (the start of a dash), where
    `forward_speed`'s sharp kernel is flat, and never for running past the command."""
    return (st.speed_cmd - st.base_vel_h[:, 0]).clamp(min=0.0)


def lateral_speed(st: TaskState) -> torch.Tensor:
    """|v_y| [m/s] (heading frame)."""
    return st.base_vel_h[:, 1].abs()


def pelvis_orientation(st: TaskState) -> torch.Tensor:
    """Quaternion distance of the pelvis to upright-at-heading."""
    return quat_dist(st.base_quat, yaw_quat(st.heading))


def foot_orientation(st: TaskState, foot_ref: torch.Tensor) -> torch.Tensor:
    """Sum over feet of the distance to the nominal foot orientation turned to the heading.

    foot_ref: (2, 4) world foot quaternions at the nominal stand (heading 0)."""
    ref = quat_mul(
        yaw_quat(st.heading)[:, None, :], foot_ref[None].expand(st.heading.shape[0], 2, 4)
    )
    return quat_dist(st.foot_quat, ref).sum(-1)


def swing_force(st: TaskState, foot: int) -> torch.Tensor:
    """Swing indicator x |contact force| [N]: a swinging foot should carry no load."""
    return st.swing[:, foot] * st.foot_force[:, foot].norm(dim=-1)


def slow_swing_force(st: TaskState, foot: int, v_gate: float) -> torch.Tensor:
    """`swing_force` faded out linearly with the speed command, 1 at 0 m/s and 0 from v_gate
    [N]: a clock weight that only slow commands pay (stepping in place and the dash's start and
    stop need the feet on the clock; at speed a heavier clock costs speed, docs/TRAINING.md)."""
    gate = (1.0 - st.speed_cmd / v_gate).clamp(0.0, 1.0)
    return gate * swing_force(st, foot)


def stance_speed(st: TaskState, foot: int) -> torch.Tensor:
    """Stance indicator x |foot velocity| [m/s]: a stance foot should not slide."""
    return (1.0 - st.swing[:, foot]) * st.foot_vel[:, foot].norm(dim=-1)


def pelvis_acceleration(st: TaskState) -> torch.Tensor:
    """sum |a| of the pelvis [m/s^2]."""
    return st.base_acc.abs().sum(-1)


def action_change(st: TaskState) -> torch.Tensor:
    """mean |a_t - a_(t-1)| [rad]."""
    return (st.action - st.last_action).abs().mean(-1)


def torque(st: TaskState) -> torch.Tensor:
    """mean |tau| / tau_limit."""
    return (st.torque.abs() / _TAU_LIMIT.to(st.torque.device)).mean(-1)


def swing_height(st: TaskState, foot: int, target: torch.Tensor) -> torch.Tensor:
    """Swing indicator x (h* - z)^2 below the target only [m^2]."""
    short = (target - st.foot_pos[:, foot, 2]).clamp(min=0.0)
    return st.swing[:, foot] * short.square()


def base_height(st: TaskState, target: float) -> torch.Tensor:
    """|z - z*| [m] of the pelvis."""
    return (st.base_pos[:, 2] - target).abs()


def motor_speed(st: TaskState) -> torch.Tensor:
    """mean |qdot| of the motors [rad/s]."""
    return st.motor_vel.abs().mean(-1)


def feet_speed(st: TaskState) -> torch.Tensor:
    """Sum of both feet's speeds [m/s] (standing)."""
    return st.foot_vel.norm(dim=-1).sum(-1)


def stance_width(st: TaskState, width: float) -> torch.Tensor:
    """| |dy| - width | between the feet in the heading frame [m] (standing)."""
    d = st.foot_pos[:, 0] - st.foot_pos[:, 1]
    c, s = torch.cos(st.heading), torch.sin(st.heading)
    dy = -s * d[:, 0] + c * d[:, 1]
    return (dy.abs() - width).abs()


def stance_x(st: TaskState) -> torch.Tensor:
    """|dx| between the feet in the heading frame [m]: feet level (standing)."""
    d = st.foot_pos[:, 0] - st.foot_pos[:, 1]
    c, s = torch.cos(st.heading), torch.sin(st.heading)
    return (c * d[:, 0] + s * d[:, 1]).abs()


def com_over_feet(st: TaskState) -> torch.Tensor:
    """Horizontal distance of the pelvis from the feet's midpoint [m] (standing)."""
    mid = st.foot_pos.mean(1)[:, :2]
    return (st.base_pos[:, :2] - mid).norm(dim=-1)


def feet_contact(st: TaskState, min_force: float = 20.0) -> torch.Tensor:
    """Number of feet without load (0, 1, 2): both feet should be planted (standing)."""
    return (st.foot_force[..., 2] < min_force).float().sum(-1)
