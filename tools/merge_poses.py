"""Concatenate pose libraries (`cassie-dash poses` outputs) into one, for the standing task.

Usage: .venv/bin/python tools/merge_poses.py OUT IN [IN ...]

Every input must hold the same arrays with the same trailing shapes (qpos, qvel, phase,
command, ratio, freq); rows are concatenated in the order given and written atomically.
Used to train a standing policy on the nominal robot's stop states and randomized robots'
together (docs/TRAINING.md, session 27).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from cassie_dash.dash.poses import save_poses


def merge(paths: list[Path]) -> dict[str, np.ndarray]:
    libs = [dict(np.load(p)) for p in paths]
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
    save_poses(lib, out)
    print(f"{out}: {lib['qpos'].shape[0]} poses from {len(ins)} libraries")


if __name__ == "__main__":
    main(sys.argv[1:])
