"""Termination terms: (N,) bool. A time limit is not among them (it is a time-out)."""

from __future__ import annotations

import math

import torch

from cassie_dash.tasks.state import TaskState, roll_pitch


def too_low(st: TaskState, min_height: float) -> torch.Tensor:
    """Pelvis below `min_height` [m]."""
    return st.base_pos[:, 2] < min_height


def tilted(st: TaskState, max_tilt_deg: float) -> torch.Tensor:
    """|roll| or |pitch| beyond `max_tilt_deg`."""
    roll, pitch = roll_pitch(st.base_quat)
    lim = math.radians(max_tilt_deg)
    return (roll.abs() > lim) | (pitch.abs() > lim)


def nonfoot_contact(st: TaskState) -> torch.Tensor:
    """A geom other than a foot touches the floor."""
    return st.nonfoot_contact


def nonfinite(st: TaskState) -> torch.Tensor:
    """The simulator flagged the world (warning, error or non-finite state)."""
    return st.diverged | ~torch.isfinite(st.base_pos).all(-1)
