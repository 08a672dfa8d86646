"""The shared range check (closed and open ends, NaN, the message) and the CSV writer."""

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


def test_csv_text_keeps_small_values() -> None:
    """Floats to 4 decimals, but a p-value of 2e-6 is not written as 0 (stop_pairs.csv)."""
    from cassie_dash.io import csv_text

    text = csv_text([{"a": 1.23456, "p": 1.9073e-06, "z": 0.0, "n": 3, "neg": -2.5e-4}])
    assert text.splitlines() == ["a,p,z,n,neg", "1.2346,1.91e-06,0.0000,3,-0.00025"]
