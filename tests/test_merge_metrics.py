"""tools/merge_metrics.py: appending resumed runs and thinning a learning curve."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "merge_metrics.py"


def load_tool():
    spec = importlib.util.spec_from_file_location("merge_metrics", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def write_curve(path: Path, iterations: range, mark: int = 0) -> None:
    rows = [[i, 10 * i + mark] for i in iterations]
    with path.open("w", newline="") as f:
        csv.writer(f).writerows([["iteration", "samples"], *rows])


def iterations(path: Path) -> list[int]:
    with path.open(newline="") as f:
        return [int(r[0]) for r in list(csv.reader(f))[1:]]


def test_merge_continues_the_curve_where_each_run_started(tmp_path: Path) -> None:
    """A run resumed from an older checkpoint (3) replaces the curve's 4 and 5, a dropped
    branch, as the trainer would: the curve is the line the weights came from."""
    tool = load_tool()
    curve, run, later = tmp_path / "curve.csv", tmp_path / "run.csv", tmp_path / "later.csv"
    write_curve(curve, range(1, 6))
    write_curve(run, range(4, 9), mark=1)
    write_curve(later, range(9, 11), mark=1)
    with run.open("a") as f:
        f.write("\n")  # a blank line is skipped
    assert tool.merge(curve, [run, later]) == (7, 2)
    assert iterations(curve) == list(range(1, 11))
    with curve.open(newline="") as f:
        samples = [int(r[1]) for r in list(csv.reader(f))[1:]]
    assert samples == [10, 20, 30, *(10 * i + 1 for i in range(4, 11))]  # the run's 4 and 5


def test_a_run_with_newer_columns_extends_the_curve(tmp_path: Path) -> None:
    """metrics.csv gained columns (appended last): the curve takes them, blank in its older
    rows; a header that differs otherwise is refused."""
    tool = load_tool()
    curve, run, odd = tmp_path / "curve.csv", tmp_path / "run.csv", tmp_path / "odd.csv"
    write_curve(curve, range(1, 4))
    with run.open("w", newline="") as f:
        csv.writer(f).writerows([["iteration", "samples", "diverged"], [4, 40, 0], [5, 50, 1]])
    assert tool.merge(curve, [run]) == (2, 0)
    with curve.open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["iteration", "samples", "diverged"]
    assert rows[1:] == [
        ["1", "10", ""],
        ["2", "20", ""],
        ["3", "30", ""],
        ["4", "40", "0"],
        ["5", "50", "1"],
    ]
    with odd.open("w", newline="") as f:
        csv.writer(f).writerows([["samples", "iteration"], [60, 6]])
    with pytest.raises(ValueError, match="header differs"):
        tool.merge(curve, [odd])


def test_thin_keeps_every_nth_before_and_all_after(tmp_path: Path) -> None:
    tool = load_tool()
    curve = tmp_path / "curve.csv"
    write_curve(curve, range(1, 46))
    curve.chmod(0o644)
    dropped = tool.thin(curve, before=30, every=10)
    kept = iterations(curve)
    assert kept == [10, 20, 29, *range(30, 46)]
    assert dropped == 45 - len(kept)
    assert curve.stat().st_mode & 0o777 == 0o644  # the atomic rewrite keeps the file's mode
    with pytest.raises(ValueError, match="EVERY must be >= 1, got 0"):
        tool.thin(curve, before=30, every=0)
