"""Atomic file writes: a temp file beside the target, fsync, then a rename, so a reader (or a
crash) never sees a half-written checkpoint or result; and the CSV text of result rows."""

from __future__ import annotations

import csv
import io
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call `write(tmp_path)`, fsync the temp file, then rename it over `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write `text` to `path` atomically."""
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def check_out(path: str | os.PathLike, kind: str, flag: str = "--out") -> None:
    """Refuse an output path that cannot be written, before the work that fills it: a folder
    (`kind` "dir") that is a file, a file (`kind` "file") that is a folder, or either below a
    file (ValueError naming the flag and the path)."""
    p = Path(path)
    if kind == "dir" and p.exists() and not p.is_dir():
        raise ValueError(f"{flag} {path}: exists and is not a folder")
    if kind == "file" and p.is_dir():
        raise ValueError(f"{flag} {path}: is a folder; give a file name")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"{flag} {path}: {parent} is a file, not a folder")
            break


def read_json(path: str | os.PathLike, what: str) -> object:
    """Parse a JSON file; a file that is not JSON is a ValueError naming `what` and the path."""
    import json

    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{what} {path}: not a JSON file ({e})") from None
    except IsADirectoryError:
        raise ValueError(f"{what} {path}: is a folder, not a JSON file") from None


def csv_text(rows: list[dict[str, Any]]) -> str:
    """CSV of dict rows (the first row's keys are the header; floats to 4 decimals, or 3
    significant digits below 1e-3, so that a small value such as a p-value of 2e-6 is not
    written as 0)."""
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (_num(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def _num(v: float) -> str:
    return f"{v:.3g}" if 0.0 < abs(v) < 1e-3 else f"{v:.4f}"
