"""Gait schedules: speed [m/s] -> (swing ratio, stride frequency [Hz]).

`HandTuned` is the lab's hand-tuned mapping (PRIOR_ART §2, osudrl/apex `update_speed`).
`Polynomial` is a fitted schedule (the gait-parameter search writes it as JSON): cubic
polynomials of ratio(v) and freq(v) valid over a speed range, clipped to valid gait values.
`Interpolated` is the search's per-speed result itself: the mean of the top-5 gaits at each
searched speed, linear in between. The cubic is the paper's smooth summary; it cannot follow a
ratio that jumps between the last two speeds, which the table keeps (docs/RESULTS.md).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import torch

from cassie_dash.io import atomic_write_text, read_json

RATIO_RANGE = (0.05, 0.95)
"""Valid swing ratios [-]."""
FREQ_RANGE = (0.5, 3.0)
"""Valid stride (cycle) frequencies [Hz]."""


class GaitSchedule(Protocol):
    """Maps a batch of speeds to gait parameters."""

    name: str

    def __call__(self, speed: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(N,) speeds -> ((N,) ratio, (N,) freq)."""


@dataclass(frozen=True)
class HandTuned:
    """r = 0.4 up to 1 m/s, +0.4/3 per m/s to 0.8 at 4 m/s (capped); f = 1.25 Hz up to 1 m/s,
    1.25 (1 + 0.25 (v - 1)) to 1.875 Hz at 3 m/s, constant above."""

    name: str = "hand"

    def __call__(self, speed: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        v = speed.clamp(min=0.0)
        ratio = (0.4 + 0.4 * (v - 1.0) / 3.0).clamp(0.4, 0.8)
        freq = (1.25 * (1.0 + 0.25 * (v - 1.0))).clamp(1.25, 1.875)
        return ratio, freq


def swing_height(speed: torch.Tensor) -> torch.Tensor:
    """Hand-tuned swing-foot height target [m]: 0.1 to 1 m/s, linear to 0.3 at 3 m/s."""
    return (0.1 + 0.1 * (speed - 1.0)).clamp(0.1, 0.3)


@dataclass(frozen=True)
class Polynomial:
    """ratio(v) = sum_k ratio_coef[k] v^k, freq(v) likewise (k = 0..degree), clipped."""

    ratio_coef: tuple[float, ...]
    """Coefficients of ratio(v), lowest order first."""
    freq_coef: tuple[float, ...]
    """Coefficients of freq(v) [Hz], lowest order first."""
    speed_range: tuple[float, float]
    """Speeds [m/s] the fit is valid over; outside, the speed is clamped into it."""
    name: str = "optimized"

    def __post_init__(self) -> None:
        lo, hi = self.speed_range
        if not (0.0 <= lo < hi < math.inf):
            raise ValueError(f"speed_range={self.speed_range}: need 0 <= lo < hi, finite")
        if not self.ratio_coef or not self.freq_coef:
            raise ValueError("ratio_coef and freq_coef must be non-empty")
        _check_finite("Polynomial", ratio_coef=self.ratio_coef, freq_coef=self.freq_coef)

    def __call__(self, speed: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        v = speed.clamp(*self.speed_range).to(torch.float64)
        ratio = sum(c * v**k for k, c in enumerate(self.ratio_coef))
        freq = sum(c * v**k for k, c in enumerate(self.freq_coef))
        ratio = torch.as_tensor(ratio).clamp(*RATIO_RANGE).to(speed.dtype)
        freq = torch.as_tensor(freq).clamp(*FREQ_RANGE).to(speed.dtype)
        return ratio, freq

    def save(self, path: str | Path, policy: dict | None = None) -> None:
        """Write as JSON, atomically; `policy`: the policy it was fitted on ({path, sha256}),
        recorded so that running another policy on it can be flagged (`fitted_on`)."""
        _save(self, path, policy)

    @classmethod
    def load(cls, path: str | Path) -> Polynomial:
        """Read a schedule JSON; wrong or missing fields give a clear error."""
        raw = read_json(path, "schedule file")
        need = {"ratio_coef", "freq_coef", "speed_range"}
        if not isinstance(raw, dict) or not need <= set(raw):
            got = sorted(raw) if isinstance(raw, dict) else type(raw).__name__
            raise ValueError(f"schedule file {path}: needs fields {sorted(need)}, got {got}")
        extra = set(raw) - need - {"name", "policy"}
        if extra:
            raise ValueError(f"schedule file {path}: unknown fields {sorted(extra)}")
        lo, hi = _numbers(path, raw, "speed_range", length=2)
        ratio_coef, freq_coef = _numbers(path, raw, "ratio_coef"), _numbers(path, raw, "freq_coef")
        try:
            return cls(
                ratio_coef=ratio_coef,
                freq_coef=freq_coef,
                speed_range=(lo, hi),
                name=str(raw.get("name", "optimized")),
            )
        except ValueError as e:
            raise ValueError(f"schedule file {path}: {e}") from None


@dataclass(frozen=True)
class Interpolated:
    """ratio(v), freq(v) linear between knots (speeds ascending); clamped to the end knots."""

    speeds: tuple[float, ...]
    """Knot speeds [m/s], strictly ascending."""
    ratio: tuple[float, ...]
    """Swing ratio at each knot [-]."""
    freq: tuple[float, ...]
    """Stride frequency at each knot [Hz]."""
    name: str = "table"

    def __post_init__(self) -> None:
        n = len(self.speeds)
        if n < 2 or len(self.ratio) != n or len(self.freq) != n:
            raise ValueError(
                f"Interpolated: need >= 2 knots and equal lengths, got speeds {n}, "
                f"ratio {len(self.ratio)}, freq {len(self.freq)}"
            )
        _check_finite("Interpolated", speeds=self.speeds, ratio=self.ratio, freq=self.freq)
        if any(b <= a for a, b in zip(self.speeds[:-1], self.speeds[1:], strict=True)):
            raise ValueError(f"Interpolated.speeds={self.speeds}: must be strictly ascending")

    def __call__(self, speed: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        knots = torch.tensor(self.speeds, dtype=torch.float64)
        v = speed.to(torch.float64).clamp(float(knots[0]), float(knots[-1]))
        i = (torch.searchsorted(knots, v, right=True) - 1).clamp(0, len(knots) - 2)
        w = (v - knots[i]) / (knots[i + 1] - knots[i])

        def lerp(values: tuple[float, ...]) -> torch.Tensor:
            y = torch.tensor(values, dtype=torch.float64)
            return y[i] + w * (y[i + 1] - y[i])

        ratio = lerp(self.ratio).clamp(*RATIO_RANGE).to(speed.dtype)
        freq = lerp(self.freq).clamp(*FREQ_RANGE).to(speed.dtype)
        return ratio, freq

    def save(self, path: str | Path, policy: dict | None = None) -> None:
        """Write as JSON, atomically; `policy`: the policy it was fitted on ({path, sha256}),
        recorded so that running another policy on it can be flagged (`fitted_on`)."""
        _save(self, path, policy)


def load(path: str | Path) -> Polynomial | Interpolated:
    """Read a schedule JSON of either kind (told apart by its fields)."""
    raw = read_json(path, "schedule file")
    if isinstance(raw, dict) and "speeds" in raw:
        need = {"speeds", "ratio", "freq"}
        missing, extra = need - set(raw), set(raw) - need - {"name", "policy"}
        if missing or extra:
            raise ValueError(
                f"schedule file {path}: needs exactly {sorted(need)} (+ name, policy); "
                f"missing {sorted(missing)}, unknown {sorted(extra)}"
            )
        speeds, ratio, freq = (_numbers(path, raw, k) for k in ("speeds", "ratio", "freq"))
        try:
            return Interpolated(
                speeds=speeds,
                ratio=ratio,
                freq=freq,
                name=str(raw.get("name", "table")),
            )
        except ValueError as e:
            raise ValueError(f"schedule file {path}: {e}") from None
    return Polynomial.load(path)


def _numbers(path: str | Path, raw: dict, key: str, length: int | None = None) -> tuple[float, ...]:
    """`raw[key]` as floats: a JSON list of numbers (of `length` items if given), else a
    ValueError naming the file, the field and its value."""
    v = raw[key]
    ok = isinstance(v, list) and all(
        isinstance(x, int | float) and not isinstance(x, bool) for x in v
    )
    if not ok or (length is not None and len(v) != length):
        want = "a list of numbers" if length is None else f"a list of {length} numbers"
        raise ValueError(f"schedule file {path}: {key}={v!r}: needs {want}")
    return tuple(float(x) for x in v)


def _check_finite(owner: str, **fields: tuple[float, ...]) -> None:
    """ValueError for a field with a NaN or infinite entry (it would make a NaN gait)."""
    for key, values in fields.items():
        if not all(math.isfinite(x) for x in values):
            raise ValueError(f"{owner}.{key}={values}: every entry must be a finite number")


def _save(schedule: Any, path: str | Path, policy: dict | None) -> None:
    data = asdict(schedule) | ({"policy": policy} if policy else {})
    atomic_write_text(Path(path), json.dumps(data, indent=2))


SHIPPED = {"optimized": "schedule_optimized.json", "table": "schedule_table.json"}
"""Named schedules shipped in `policies/` (copies of a search's schedule.json / table.json)."""


def schedule_path(spec: str | None, default_dir: Path | None = None) -> Path | None:
    """The JSON file a schedule spec names (None for the hand-tuned one)."""
    if spec in (None, "hand"):
        return None
    if spec in SHIPPED:
        base = default_dir or Path(__file__).resolve().parents[3] / "policies"
        return base / SHIPPED[spec]
    p = Path(spec)
    if p.is_dir():
        raise ValueError(
            f"schedule {spec!r} is a folder: give 'hand', 'optimized', 'table' or a JSON file"
        )
    if not p.is_file():
        raise ValueError(
            f"schedule {spec!r}: not 'hand', 'optimized', 'table' or an existing JSON file"
        )
    return p


def resolve(spec: str | None, default_dir: Path | None = None) -> GaitSchedule:
    """'hand' (or None) -> HandTuned; 'optimized' -> the shipped cubic fit; 'table' -> the
    shipped per-speed top-5 means; else a JSON path of either kind."""
    path = schedule_path(spec, default_dir)
    return HandTuned() if path is None else load(path)


def past_its_range(schedule: GaitSchedule, speeds: Sequence[float]) -> str | None:
    """A note if a commanded speed lies above the speeds a fitted or tabled schedule covers
    (None if not): it then runs the gait of its top speed, clamped. Below is expected (the
    dash's ramp from standing); the hand-tuned schedule covers every speed."""
    if isinstance(schedule, Polynomial):
        top = schedule.speed_range[1]
    elif isinstance(schedule, Interpolated):
        top = schedule.speeds[-1]
    else:
        return None
    past = sorted({float(v) for v in speeds if v > top + 1e-9})
    if not past:
        return None
    given = ", ".join(f"{v:g}" for v in past)
    return (
        f"speed {given} m/s is past the {schedule.name} schedule's top speed {top:g} m/s (the "
        "fastest its search kept a gait at): it runs that speed's gait"
    )


def fitted_on(spec: str | None, default_dir: Path | None = None) -> dict | None:
    """The policy ({path, sha256}) a schedule's search was run on, if its file records it
    (the hand-tuned schedule belongs to no policy)."""
    path = schedule_path(spec, default_dir)
    if path is None:
        return None
    raw = read_json(path, "schedule file")
    policy = raw.get("policy") if isinstance(raw, dict) else None
    return policy if isinstance(policy, dict) else None
