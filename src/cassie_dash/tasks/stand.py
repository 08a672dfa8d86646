"""Standing: plant both feet wide and still from dynamic poses, then hold a quiet stand.

Actor observation = the 35-d robot state only (no clock). Resets draw from a pose library of
the running policy's states (stepping in place, slow walking; `poses.py` records it) with
probability `library_prob`, else from the static nominal pose with small perturbations.
Reward terms (PRIOR_ART §3): height, pelvis and foot orientation, foot and motor speed, CoM
over the feet, stance width, feet level in x, both feet loaded, action change, torque.
See `CassieEnv` for the order of operations inside a step.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from cassie_dash.model.mirror import mirror_qpos, mirror_qvel
from cassie_dash.tasks.env import CassieEnv, EnvConfig
from cassie_dash.tasks.manager import TermWeight
from cassie_dash.tasks.run import nominal_foot_quat
from cassie_dash.tasks.terms import rewards as R


def default_stand_weights() -> dict[str, TermWeight]:
    return {
        "height": TermWeight(0.10, 20.0),
        "orientation": TermWeight(0.15, 30.0),
        "foot_orientation": TermWeight(0.05, 10.0),
        "feet_speed": TermWeight(0.10, 5.0),
        "motor_speed": TermWeight(0.05, 1.0),
        "com_over_feet": TermWeight(0.10, 10.0),
        "stance_width": TermWeight(0.10, 10.0),
        "stance_x": TermWeight(0.10, 10.0),
        "feet_contact": TermWeight(0.10, 2.0),
        "action_change": TermWeight(0.05, 8.0),
        "torque": TermWeight(0.10, 2.0),
    }


@dataclass(frozen=True)
class StandTaskConfig(EnvConfig):
    """The standing task."""

    height: float = 0.95
    """Target pelvis height [m] (the loaded nominal stand settles near 0.96 m)."""
    stance_width: float = 0.385
    """Target lateral distance between the feet [m]."""
    pose_library: str | None = None
    """An .npz of start states (qpos, qvel) from the running policy; None = nominal only."""
    library_prob: float = 0.8
    """Probability that a reset draws from the pose library (if one is given) [-]."""
    mirror_library: bool = True
    """Add the left-right mirror of every library state: a running policy's stepping is never
    exactly symmetric, and the standing policy should catch either side equally."""
    weights: dict[str, TermWeight] = field(default_factory=default_stand_weights)
    """Reward terms: weight and kernel scale per term name."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.5 <= self.height <= 1.1:
            raise ValueError(f"StandTaskConfig.height={self.height}: allowed range [0.5, 1.1]")
        if not 0.1 <= self.stance_width <= 0.6:
            raise ValueError(f"StandTaskConfig.stance_width={self.stance_width}: range [0.1, 0.6]")
        if not 0.0 <= self.library_prob <= 1.0:
            raise ValueError(f"StandTaskConfig.library_prob={self.library_prob}: range [0, 1]")


def mirrored_library(lib: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The library followed by its left-right mirror (qpos, qvel mirrored, the left-foot phase
    shifted by half a cycle; other per-state fields copied)."""
    out = {k: torch.cat([v, v]) for k, v in lib.items()}
    out["qpos"] = torch.cat([lib["qpos"], mirror_qpos(lib["qpos"])])
    out["qvel"] = torch.cat([lib["qvel"], mirror_qvel(lib["qvel"])])
    if "phase" in lib:
        out["phase"] = torch.cat([lib["phase"], torch.remainder(lib["phase"] + 0.5, 1.0)])
    return out


POSE_SOURCE_KEY = "source_json"
"""The .npz entry (a JSON string) naming the running policy a pose library was recorded from."""


def load_pose_library(path: str | Path) -> dict[str, torch.Tensor]:
    """Read an .npz pose library (qpos (K, 35), qvel (K, 32), phase (K,), ...)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            lib = {
                k: torch.tensor(z[k], dtype=torch.float32) for k in z.files if k != POSE_SOURCE_KEY
            }
    except (ValueError, OSError, zipfile.BadZipFile, AttributeError) as e:
        raise ValueError(f"pose library {path}: not an .npz of arrays ({e})") from None
    for key, dim in (("qpos", 35), ("qvel", 32)):
        if key not in lib or lib[key].ndim != 2 or lib[key].shape[1] != dim:
            raise ValueError(f"pose library {path}: needs '{key}' of shape (K, {dim})")
    return lib


def pose_library_source(path: str | Path) -> dict | None:
    """What a pose library records of the running policy it was recorded from (`policy`:
    `learn.interface.policy_record`, and the recording's settings); None if it records nothing
    (libraries written before session 41) or cannot be read."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if POSE_SOURCE_KEY not in z.files:
                return None
            source = json.loads(str(z[POSE_SOURCE_KEY]))
    except (ValueError, OSError, zipfile.BadZipFile):
        return None
    return source if isinstance(source, dict) else None


class StandTask(CassieEnv):
    """Plant the feet and stand still."""

    def __init__(self, cfg: StandTaskConfig, sim=None, library: dict | None = None):
        if library is None and cfg.pose_library:
            library = load_pose_library(cfg.pose_library)
        if library is not None and cfg.mirror_library:
            library = mirrored_library(library)
        self.library = library
        super().__init__(cfg, sim)

    def reward_terms(self) -> dict:
        c = self.cfg
        return {
            "height": lambda s: R.base_height(s, c.height),
            "orientation": R.pelvis_orientation,
            "foot_orientation": lambda s: R.foot_orientation(s, self.foot_ref),
            "feet_speed": R.feet_speed,
            "motor_speed": R.motor_speed,
            "com_over_feet": R.com_over_feet,
            "stance_width": lambda s: R.stance_width(s, c.stance_width),
            "stance_x": R.stance_x,
            "feet_contact": R.feet_contact,
            "action_change": R.action_change,
            "torque": R.torque,
        }

    def reward_weights(self) -> dict[str, TermWeight]:
        return self.cfg.weights

    def _init_task_buffers(self) -> None:
        self.foot_ref = nominal_foot_quat(self.sim.model).to(self.device)
        if self.library is not None:
            self.library = {k: v.to(self.device) for k, v in self.library.items()}

    def _start_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        n = int(ids.numel())
        qpos, qvel, _ = self._perturbed_nominal(n)
        if self.library is not None:
            use = self._rand(n) < self.cfg.library_prob
            k = (self._rand(n) * self.library["qpos"].shape[0]).long()
            lib_q = self.library["qpos"][k].clone()
            # at the origin, yaw kept: the heading stays +x (the race's direction), which the
            # standing policy learns to turn back to from a stop state's yaw
            lib_q[:, 0:2] = 0.0
            qpos = torch.where(use[:, None], lib_q, qpos)
            qvel = torch.where(use[:, None], self.library["qvel"][k], qvel)
        return qpos, qvel

    def _track(self, st, log: dict) -> None:
        log["/metrics/base_speed"] = st.base_vel_h.norm(dim=-1).mean()
        log["/metrics/both_feet_loaded"] = (st.foot_force[..., 2] > 20).all(-1).float().mean()
