"""Resumable chunked studies: each finished chunk's results are saved under the output folder as
soon as it ends, so an interrupted study (a gait search, a factor study: minutes of rollouts
on a laptop) restarts where it stopped instead of from the first chunk.

A chunk file records a key: the hash of what produced it (the policy's weights, the study's
config, the MuJoCo version) and of the chunk's own inputs (its combinations). A file whose key
differs (another policy, another grid, other chunking) is ignored and overwritten, never
mixed in. Files are written atomically (`io.atomic_write`) and read without pickle; the folder
is removed once the study's outputs are written.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cassie_dash.io import atomic_write

KEY_FIELD = "_chunk_key"
"""Name of the key's entry in a chunk file (result columns may not use it)."""


def study_key(**parts: Any) -> str:
    """Hash of a study's identity (JSON-able parts: policy hash, config, versions)."""
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


class ChunkCache:
    """Chunk results of one study, one `.npz` per chunk under `folder`."""

    def __init__(self, folder: str | Path, key: str):
        self.folder, self.key = Path(folder), key

    def _path(self, i: int) -> Path:
        return self.folder / f"chunk{i:05d}.npz"

    def _chunk_key(self, job: Mapping[str, Any]) -> str:
        """The study key and the chunk's array inputs (its combinations)."""
        h = hashlib.sha256(self.key.encode())
        for name in sorted(job):
            v = job[name]
            if isinstance(v, np.ndarray):
                h.update(name.encode())
                h.update(str(v.dtype).encode())
                h.update(np.ascontiguousarray(v).tobytes())
        return h.hexdigest()

    def load(self, i: int, job: Mapping[str, Any]) -> dict[str, np.ndarray] | None:
        """Chunk i's saved results if they were made by this study from these inputs."""
        path = self._path(i)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                if KEY_FIELD not in z.files or str(z[KEY_FIELD]) != self._chunk_key(job):
                    return None
                return {k: z[k] for k in z.files if k != KEY_FIELD}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile):  # unreadable: run it again
            return None

    def save(self, i: int, job: Mapping[str, Any], result: Mapping[str, np.ndarray]) -> None:
        """Write chunk i's results atomically with its key."""
        if KEY_FIELD in result:
            raise ValueError(f"result column {KEY_FIELD!r} is reserved for the chunk key")
        arrays = {k: np.asarray(v) for k, v in result.items()}
        arrays[KEY_FIELD] = np.asarray(self._chunk_key(job))

        def write(tmp: str) -> None:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

        atomic_write(self._path(i), write)

    def clear(self) -> None:
        """Remove the folder (the study finished and wrote its outputs)."""
        shutil.rmtree(self.folder, ignore_errors=True)
