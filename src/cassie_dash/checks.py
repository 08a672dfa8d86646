"""Config validation shared by every layer: a bad value fails on construction with its name
and allowed range (a leaf module, like `io`: it imports nothing of the package)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping


def check_ranges(
    owner: str, checks: Mapping[str, tuple[float, float, float]], open_low: Iterable[str] = ()
) -> None:
    """Raise ``ValueError`` for the first ``name: (value, lo, hi)`` outside ``[lo, hi]``.

    NaN is outside every range. Names in ``open_low`` use ``(lo, hi]``. The message reads
    ``Owner.name=value: allowed range [lo, hi]``."""
    open_low = set(open_low)
    for name, (v, lo, hi) in checks.items():
        is_open = name in open_low
        if not ((lo < v) if is_open else (lo <= v)) or not v <= hi:
            bracket = "(" if is_open else "["
            raise ValueError(f"{owner}.{name}={v}: allowed range {bracket}{lo}, {hi}]")
