"""Human running reference curves (2.5-9.5 m/s) for the mechanics comparison.

Sources (values in `human_data.json`, each labelled with its source):

Measured
  - step frequency and contact time t_c at 3.5, 5.2, 7.0, 9.0 m/s (Dorn, Schache & Pandy 2012,
    approximate); between and beyond those speeds they are interpolated piecewise linearly in
    speed, and extrapolated linearly from the end segments (2.5-3.5 and 9.0-9.5 m/s).
  - mean vertical force during contact F/W: regression 1.27 + 0.105 v (Weyand & Davis 2005, men,
    within subjects across speeds); applied over the whole range. Also shipped: women's and the
    across-runner top-speed regression of Weyand et al. 2000.
  - single points at top speed (Weyand et al. 2000 at 9.25 m/s; Weyand et al. 2010 at 9.2 m/s),
    drawn as markers.

Derived (identities of steady running, per step)
  - step time t_s = 1 / step frequency; aerial time t_a = t_s - t_c;
  - stride frequency = step frequency / 2; stride length = v / stride frequency;
  - swing time = t_c + 2 t_a; aerial x 2 = 2 t_a;
  - GRF_eff = F/W - 1 (from the regression) and, as a check, GRF_eff_identity = t_a / t_c;
  - effective impulse = GRF_eff x t_c (and the identity version, which equals t_a).
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

HUMAN_SPEEDS = np.round(np.arange(2.5, 9.5 + 1e-9, 0.5), 9)
"""Default speeds [m/s] of the human curves."""


@lru_cache(maxsize=1)
def load_human_data() -> dict[str, Any]:
    """The packaged reference numbers (human_data.json)."""
    text = resources.files("cassie_dash.analysis").joinpath("human_data.json").read_text()
    return json.loads(text)


def interp_extrap(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation through (xp, fp), extended linearly past both ends."""
    x, xp, fp = (np.asarray(a, dtype=float) for a in (x, xp, fp))
    y = np.interp(x, xp, fp)
    lo, hi = x < xp[0], x > xp[-1]
    y[lo] = fp[0] + (x[lo] - xp[0]) * (fp[1] - fp[0]) / (xp[1] - xp[0])
    y[hi] = fp[-1] + (x[hi] - xp[-1]) * (fp[-1] - fp[-2]) / (xp[-1] - xp[-2])
    return y


def force_regression(source: str = "weyand2005", group: str = "men") -> tuple[float, float]:
    """(intercept, slope per m/s) of F/W = a + b v from the data file."""
    for r in load_human_data()["force_regressions"]:
        if r["source"] == source and r["group"] == group:
            return float(r["intercept"]), float(r["slope_per_m_s"])
    raise ValueError(f"no force regression for source={source!r}, group={group!r}")


def human_curves(speeds: np.ndarray | None = None, group: str = "men") -> dict[str, np.ndarray]:
    """Columns of human running mechanics vs speed (see the module docstring for the sources)."""
    v = np.asarray(HUMAN_SPEEDS if speeds is None else speeds, dtype=float)
    dorn = load_human_data()["dorn2012_table"]
    xs = np.asarray(dorn["speed_m_s"])
    step_freq = interp_extrap(v, xs, dorn["step_frequency_steps_per_s"])
    t_c = interp_extrap(v, xs, dorn["contact_time_s"])
    t_a = 1.0 / step_freq - t_c
    stride_freq = step_freq / 2.0
    a, b = force_regression("weyand2005", group)
    grf = a + b * v - 1.0
    return {
        "speed": v,
        "step_frequency": step_freq,
        "stride_frequency": stride_freq,
        "stride_length": v / stride_freq,
        "contact_time": t_c,
        "aerial_time": t_a,
        "aerial_x2": 2.0 * t_a,
        "swing_time": t_c + 2.0 * t_a,
        "grf_eff": grf,
        "effective_impulse": grf * t_c,
        "grf_eff_identity": t_a / t_c,
        "effective_impulse_identity": t_a,
    }


def human_points() -> list[dict[str, Any]]:
    """The single top-speed measurements with a speed, in figure keys (grf_eff = F/W - 1)."""
    out = []
    for p in load_human_data()["points"]:
        if p.get("speed_m_s") is None:
            continue
        q: dict[str, Any] = {"speed": p["speed_m_s"], "label": p["source"]}
        if "contact_time_s" in p:
            q["contact_time"] = p["contact_time_s"]
        if "aerial_time_s" in p:
            q["aerial_x2"] = 2.0 * p["aerial_time_s"]
        if "force_over_weight" in p:
            q["grf_eff"] = p["force_over_weight"] - 1.0
            if "contact_time_s" in p:
                q["effective_impulse"] = q["grf_eff"] * p["contact_time_s"]
        out.append(q)
    return out
