"""Scoring and fitting of a gait-parameter search (`analysis.search`), pure numpy: costs
normalized by their mean over the surviving combinations (an undefined cost of transport left
out, and scored as the worst), score = 1 / (1 + sum of normalized costs) (0 for a fall), top k
per speed, and the schedules through the top points (least-squares polynomial; per-speed mean
table)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from cassie_dash.gait.schedule import Interpolated, Polynomial

COST_NAMES = ("speed_error", "cot", "torque", "motor_speed")
"""Raw cost columns, in grid.csv order."""


UNDEFINED_WORST = ("cot",)
"""Costs that may be undefined (NaN) for a surviving combination: the cost of transport, under
`rollout.COT_MIN_DISTANCE` covered. Such a value is left out of the normalizing mean and
normalized to the worst (largest) of that cost among the survivors where it is defined."""


def normalize_costs(raw: Mapping[str, np.ndarray], fell: np.ndarray) -> dict[str, np.ndarray]:
    """Each cost / its mean over the combinations that did not fall (`<name>_norm` columns).

    An undefined cost of transport (NaN: the combination stepped in place, drifted or went
    backward) is left out of the mean, so one such survivor cannot rescale the others', and
    its normalized cot is the worst defined one among the survivors (1, the mean, if none is
    defined). Worst rather than excluded: a gait that does not cover the distance cannot win on
    cot, yet is still ranked by its speed error, torque and motor speed (which already punish
    it), and a speed whose every gait is undefined (a target of 0 m/s) keeps its top k. The raw
    `cot` column stays NaN, so grid.csv tells which were undefined."""
    ok = ~np.asarray(fell, dtype=bool)
    out = {}
    for k in COST_NAMES:
        c = np.asarray(raw[k], dtype=float)
        if not ok.any():
            out[f"{k}_norm"] = np.full_like(c, np.nan)
            continue
        have = ok & ~np.isnan(c)
        mean = float(np.mean(c[have])) if have.any() else float("nan")
        norm = c / max(mean, 1e-12)
        if k in UNDEFINED_WORST:
            worst = float(np.max(norm[have])) if have.any() else 1.0
            norm = np.where(ok & np.isnan(c), worst, norm)
        out[f"{k}_norm"] = norm
    return out


def scores(norm: Mapping[str, np.ndarray], fell: np.ndarray) -> np.ndarray:
    """1 / (1 + sum of normalized costs); 0 where fell (or a cost is not finite)."""
    total = sum(np.asarray(norm[f"{k}_norm"], dtype=float) for k in COST_NAMES)
    s = 1.0 / (1.0 + total)
    return np.where(np.asarray(fell, dtype=bool) | ~np.isfinite(s), 0.0, s)


def top_ranks(speed: np.ndarray, score: np.ndarray, fell: np.ndarray, k: int) -> np.ndarray:
    """(M,) rank 1..k of each of the k best non-fallen combinations per speed, 0 elsewhere.

    Ties keep grid order (stable sort)."""
    rank = np.zeros(len(speed), dtype=int)
    for v in np.unique(speed):
        idx = np.flatnonzero((speed == v) & ~np.asarray(fell, dtype=bool))
        best = idx[np.argsort(-score[idx], kind="stable")][:k]
        rank[best] = np.arange(1, len(best) + 1)
    return rank


def fit_schedule(speed: np.ndarray, ratio: np.ndarray, freq: np.ndarray, degree: int = 3):
    """Least-squares polynomials ratio(v), freq(v) (lowest order first) -> `Polynomial`.

    The degree drops to (distinct speeds - 1) when there are too few speeds; needs >= 2."""
    speed = np.asarray(speed, dtype=float)
    distinct = np.unique(speed)
    if len(distinct) < 2:
        raise ValueError(f"schedule fit: need points at >= 2 speeds, got {distinct.tolist()}")
    deg = min(degree, len(distinct) - 1)
    basis = speed[:, None] ** np.arange(deg + 1)
    rc = np.linalg.lstsq(basis, np.asarray(ratio, dtype=float), rcond=None)[0]
    fc = np.linalg.lstsq(basis, np.asarray(freq, dtype=float), rcond=None)[0]
    return Polynomial(
        ratio_coef=tuple(float(c) for c in rc),
        freq_coef=tuple(float(c) for c in fc),
        speed_range=(float(distinct[0]), float(distinct[-1])),
    )


def table_schedule(speed: np.ndarray, ratio: np.ndarray, freq: np.ndarray) -> Interpolated:
    """Per distinct speed, the mean ratio and freq of its points -> `Interpolated`; needs >= 2."""
    speed = np.asarray(speed, dtype=float)
    knots = np.unique(speed)
    if len(knots) < 2:
        raise ValueError(f"schedule table: need points at >= 2 speeds, got {knots.tolist()}")
    at = [speed == v for v in knots]
    return Interpolated(
        speeds=tuple(float(v) for v in knots),
        ratio=tuple(float(np.mean(np.asarray(ratio, dtype=float)[m])) for m in at),
        freq=tuple(float(np.mean(np.asarray(freq, dtype=float)[m])) for m in at),
    )


def score_table(grid: Mapping[str, np.ndarray], raw: Mapping[str, np.ndarray], k: int) -> dict:
    """grid.csv columns: the grid, raw and normalized costs, score, fell, rank (0 = not top)."""
    fell = np.asarray(raw["fell"], dtype=bool)
    norm = normalize_costs(raw, fell)
    score = scores(norm, fell)
    table = dict(grid) | {c: np.asarray(raw[c]) for c in ("mean_speed", *COST_NAMES)}
    table |= norm | {"score": score, "fell": fell.astype(int)}
    table["rank"] = top_ranks(np.asarray(grid["speed"]), score, fell, k)
    return table
