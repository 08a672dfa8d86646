"""Concatenate pose libraries (`cassie-dash poses` outputs) into one, for the standing task.

Usage: .venv/bin/python tools/merge_poses.py OUT IN [IN ...]

Every input must hold the same arrays with the same trailing shapes (qpos, qvel, phase,
command, ratio, freq); rows are concatenated in the order given and written atomically. The
merged library records the running policy the inputs were recorded from if they all name the
same one (else none).
Used to train a standing policy on the nominal robot's stop states and randomized robots'
together (docs/TRAINING.md, session 27).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from cassie_dash.dash.poses import save_poses
from cassie_dash.tasks.stand import POSE_SOURCE_KEY, pose_library_source


def common_policy(paths: list[Path]) -> dict | None:
    """The running policy every input records (the same weights), else None."""
    policies = [(pose_library_source(p) or {}).get("policy") for p in paths]
    first = policies[0]
    if not first or any(not q or q.get("weights") != first.get("weights") for q in policies):
        return None
    return first


def merge(paths: list[Path]) -> dict[str, np.ndarray]:
    libs = [{k: v for k, v in np.load(p).items() if k != POSE_SOURCE_KEY} for p in paths]
    keys = sorted(libs[0])
    for p, lib in zip(paths, libs, strict=True):
        if sorted(lib) != keys:
            raise ValueError(f"{p}: arrays {sorted(lib)} differ from {keys}")
        for k in keys:
            if lib[k].shape[1:] != libs[0][k].shape[1:]:
                first = libs[0][k].shape
                raise ValueError(f"{p}: {k} has shape {lib[k].shape}, the first input {first}")
    return {k: np.concatenate([lib[k] for lib in libs]) for k in keys}


def main(argv: list[str]) -> None:
    if len(argv) < 2:
        raise SystemExit(__doc__)
    out, ins = Path(argv[0]), [Path(a) for a in argv[1:]]
    lib = merge(ins)
    save_poses(lib, out, policy=common_policy(ins))
    print(f"{out}: {lib['qpos'].shape[0]} poses from {len(ins)} libraries")


if __name__ == "__main__":
    main(sys.argv[1:])
