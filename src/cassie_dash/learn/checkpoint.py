"""Atomic, pickle-free training checkpoints.

A checkpoint is a ``torch.save`` of a dict holding only tensors and primitives (configs as a JSON
string, RNG states as tensors/lists) so it loads with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import os
import random
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cassie_dash.io import atomic_write

CHECKPOINT_FORMAT = "cassie_dash.checkpoint/1"
REQUIRED_KEYS = (
    "format",
    "iteration",
    "samples",
    "wall_s",
    "actor_state_dict",
    "critic_state_dict",
    "optimizer_state_dict",
    "config_json",
)
LATEST = "latest.pt"


def checkpoint_name(iteration: int) -> str:
    """File name of the checkpoint after ``iteration`` completed iterations."""
    return f"model_{iteration:06d}.pt"


def rng_state() -> dict[str, Any]:
    """Global torch / numpy / python RNG states as weights-only-loadable objects."""
    name, keys, pos, has_gauss, cached = np.random.get_state()  # type: ignore[misc]  # noqa: NPY002
    state: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {
            "name": str(name),
            "keys": torch.from_numpy(np.asarray(keys, dtype=np.int64)),
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "cached_gaussian": float(cached),
        },
        "python": _to_lists(random.getstate()),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what ``rng_state`` captured."""
    torch.set_rng_state(state["torch"].cpu())  # a ByteTensor on the CPU, wherever it was loaded
    n = state["numpy"]
    np.random.set_state(  # noqa: NPY002 (the legacy global RNG is what others use)
        (
            n["name"],
            n["keys"].cpu().numpy().astype(np.uint32),
            n["pos"],
            n["has_gauss"],
            n["cached_gaussian"],
        )
    )
    random.setstate(_to_tuples(state["python"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all([s.cpu() for s in state["cuda"]])


def _to_lists(x: Any) -> Any:
    return [_to_lists(v) for v in x] if isinstance(x, (tuple, list)) else x


def _to_tuples(x: Any) -> Any:
    return tuple(_to_tuples(v) for v in x) if isinstance(x, (tuple, list)) else x


def atomic_save(obj: Any, path: str | os.PathLike) -> Path:
    """``torch.save`` atomically (temp file + fsync + ``os.replace``)."""
    return atomic_write(path, lambda tmp: torch.save(obj, tmp))


def update_latest(target: str | os.PathLike) -> Path:
    """Point ``<folder>/latest.pt`` at ``target`` (relative symlink; atomic copy as fallback)."""
    target = Path(target)
    latest = target.with_name(LATEST)
    tmp = target.with_name(f".{LATEST}.{os.getpid()}.tmp")
    tmp.unlink(missing_ok=True)
    try:
        os.symlink(target.name, tmp)
        os.replace(tmp, latest)
    except OSError:
        tmp.unlink(missing_ok=True)
        shutil.copyfile(target, tmp)
        os.replace(tmp, latest)
    return latest


def load_torch_file(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> Any:
    """``torch.load(weights_only=True)`` with a clear ``ValueError`` for unreadable files."""
    path = Path(path)
    if path.is_dir():
        hint = [f for f in ("checkpoint.pt", "latest.pt", "policy.pt") if (path / f).is_file()]
        give = f": give {path / hint[0]}" if hint else ": give a .pt file in it"
        raise FileNotFoundError(f"{path} is a folder, not a checkpoint file{give}")
    if not path.is_file():
        raise FileNotFoundError(f"no such checkpoint file: {path}")
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # truncated zip, bad pickle, disallowed global, ...
        raise ValueError(
            f"cannot read checkpoint {path}: file is corrupt, truncated or not a weights-only "
            f"torch file ({type(e).__name__}: {e})"
        ) from e


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> dict:
    """Load and validate a training checkpoint written by ``Runner.save``."""
    data = load_torch_file(path, map_location)
    if not isinstance(data, dict):
        raise ValueError(f"checkpoint {path} does not hold a dict (got {type(data).__name__})")
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise ValueError(
            f"checkpoint {path} is missing keys {missing}; not a cassie_dash checkpoint"
        )
    if data["format"] != CHECKPOINT_FORMAT:
        raise ValueError(
            f"checkpoint {path} has format {data['format']!r}, want {CHECKPOINT_FORMAT!r}"
        )
    return data
