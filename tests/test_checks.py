"""The shared range check: closed and open ends, NaN, the message."""

from __future__ import annotations

import pytest

from cassie_dash.checks import check_ranges


def test_inside_passes_and_ends_are_closed() -> None:
    check_ranges("C", {"a": (0.0, 0.0, 1.0), "b": (1.0, 0.0, 1.0), "n": (3, 1, 3)})


@pytest.mark.parametrize(
    ("value", "open_low", "msg"),
    [
        (-0.5, (), r"C.a=-0.5: allowed range \[0.0, 1.0\]"),
        (1.5, (), r"C.a=1.5: allowed range \[0.0, 1.0\]"),
        (float("nan"), (), r"C.a=nan: allowed range"),
        (float("inf"), (), r"C.a=inf: allowed range"),
        (0.0, ("a",), r"C.a=0.0: allowed range \(0.0, 1.0\]"),
    ],
)
def test_outside_names_value_and_range(value: float, open_low: tuple, msg: str) -> None:
    with pytest.raises(ValueError, match=msg):
        check_ranges("C", {"ok": (0.5, 0.0, 1.0), "a": (value, 0.0, 1.0)}, open_low=open_low)
