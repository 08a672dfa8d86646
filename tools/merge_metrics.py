"""Append a resumed run's metrics.csv to a whole learning curve.

Usage: python tools/merge_metrics.py CURVE RUN_METRICS [RUN_METRICS ...]
       python tools/merge_metrics.py --thin BEFORE EVERY CURVE

Rows of each RUN_METRICS with an iteration past the curve's last are appended (a resumed run
repeats nothing, but a run resumed from an older checkpoint would); the header must match. The
result is checked (iterations strictly increasing) and written atomically over CURVE.
``--thin`` keeps, of the rows before iteration BEFORE, only every EVERY-th iteration (and the
last row before BEFORE), so a curve of every iteration stays a few MB.
"""

from __future__ import annotations

import csv
import os
import sys
import tempfile
from pathlib import Path


def read(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty")
    return rows[0], rows[1:]


def merge(curve: Path, runs: list[Path]) -> int:
    header, rows = read(curve)
    added = 0
    for run in runs:
        run_header, run_rows = read(run)
        if run_header != header:
            raise ValueError(f"{run}: header differs from {curve}'s")
        last = int(rows[-1][0]) if rows else -1
        new = [r for r in run_rows if int(r[0]) > last]
        rows += new
        added += len(new)
    write(curve, header, rows)
    return added


def write(curve: Path, header: list[str], rows: list[list[str]]) -> None:
    """Check the iterations strictly increase, then replace CURVE atomically."""
    newline = "\r\n" if b"\r\n" in curve.read_bytes()[:4096] else "\n"  # keep the file's own
    its = [int(r[0]) for r in rows]
    if any(b <= a for a, b in zip(its, its[1:], strict=False)):
        raise ValueError("the curve's iterations are not strictly increasing")
    fd, tmp = tempfile.mkstemp(dir=curve.parent, suffix=".csv.tmp")
    os.chmod(tmp, curve.stat().st_mode & 0o777)  # mkstemp makes 0600; keep the curve's mode
    with os.fdopen(fd, "w", newline="") as f:
        csv.writer(f, lineterminator=newline).writerows([header, *rows])
    os.replace(tmp, curve)


def thin(curve: Path, before: int, every: int) -> int:
    """Keep every ``every``-th iteration before ``before`` (and the last); return rows dropped."""
    if every < 1:
        raise ValueError(f"EVERY must be >= 1, got {every}")
    header, rows = read(curve)
    its = [int(r[0]) for r in rows]
    keep = [
        r
        for i, r in enumerate(rows)
        if its[i] >= before or its[i] % every == 0 or i + 1 == len(rows) or its[i + 1] >= before
    ]
    write(curve, header, keep)
    return len(rows) - len(keep)


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--thin":
        n = thin(Path(sys.argv[4]), int(sys.argv[2]), int(sys.argv[3]))
        print(f"dropped {n} rows of {sys.argv[4]}")
        sys.exit(0)
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    n = merge(Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]])
    print(f"appended {n} rows to {sys.argv[1]}")
