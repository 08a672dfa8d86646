"""Human reference curves: the source numbers come back at the source speeds; identities hold."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from cassie_dash.analysis.human import (
    HUMAN_SPEEDS,
    human_curves,
    human_points,
    interp_extrap,
    load_human_data,
)

PRIOR_ART = Path(__file__).resolve().parents[2] / "shared" / "reference" / "PRIOR_ART.md"
DORN_V = np.array([3.5, 5.2, 7.0, 9.0])
DORN_STEP_FREQ = np.array([2.73, 2.92, 3.21, 3.84])
DORN_CONTACT = np.array([0.26, 0.19, 0.155, 0.12])


def test_curves_reproduce_dorn_at_its_speeds() -> None:
    h = human_curves(DORN_V)
    np.testing.assert_allclose(h["step_frequency"], DORN_STEP_FREQ, rtol=1e-12)
    np.testing.assert_allclose(h["contact_time"], DORN_CONTACT, rtol=1e-12)
    t_a = 1.0 / DORN_STEP_FREQ - DORN_CONTACT
    np.testing.assert_allclose(h["aerial_time"], t_a, rtol=1e-12)
    np.testing.assert_allclose(h["stride_frequency"], DORN_STEP_FREQ / 2)
    np.testing.assert_allclose(h["stride_length"], 2 * DORN_V / DORN_STEP_FREQ)
    np.testing.assert_allclose(h["swing_time"], DORN_CONTACT + 2 * t_a)
    np.testing.assert_allclose(h["aerial_x2"], 2 * t_a)
    np.testing.assert_allclose(h["grf_eff_identity"], t_a / DORN_CONTACT)
    np.testing.assert_allclose(h["effective_impulse_identity"], t_a)


def test_grf_follows_weyand_davis_regression() -> None:
    v = np.array([3.0, 6.0, 9.0])
    h = human_curves(v)
    np.testing.assert_allclose(h["grf_eff"], 1.27 + 0.105 * v - 1.0)
    np.testing.assert_allclose(h["effective_impulse"], h["grf_eff"] * h["contact_time"])
    women = human_curves(v, group="women")
    np.testing.assert_allclose(women["grf_eff"], 1.24 + 0.106 * v - 1.0)


def test_default_range_and_linear_extrapolation() -> None:
    assert HUMAN_SPEEDS[0] == 2.5 and HUMAN_SPEEDS[-1] == 9.5 and len(HUMAN_SPEEDS) == 15
    h = human_curves()
    assert np.all(np.isfinite(h["contact_time"])) and np.all(h["aerial_time"] > 0)
    # 2.5 m/s: one step beyond the 3.5-5.2 segment, extended along its slope
    slope = (0.19 - 0.26) / (5.2 - 3.5)
    assert h["contact_time"][0] == pytest.approx(0.26 - slope)
    np.testing.assert_allclose(interp_extrap([0.0, 1.5, 4.0], [1.0, 2.0], [1.0, 3.0]),
                               [-1.0, 2.0, 7.0])  # fmt: skip


def test_top_speed_points_and_sources() -> None:
    pts = {p["label"]: p for p in human_points()}
    assert pts["weyand2000"]["speed"] == 9.25
    assert pts["weyand2000"]["contact_time"] == 0.107
    assert pts["weyand2000"]["grf_eff"] == pytest.approx(1.14)
    assert pts["weyand2010"]["aerial_x2"] == pytest.approx(0.238)
    data = load_human_data()
    keys = set(data["sources"])
    labelled = [data["dorn2012_table"], data["dorn2012_changes"], *data["force_regressions"]]
    for entry in [*labelled, *data["points"]]:
        assert entry["source"] in keys and entry["kind"]
    w2000 = next(r for r in data["force_regressions"] if r["source"] == "weyand2000")
    assert (w2000["intercept"], w2000["slope_per_m_s"], w2000["r2"]) == (1.26, 0.101, 0.39)


@pytest.mark.skipif(not PRIOR_ART.is_file(), reason="shared reference notes not present")
def test_data_file_matches_the_prior_art_notes() -> None:
    text = PRIOR_ART.read_text().split("## 7.")[1]

    def row(label: str) -> list[float]:
        line = next(ln for ln in text.splitlines() if ln.startswith(f"| {label}"))
        return [float(c) for c in line.strip("|").split("|")[1:]]

    dorn = load_human_data()["dorn2012_table"]
    assert dorn["speed_m_s"] == row("speed")
    assert dorn["step_frequency_steps_per_s"] == row("step frequency")
    assert dorn["contact_time_s"] == row("contact time")
    flat = " ".join(text.split())
    found = re.findall(r"F/W = ([\d.]+) \+ ([\d.]+) v", flat)
    assert len(found) >= 2
    regs = load_human_data()["force_regressions"]
    for a, b in found:
        assert any(r["intercept"] == float(a) and r["slope_per_m_s"] == float(b) for r in regs)
    assert "contact 0.108 s" in flat and "aerial 0.119 s" in flat and "F/W 2.08" in flat
