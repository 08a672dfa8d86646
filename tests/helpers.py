"""Test helpers: constructed task states for property tests of reward terms, a stand-in for
the user's Ctrl-C, an EGL probe."""

from __future__ import annotations

import torch

from cassie_dash.tasks.state import TaskState


def constructed_state(
    *,
    vx: float = 0.0,
    cmd: float = 0.0,
    foot_vel: tuple[float, float] = (0.0, 0.0),
    foot_force: tuple[float, float] = (0.0, 0.0),
    swing: tuple[float, float] = (0.0, 0.0),
) -> TaskState:
    """One world, upright at heading 0, with the given speeds, foot motion and loads."""
    z3 = torch.zeros(1, 3)
    quat = torch.tensor([[1.0, 0.0, 0.0, 0.0]])
    fv = torch.zeros(1, 2, 3)
    fv[0, :, 0] = torch.tensor(foot_vel)
    ff = torch.zeros(1, 2, 3)
    ff[0, :, 2] = torch.tensor(foot_force)
    return TaskState(
        base_pos=torch.tensor([[0.0, 0.0, 1.0]]),
        base_quat=quat,
        base_quat_h=quat,
        base_vel_h=torch.tensor([[vx, 0.0, 0.0]]),
        base_acc=z3,
        gyro=z3,
        motor_pos=torch.zeros(1, 10),
        motor_vel=torch.zeros(1, 10),
        passive_pos=torch.zeros(1, 4),
        passive_vel=torch.zeros(1, 4),
        foot_pos=torch.zeros(1, 2, 3),
        foot_vel=fv,
        foot_quat=quat.expand(1, 2, 4).clone(),
        foot_force=ff,
        nonfoot_contact=torch.zeros(1, dtype=torch.bool),
        torque=torch.zeros(1, 10),
        action=torch.zeros(1, 10),
        last_action=torch.zeros(1, 10),
        phase=torch.zeros(1),
        ratio=torch.full((1,), 0.5),
        freq=torch.ones(1),
        speed_cmd=torch.tensor([cmd]),
        heading=torch.zeros(1),
        swing=torch.tensor([swing]),
        diverged=torch.zeros(1, dtype=torch.bool),
    )


def egl_renders() -> bool:
    """Whether this machine can open a headless EGL context (the product's --video path)."""
    import os
    import subprocess
    import sys

    probe = (
        "import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco/>'); mujoco.Renderer(m, 16, 16)"
    )
    env = os.environ | {"MUJOCO_GL": "egl"}
    return (
        subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True).returncode == 0
    )


class Interrupt(BaseException):
    """The user's Ctrl-C as a study sees it (not a KeyboardInterrupt, which would stop pytest
    itself if a resume that should not reach it did)."""
