"""Which randomized factor costs a running policy its footing: each factor of the dynamics
randomization drawn alone (the others nominal) and all but one (that one nominal).

A randomized evaluation that falls says nothing about why; a policy may hold every factor
alone and fall under their combination (docs/TRAINING.md, session 46). The variants are paired:
a variant's config differs from the reference only in the ranges it sets, `sample_params` draws
every factor's numbers whatever its range (a nominal range maps them to 1 or 0), and the
sensor noise, encoder offsets and start states come next from the same seeded stream, so world
i of a variant is its reference's robot except in the varied factor, and the two fall masks
are compared world by world with McNemar's exact test. Not so for `load` and `delay`, which
`sample_params` draws only where their range is not nominal: switching one of them moves every
later draw, so their variants are unpaired (compared by their Wilson intervals only).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
import torch

from cassie_dash.analysis.chunk_cache import ChunkCache
from cassie_dash.analysis.evaluate import run_evaluation
from cassie_dash.analysis.stats import mcnemar_p, wilson
from cassie_dash.sim.randomize import RandomizationConfig

FACTORS: dict[str, tuple[str, ...]] = {
    "friction": ("friction",),
    "mass": ("mass",),
    "load": ("load",),
    "com": ("com",),
    "damping": ("damping",),
    "spring": ("spring",),
    "pd": ("kp", "kd"),
    "efficiency": ("efficiency",),
    "contact": ("contact_stiffness",),
    "delay": ("delay",),
    "encoder": ("encoder_offset",),
}
"""Factor name -> the `RandomizationConfig` fields it sets (the PD gains go together)."""

UNPAIRED = ("load", "delay")
"""Factors drawn only where their range is not nominal: toggling one shifts the random stream."""

MODES = ("alone", "without")
"""`alone`: the factor drawn, the others nominal (against `noise only`); `without`: every
factor drawn but this one (against `all`)."""


def nominal_value(name: str) -> tuple[float, float] | float:
    """The value of a `RandomizationConfig` range field that draws the model as built."""
    if name in ("com", "encoder_offset"):
        return 0.0
    return (0.0, 0.0) if name == "delay" else (1.0, 1.0)


def _with(cfg: RandomizationConfig, names: Sequence[str], src: RandomizationConfig | None):
    """`cfg` with the fields `names` taken from `src` (None: their nominal values)."""
    vals = {n: (nominal_value(n) if src is None else getattr(src, n)) for n in names}
    return replace(cfg, **vals)


def drawn_factors(base: RandomizationConfig) -> list[str]:
    """The factors that `base` randomizes (a nominal range draws nothing worth a variant)."""
    out = []
    for factor, names in FACTORS.items():
        if factor == "load" and base.load_prob == 0.0:
            continue
        if any(getattr(base, n) != nominal_value(n) for n in names):
            out.append(factor)
    return out


@dataclass(frozen=True)
class Variant:
    """One randomization of the study."""

    label: str
    """`all`, `noise only`, `only FACTOR` or `without FACTOR`."""
    config: RandomizationConfig
    """What the evaluation draws."""
    reference: str | None
    """The label this variant is compared with (None for the two references)."""
    paired: bool = True
    """Whether its worlds are its reference's robots but for the varied factor (`UNPAIRED`)."""


def variants(base: RandomizationConfig, modes: Sequence[str] = MODES) -> list[Variant]:
    """The two references (`all` = base, `noise only` = every factor nominal) and, per drawn
    factor, `only F` and/or `without F`."""
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        raise ValueError(f"modes {list(modes)}: allowed {list(MODES)} (one or both)")
    base = replace(base, enabled=True)
    ranges = [f.name for f in fields(base) if f.name not in ("enabled", "load_prob")]
    quiet = _with(base, ranges, None)
    out = [Variant("all", base, None), Variant("noise only", quiet, None)]
    for factor in drawn_factors(base):
        names, paired = FACTORS[factor], factor not in UNPAIRED
        if "alone" in modes:
            out.append(Variant(f"only {factor}", _with(quiet, names, base), "noise only", paired))
        if "without" in modes:
            out.append(Variant(f"without {factor}", _with(base, names, None), "all", paired))
    return out


def compare_falls(fell: torch.Tensor, ref: torch.Tensor) -> dict[str, Any]:
    """Paired comparison of two (n,) fall masks over the same worlds: how many fell only in
    one of them and McNemar's exact p of the difference."""
    if fell.shape != ref.shape:
        raise ValueError(f"compare_falls: shapes {tuple(fell.shape)} vs {tuple(ref.shape)}")
    only, only_ref = int((fell & ~ref).sum()), int((ref & ~fell).sum())
    return {
        "fell_only_here": only,
        "fell_only_ref": only_ref,
        "p_mcnemar": mcnemar_p(only, only_ref),
    }


