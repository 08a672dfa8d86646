"""Pose library: states of the running policy stepping in place and walking slowly.

The standing task starts from these (`StandTaskConfig.pose_library`, read by
`tasks.stand.load_pose_library`), so the standing policy learns to plant the feet from the
states the dash hands it. `repeats` worlds per command (stepping in place at 0 m/s, a small
negative command, slow walking up to 1 m/s), hand-tuned gait at each command; after a settle, every
`every`-th step of each world still standing is kept. With `stop_freq` the worlds at commands
<= 0 step at the dash's stop clock; with `dr` each world is a randomized robot. Stored as a
compressed .npz (< 1 MB): qpos (K, 35), qvel (K, 32), phase (K,), command (K,), ratio (K,),
freq (K,) (float32), and `source_json`: the running policy it was recorded from
(`learn.interface.policy_record`) and the settings, so a standing policy trained on the library
can say whose stop states it learned to catch (`train stand` stores it, the dash checks it).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cassie_dash.checks import check_ranges
from cassie_dash.dash.phases import check_stop_freq
from cassie_dash.io import atomic_write
from cassie_dash.tasks.stand import POSE_SOURCE_KEY


@dataclass(frozen=True)
class PoseConfig:
    """What the pose library samples."""

    commands: tuple[float, ...] = (0.0, 0.0, -0.2, 0.25, 0.5, 0.75, 1.0)
    """Speed commands, `repeats` worlds each [m/s] (0 twice: stepping in place dominates the
    dash)."""
    repeats: int = 2
    """Worlds per command (different start perturbations)."""
    steps: int = 400
    """Policy steps per world (10 s at 40 Hz)."""
    settle_steps: int = 80
    """First steps not sampled (the gait settling from the reset pose)."""
    every: int = 8
    """Keep every `every`-th step (decorrelates samples, keeps the file small)."""
    seed: int = 0
    """Seed of the environment's generator."""
    nthread: int = 2
    """Simulator threads."""
    stop_freq: float | None = None
    """Clock frequency of the commands <= 0 [Hz] (the dash's stop clock, `GaitPhases.stop_freq`,
    so the standing policy learns from the states the stop hands it); None: the schedule's."""
    dr: bool = False
    """Dynamics randomization and sensor noise in the rollouts: the states randomized robots
    hand the stop (a randomized dash's falls cluster after the stop switch)."""

    def __post_init__(self) -> None:
        check_stop_freq(self.stop_freq, "PoseConfig.stop_freq")
        if not self.commands:
            raise ValueError("PoseConfig.commands: need at least one command")
        bad = [v for v in self.commands if not -1.0 <= v <= 1.0]
        if bad:
            raise ValueError(f"PoseConfig.commands {bad}: allowed range [-1, 1] m/s")
        checks = {
            "repeats": (self.repeats, 1, 1000),
            "steps": (self.steps, 2, 1_000_000),
            "every": (self.every, 1, 100_000),
            "nthread": (self.nthread, 1, 1024),
        }
        check_ranges("PoseConfig", checks)
        if not 0 <= self.settle_steps < self.steps:
            raise ValueError(
                f"PoseConfig.settle_steps={self.settle_steps}: range [0, steps) (steps "
                f"{self.steps}: --steps must exceed {self.settle_steps})"
            )
        if self.every > self.steps - self.settle_steps:
            raise ValueError(
                f"PoseConfig.every={self.every}: at most the {self.steps - self.settle_steps} "
                f"steps sampled per world (steps {self.steps} - settle {self.settle_steps}), "
                "else a world gives at most one pose"
            )


def collect_poses(
    policy: Any, cfg: PoseConfig = PoseConfig(), progress: bool = False
) -> dict[str, np.ndarray]:
    """Roll the running policy out at each command and sample its states."""
    from rich.progress import Progress

    from cassie_dash.analysis.rollout import eval_config
    from cassie_dash.gait.schedule import HandTuned
    from cassie_dash.tasks.run import RunTask

    cmd = torch.tensor(cfg.commands, dtype=torch.float32).repeat_interleave(cfg.repeats)
    n = int(cmd.numel())
    env = RunTask(eval_config(n, cfg.dr, cfg.seed, policies=[policy], nthread=cfg.nthread))
    env.auto_reset = False
    ratio, freq = HandTuned()(cmd.clamp(min=0.0))
    if cfg.stop_freq is not None:
        freq = torch.where(cmd <= 0.0, torch.full_like(freq, cfg.stop_freq), freq)
    env.set_commands(cmd, ratio, freq)
    obs = env.reset()["policy"]
    policy.reset()
    alive = torch.ones(n, dtype=torch.bool)
    keys = ("qpos", "qvel", "phase", "command", "ratio", "freq")
    out: dict[str, list[torch.Tensor]] = {k: [] for k in keys}
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task("poses", total=cfg.steps)
        for t in range(cfg.steps):
            with torch.no_grad():
                action = policy.act(obs)
            obs_td, _, _, extras = env.step(action)
            obs = obs_td["policy"]
            alive &= ~extras["terminated"].bool()
            if t >= cfg.settle_steps and (t - cfg.settle_steps) % cfg.every == 0:
                s = env.sim.read()
                ok = alive & torch.isfinite(s.qpos).all(-1) & torch.isfinite(s.qvel).all(-1)
                for k, v in zip(keys, (s.qpos, s.qvel, env.phase, cmd, ratio, freq), strict=True):
                    out[k].append(v[ok].clone())
            bar.advance(task)
    lib = {k: torch.cat(v).numpy().astype(np.float32) for k, v in out.items()}
    if lib["qpos"].shape[0] == 0:
        raise ValueError("no poses collected: every world fell before the first sample")
    return lib


def save_poses(
    lib: dict[str, np.ndarray],
    path: str | Path,
    policy: dict | None = None,
    cfg: PoseConfig | None = None,
) -> None:
    """Write the library as a compressed .npz, atomically; `policy` (`policy_record` of the
    running policy) and `cfg` go into its `source_json` entry."""
    arrays = dict(lib)
    if policy is not None or cfg is not None:
        source = {"policy": policy, "config": dataclasses.asdict(cfg) if cfg else None}
        arrays[POSE_SOURCE_KEY] = np.array(json.dumps(source))

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:  # a file object: np.savez would append '.npz' to a name
            np.savez_compressed(f, **arrays)

    atomic_write(path, write)
