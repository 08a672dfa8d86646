"""Append a resumed run's metrics.csv to a whole learning curve.

Usage: python tools/merge_metrics.py CURVE RUN_METRICS [RUN_METRICS ...]
       python tools/merge_metrics.py --thin BEFORE EVERY CURVE

Each RUN_METRICS continues the curve from the iteration before its first row, as the trainer
continues it: a run resumed from an older checkpoint replaces the curve's rows past that point
(a dropped branch, said with its count), so the curve is one line of training. The header
must match, or extend the curve's with columns appended last (metrics.csv gaining a column:
the curve takes it, blank in its older rows); blank lines are skipped. The result is checked
(iterations strictly increasing) and written atomically over CURVE.
``--thin`` keeps, of the rows before iteration BEFORE, only every EVERY-th iteration (and the
last row before BEFORE), so a curve of every iteration stays a few MB.
"""

from __future__ import annotations

import csv
import io
import sys
from pathlib import Path

from cassie_dash.io import atomic_write


def read(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="") as f:
        rows = [r for r in csv.reader(f) if r]
    if not rows:
        raise ValueError(f"{path}: empty")
    return rows[0], rows[1:]


def merge(curve: Path, runs: list[Path]) -> tuple[int, int]:
    """Append each run from where it started; returns (rows appended, dropped-branch rows)."""
    header, rows = read(curve)
    added = dropped = 0
    for run in runs:
        run_header, run_rows = read(run)
        if run_header[: len(header)] == header and len(run_header) > len(header):
            # a run with newer columns (appended last): the curve takes them, blank before
            rows = [r + [""] * (len(run_header) - len(header)) for r in rows]
            header = run_header
        if run_header != header:
            raise ValueError(f"{run}: header differs from {curve}'s")
        if not run_rows:
            continue
        start = int(run_rows[0][0])
        kept = [r for r in rows if int(r[0]) < start]
        dropped += len(rows) - len(kept)
        rows = kept + run_rows
        added += len(run_rows)
    write(curve, header, rows)
    return added, dropped


def write(curve: Path, header: list[str], rows: list[list[str]]) -> None:
    """Check the iterations strictly increase, then replace CURVE atomically."""
    newline = "\r\n" if b"\r\n" in curve.read_bytes()[:4096] else "\n"  # keep the file's own
    its = [int(r[0]) for r in rows]
    if any(b <= a for a, b in zip(its, its[1:], strict=False)):
        raise ValueError("the curve's iterations are not strictly increasing")
    buf = io.StringIO(newline="")
    csv.writer(buf, lineterminator=newline).writerows([header, *rows])
    atomic_write(curve, lambda tmp: Path(tmp).write_bytes(buf.getvalue().encode()))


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
    n, dropped = merge(Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]])
    branch = f" (replacing {dropped} rows of a dropped branch)" if dropped else ""
    print(f"appended {n} rows to {sys.argv[1]}{branch}")