def compare_speeds(speed: torch.Tensor, ref: torch.Tensor, up: torch.Tensor) -> dict[str, Any]:
    """Paired speed difference over the worlds `up` that fell in neither variant: the mean of
    speed - ref [m/s] and the half-width of its normal 95 % interval (None under 2 worlds)."""
    d = (speed - ref)[up & speed.isfinite() & ref.isfinite()].double()
    if d.numel() < 2:
        return {"speed_vs_ref": None if d.numel() == 0 else round(float(d[0]), 3), "speed_ci": None}
    half = 1.959964 * float(d.std(unbiased=True)) / d.numel() ** 0.5
    return {"speed_vs_ref": round(float(d.mean()), 3), "speed_ci": round(half, 3)}


def variant_arrays(ev: Any) -> dict[str, np.ndarray]:
    """What the rows need of one variant's evaluation (`run_evaluation`'s result), as arrays a
    chunk file can hold: each world's fall and mean speed, each speed's mean speed."""
    return {
        "fell": ev.trace.fell.cpu().numpy().astype(bool),
        "world_speed": ev.world_speed.cpu().double().numpy(),
        "mean_speed": np.asarray([r.mean_speed for r in ev.rows], dtype=np.float64),
    }


def fall_rows(
    label: str, reference: str | None, speeds: Sequence[float], arr: dict, episodes: int
) -> list[dict[str, Any]]:
    """One row per speed of one variant (`variant_arrays` of its evaluation)."""
    rows = []
    for i, v in enumerate(speeds):
        fell = torch.as_tensor(arr["fell"][i * episodes : (i + 1) * episodes])
        k, m = int(fell.sum()), float(arr["mean_speed"][i])
        lo, hi = wilson(k, episodes)
        rows.append(
            {
                "variant": label,
                "command": float(v),
                "fell": f"{k}/{episodes}",
                "fell_fraction": round(k / episodes, 4),
                "fell_lo": round(lo, 3),  # Wilson 95 % interval of the fall rate
                "fell_hi": round(hi, 3),
                "mean_speed": None if m != m else round(m, 3),
                "reference": reference,
                "_fell": fell.clone(),
                "_speed": torch.as_tensor(arr["world_speed"][i * episodes : (i + 1) * episodes]),
            }
        )
    return rows


def factor_study(
    policy: Any,
    speeds: Sequence[float],
    base: RandomizationConfig,
    modes: Sequence[str] = MODES,
    episodes: int = 32,
    seed: int = 0,
    on_variant: Callable[[int, str], None] | None = None,
    cache: ChunkCache | None = None,
    **eval_kw: Any,
) -> list[dict[str, Any]]:
    """Evaluate every variant (`variants`) at each speed, `episodes` randomized worlds each
    (`run_evaluation` with `dr=True`; `eval_kw` passes seconds, ramp_s, schedule, ...), and
    compare each variant's falls and speeds with its reference's, world by world. With a
    `cache` (keyed by everything else the study depends on), each finished variant is saved
    as it ends and one saved from these inputs is read back instead of evaluated: a resume."""
    rows: list[dict[str, Any]] = []
    for i, var in enumerate(variants(base, modes)):
        job = {"variant": np.asarray(var.label), "config": np.asarray(repr(var.config))}
        arr = None if cache is None else cache.load(i, job)
        if arr is None:
            if on_variant is not None:  # a progress hook: variant i is starting
                on_variant(i, var.label)
            ev = run_evaluation(
                policy, list(speeds), episodes=episodes, dr=True, randomization=var.config,
                seed=seed, **eval_kw,
            )  # fmt: skip
            arr = variant_arrays(ev)
            if cache is not None:
                cache.save(i, job, arr)
        rows += [
            r | {"paired": var.paired if var.reference else None}
            for r in fall_rows(var.label, var.reference, speeds, arr, episodes)
        ]
    by_key = {(r["variant"], r["command"]): r for r in rows}
    for r in rows:
        ref = r["reference"]
        blank = {"fell_only_here": None, "fell_only_ref": None, "p_mcnemar": None}
        blank |= {"speed_vs_ref": None, "speed_ci": None}
        if ref is None or not r["paired"]:
            r.update(blank)
            continue
        other = by_key[(ref, r["command"])]
        r.update(compare_falls(r["_fell"], other["_fell"]))
        r.update(compare_speeds(r["_speed"], other["_speed"], ~r["_fell"] & ~other["_fell"]))
    for r in rows:
        del r["_fell"], r["_speed"]
    return rows
