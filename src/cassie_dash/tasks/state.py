"""`TaskState`: the batched quantities every reward/observation/termination term reads.

Built once per policy step from a `SimState` plus the task's own buffers, so terms stay small
pure functions `f(state, ...) -> Tensor[N]` and nothing is computed twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from cassie_dash.model.constants import (
    MOTOR_QPOS_IDX,
    MOTOR_QVEL_IDX,
    PASSIVE_QPOS_IDX,
    PASSIVE_QVEL_IDX,
)
from cassie_dash.sim.backend import SimState

CONTACT_N = 30.0
"""Vertical foot force [N] above which a foot counts as loaded (on the ground): the clock
agreement of training's metrics and of `eval run`."""


def clock_agreement(swing: torch.Tensor, foot_force: torch.Tensor) -> torch.Tensor:
    """(...,) fraction of the two feet whose load matches the clock: loaded in stance (swing
    indicator < 0.5), unloaded in swing. swing (..., 2), foot_force (..., 2, 3)."""
    return ((swing < 0.5) == (foot_force[..., 2] > CONTACT_N)).float().mean(-1)


@dataclass
class TaskState:
    """All (N, ...) float32 unless noted. World frame unless 'heading'."""

    base_pos: torch.Tensor  # (N, 3) pelvis position [m]
    base_quat: torch.Tensor  # (N, 4) pelvis orientation w x y z (world)
    base_quat_h: torch.Tensor  # (N, 4) pelvis orientation in the commanded heading frame
    base_vel_h: torch.Tensor  # (N, 3) pelvis linear velocity in the heading frame [m/s]
    base_acc: torch.Tensor  # (N, 3) pelvis linear acceleration over the last policy step [m/s^2]
    gyro: torch.Tensor  # (N, 3) pelvis angular velocity, pelvis frame [rad/s]
    motor_pos: torch.Tensor  # (N, 10) [rad]
    motor_vel: torch.Tensor  # (N, 10) [rad/s]
    passive_pos: torch.Tensor  # (N, 4) L shin, L tarsus, R shin, R tarsus [rad]
    passive_vel: torch.Tensor  # (N, 4) [rad/s]
    foot_pos: torch.Tensor  # (N, 2, 3) foot centres [m]
    foot_vel: torch.Tensor  # (N, 2, 3) [m/s]
    foot_quat: torch.Tensor  # (N, 2, 4)
    foot_force: torch.Tensor  # (N, 2, 3) floor contact force on each foot [N]
    nonfoot_contact: torch.Tensor  # (N,) bool: a non-foot geom touches the floor
    torque: torch.Tensor  # (N, 10) joint-side motor torque [N m]
    action: torch.Tensor  # (N, 10) this step's (clipped) action
    last_action: torch.Tensor  # (N, 10) previous step's action
    phase: torch.Tensor  # (N,) gait phase of the left foot [cycles]
    ratio: torch.Tensor  # (N,) swing ratio
    freq: torch.Tensor  # (N,) stride frequency [Hz]
    speed_cmd: torch.Tensor  # (N,) forward speed command [m/s]
    heading: torch.Tensor  # (N,) commanded heading (yaw) [rad]
    swing: torch.Tensor  # (N, 2) smooth swing indicators [L, R]
    diverged: torch.Tensor  # (N,) bool from the simulator


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product of (..., 4) w x y z quaternions."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        dim=-1,
    )


def yaw_quat(yaw: torch.Tensor) -> torch.Tensor:
    """(N,) yaw -> (N, 4) rotation about world z."""
    h = 0.5 * yaw
    z = torch.zeros_like(h)
    return torch.stack([torch.cos(h), z, z, torch.sin(h)], dim=-1)


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    return q * torch.tensor((1.0, -1.0, -1.0, -1.0), dtype=q.dtype, device=q.device)


def rotate_inv(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate world vectors v (..., 3) into the frame of q (..., 4)."""
    qv = torch.cat([torch.zeros_like(v[..., :1]), v], dim=-1)
    return quat_mul(quat_mul(quat_conj(q), qv), q)[..., 1:]


def quat_dist(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """1 - <a, b>^2 in [0, 1]: 0 for equal orientations (sign-invariant)."""
    return 1.0 - (a * b).sum(-1).square()


def roll_pitch(q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Roll and pitch [rad] of (N, 4) quaternions (ZYX Euler)."""
    w, x, y, z = q.unbind(-1)
    roll = torch.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = torch.asin((2 * (w * y - z * x)).clamp(-1.0, 1.0))
    return roll, pitch


@dataclass(frozen=True)
class SensorIndex:
    """Column indices into `SimState` for the quantities the task reads."""

    motor_qpos: torch.Tensor
    motor_qvel: torch.Tensor
    passive_qpos: torch.Tensor
    passive_qvel: torch.Tensor

    @classmethod
    def default(cls, device: torch.device | str = "cpu") -> SensorIndex:
        t = lambda x: torch.tensor(x, dtype=torch.long, device=device)  # noqa: E731
        return cls(t(MOTOR_QPOS_IDX), t(MOTOR_QVEL_IDX), t(PASSIVE_QPOS_IDX), t(PASSIVE_QVEL_IDX))


def build_state(
    sim: SimState,
    idx: SensorIndex,
    *,
    prev_base_vel: torch.Tensor,
    policy_dt: float,
    action: torch.Tensor,
    last_action: torch.Tensor,
    phase: torch.Tensor,
    ratio: torch.Tensor,
    freq: torch.Tensor,
    speed_cmd: torch.Tensor,
    heading: torch.Tensor,
    swing: torch.Tensor,
) -> TaskState:
    """Gather a `TaskState` from one simulator read (no per-world Python)."""
    s = sim.sensors
    q = sim.qpos
    base_quat = s["pelvis-quat"]
    hq = yaw_quat(heading)
    base_vel = s["pelvis-linvel"]
    foot_force = torch.stack([s["left-foot-force"], s["right-foot-force"]], dim=1)
    feet_found = s["left-foot-found"][:, 0] + s["right-foot-found"][:, 0]
    return TaskState(
        base_pos=q[:, 0:3],
        base_quat=base_quat,
        base_quat_h=quat_mul(quat_conj(hq), base_quat),
        base_vel_h=rotate_inv(hq, base_vel),
        base_acc=(base_vel - prev_base_vel) / policy_dt,
        gyro=s["pelvis-gyro"],
        motor_pos=q[:, idx.motor_qpos],
        motor_vel=sim.qvel[:, idx.motor_qvel],
        passive_pos=q[:, idx.passive_qpos],
        passive_vel=sim.qvel[:, idx.passive_qvel],
        foot_pos=torch.stack([s["left-foot-xpos"], s["right-foot-xpos"]], dim=1),
        foot_vel=torch.stack([s["left-foot-linvel"], s["right-foot-linvel"]], dim=1),
        foot_quat=torch.stack([s["left-foot-quat"], s["right-foot-quat"]], dim=1),
        foot_force=foot_force,
        nonfoot_contact=(s["floor-contacts"][:, 0] - feet_found) > 0.5,
        torque=sim.motor_torque,
        action=action,
        last_action=last_action,
        phase=phase,
        ratio=ratio,
        freq=freq,
        speed_cmd=speed_cmd,
        heading=heading,
        swing=swing,
        diverged=sim.diverged,
    )
