"""Gait phases for the dash: start, crossing and apex phases estimated from synthetic traces,
phase lock, the phases file, and the stop clock's apex phases."""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np
import pytest

from cassie_dash.dash.phases import GaitPhases, circular_median, estimate_phases, phase_lock

from .dash_fakes import DT


def synthetic_gait(offsets, steps=600, noise=0.0, seed=0, step_hz=1.25):
    """Left stance on [0, 0.6) (ratio 0.4), right half a cycle later; GRF = 400 sin bump over
    stance (crossings at 0.05 left-loading, 0.55 right-loading); swing height a sin bump with
    its apex at 0.8 of the foot's own phase. The clock runs at 1.25 Hz, the feet at `step_hz`."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps)[:, None] * DT
    phase = np.remainder(t * 1.25 + np.asarray(offsets)[None], 1.0)
    gait = np.remainder(t * step_hz + np.asarray(offsets)[None], 1.0)
    fp = np.stack([gait, np.remainder(gait + 0.5, 1.0)], axis=-1)
    grf = np.where(fp < 0.6, 400 * np.sin(np.pi * np.minimum(fp, 0.6) / 0.6), 0.0)
    z = np.where(fp >= 0.6, 0.1 * np.sin(np.pi * (fp - 0.6) / 0.4), 0.0) + 0.05
    grf = grf + noise * rng.standard_normal(grf.shape) * (grf > 0)
    z = z + 0.1 * noise / 400 * rng.standard_normal(z.shape)
    return phase, grf, z


def test_phase_estimation_recovers_known_phases() -> None:
    phase, grf, z = synthetic_gait([0.0, 0.013, 0.29, 0.71], noise=5.0)
    valid = np.ones(phase.shape, dtype=bool)
    valid[:40] = False  # settle
    est = estimate_phases(phase, grf, z, valid, ratio=0.4)
    assert est.swing_source == "contact" and min(est.n_swings) > 50
    assert abs(est.start_phase - 0.05) < 0.01 and abs(est.crossing_right - 0.55) < 0.01
    assert all(abs(a - 0.8) < 0.01 for a in est.apex_phase)
    assert all(lock > 0.98 for lock in est.apex_lock)
    # feet that never unload: the clock's swing windows give the apex instead
    est2 = estimate_phases(phase, grf + 100.0, z, valid, ratio=0.4)
    assert est2.swing_source == "clock" and all(abs(a - 0.8) < 0.02 for a in est2.apex_phase)
    assert abs(circular_median(np.array([0.97, 0.99, 0.01, 0.02, 0.04])) - 0.01) < 1e-9
    for sym in ([0.98, 0.02], [0.9, 0.1]):  # a median on the wrap: 0, never 1.0
        m = circular_median(np.array(sym))
        assert 0.0 <= m < 1.0 and min(m, 1.0 - m) < 1e-9
        GaitPhases(start_phase=m, apex_phase=(m, m))  # accepted


def test_apex_lock_separates_a_gait_on_the_clock_from_one_that_drifts() -> None:
    assert phase_lock(np.array([0.95, 0.05])) > 0.95 and math.isnan(phase_lock(np.zeros(0)))
    assert phase_lock(np.arange(40) / 40) < 1e-9  # spread evenly round the circle
    # feet at 1.375 Hz on the 1.25 Hz clock: the apex drifts 0.125 cycle/s through the clock
    phase, grf, z = synthetic_gait([0.0, 0.013, 0.29, 0.71], steps=1200, step_hz=1.375)
    valid = np.ones(phase.shape, dtype=bool)
    est = estimate_phases(phase, grf, z, valid, ratio=0.4)
    assert est.swing_source == "contact" and all(lock < 0.3 for lock in est.apex_lock)


def test_phases_json_roundtrip(tmp_path) -> None:
    ph = GaitPhases(start_phase=0.05, apex_phase=(0.8, 0.79), meta={"command": "x"})
    ph.save(tmp_path / "phases.json")
    back = GaitPhases.load(tmp_path / "phases.json")
    assert back.start_phase == 0.05 and back.apex_phase == (0.8, 0.79) and back.meta == ph.meta
    assert all(math.isnan(v) for v in back.apex_lock)  # unmeasured: NaN, also in older files
    assert back.stop_freq is None  # the schedule's clock, also in older files
    replace(ph, stop_freq=2.5).save(tmp_path / "stop.json")
    assert GaitPhases.load(tmp_path / "stop.json").stop_freq == 2.5
    assert GaitPhases.load(tmp_path / "stop.json").stop_ratio is None
    full = GaitPhases(
        start_phase=0.11, apex_phase=(0.01, 0.02), crossing_left=0.11, crossing_right=0.61,
        n_crossings=(3, 4), n_swings=(5, 6), swing_source="height", apex_lock=(0.9, 0.8),
        stop_freq=2.5, stop_ratio=0.4, meta={"command": "y"},
    )  # fmt: skip
    unset = [f.name for f in fields(GaitPhases) if getattr(full, f.name) == getattr(ph, f.name)]
    assert unset == [], f"set every field in this test: {unset}"
    full.save(tmp_path / "full.json")
    assert GaitPhases.load(tmp_path / "full.json") == full  # every field survives the file
    with pytest.raises(FileNotFoundError, match="cassie-dash phases"):
        GaitPhases.load(tmp_path / "missing.json")
    with pytest.raises(ValueError, match=r"each in \[0, 1\)"):
        GaitPhases(start_phase=1.2, apex_phase=(0.8, 0.8))


def test_stop_clock_phases_take_the_apexes_from_the_stop_rollout(monkeypatch) -> None:
    """measure_phases with stop_freq: start phase from the schedule's stepping in place, apex
    phases (and lock, swings) from the rollout at the stop clock."""
    from cassie_dash.dash import phases as P

    def fake(policy, cfg, freq, progress):  # two synthetic gaits: apex at 0.8 or at 0.9
        ph, grf, z = synthetic_gait([0.0, 0.29])
        if freq is not None:
            ph = np.remainder(ph - 0.1, 1.0)  # the same gait 0.1 cycle later on the clock
        valid = np.ones(ph.shape, dtype=bool)
        est = estimate_phases(ph, grf, z, valid, ratio=0.4)
        gait = {"speed": 0.0, "ratio": 0.4, "freq": 1.25 if freq is None else freq}
        return est, P.PhaseTraces(ph, grf, z, valid), gait, 0

    monkeypatch.setattr(P, "_step_in_place", fake)
    plain, tr = P.measure_phases(None, P.PhaseConfig())
    stop, tr_stop = P.measure_phases(None, P.PhaseConfig(stop_freq=2.5))
    assert plain.stop_freq is None and tr.stop is None and stop.stop_freq == 2.5
    assert stop.start_phase == plain.start_phase
    shift = np.remainder(np.subtract(stop.apex_phase, plain.apex_phase), 1.0)
    assert np.allclose(shift, 0.9, atol=0.01)
    assert tr_stop.stop is not None and stop.meta["stop_gait"]["freq"] == 2.5
    assert plain.stop_ratio is None and stop.stop_ratio == 0.4


def test_the_stepping_rollout_runs_at_the_given_clock_and_skips_the_settle(monkeypatch) -> None:
    """_step_in_place: the clock at `freq` (the schedule's 0 m/s one without), commands 0 m/s,
    and the estimate sees no step of the settle."""
    import torch

    from cassie_dash.analysis import rollout as R
    from cassie_dash.dash import phases as P
    from cassie_dash.gait.schedule import HandTuned
    from cassie_dash.learn.policy import Policy, PolicyNet

    torch.manual_seed(0)
    policy = Policy(PolicyNet(40, 10, rnn_hidden_dim=8, hidden_dims=(8,)))
    seen: dict = {}
    real = R.rollout

    def spy(policy, env, speed, ratio, freq, steps, **kw):
        seen.update(speed=speed.clone(), freq=freq.clone(), steps=steps)
        seen["trace"] = real(policy, env, speed, ratio, freq, steps, **kw)
        return seen["trace"]

    class Done(Exception):
        pass

    def estimate(phase, grf, foot_z, valid, ratio, *args):
        seen["valid"] = valid
        raise Done

    monkeypatch.setattr(R, "rollout", spy)
    monkeypatch.setattr(P, "estimate_phases", estimate)
    cfg = P.PhaseConfig(steps=30, settle_steps=10, worlds=2, nthread=1)
    for freq, want in ((2.5, 2.5), (None, float(HandTuned()(torch.zeros(1))[1]))):
        with pytest.raises(Done):
            P._step_in_place(policy, cfg, freq, False)
        assert torch.allclose(seen["freq"], torch.full((2,), want))
        assert not seen["speed"].any() and seen["steps"] == 30
        alive = seen["trace"].alive.numpy()
        assert not seen["valid"][:10].any() and (seen["valid"][10:] == alive[10:]).all()


def test_a_policy_that_falls_while_stepping_in_place_is_named_in_the_error() -> None:
    """Too little to measure because the robot fell: the error says how many worlds fell."""
    import torch

    from cassie_dash.dash import phases as P

    class Kick:  # every joint at its clip: falls within the settle
        def reset(self, mask=None) -> None:
            pass

        def act(self, obs: torch.Tensor) -> torch.Tensor:
            return torch.full((obs.shape[0], 10), 3.0)

    cfg = P.PhaseConfig(steps=60, settle_steps=10, worlds=2, nthread=1)
    with pytest.raises(ValueError, match=r"\(2 of 2 worlds fell while stepping in place\)"):
        P._step_in_place(Kick(), cfg, None, False)


def test_the_apex_is_refined_between_samples() -> None:
    """A parabolic swing sampled 0.04 cycle apart, its top 0.01 off every sample: the apex
    comes back exactly (the three-point parabola through the highest samples)."""
    from cassie_dash.dash.phases import swing_apexes

    ph = np.arange(0.51, 1.0, 0.04)[:, None]  # 0.51 ... 0.99, top at 0.80
    z = 0.1 - (ph - 0.80) ** 2
    swinging = (ph > 0.6) & (ph < 0.95)
    apex = swing_apexes(ph, z, swinging, np.ones_like(swinging), min_steps=2)
    assert apex.shape == (1,) and apex[0] == pytest.approx(0.80, abs=1e-9)


def test_crossings_need_loaded_feet_and_the_clock_fallback_uses_the_swing_window() -> None:
    """A GRF crossing between two unloaded feet is no start phase; with feet that never unload
    the apexes come from the clock's swing window [1 - ratio, 1), not from a taller bump of the
    foot height elsewhere in the cycle."""
    from cassie_dash.dash.phases import grf_crossings

    steps = 400
    ph = np.remainder(np.arange(steps) * 0.0125, 1.0)[:, None]
    wave = np.sin(2 * np.pi * ph)
    valid = np.ones((steps, 1), dtype=bool)
    for base, found in ((100.0, True), (10.0, False)):
        grf = np.stack([base + 5 * wave, base - 5 * wave], axis=-1)
        left, right = grf_crossings(ph, grf, valid, min_force=30.0)
        assert (left.size > 0 and right.size > 0) == found
    grf = np.stack([100 + 50 * wave, 100 - 50 * wave], axis=-1)  # always loaded
    feet = np.stack([ph, np.remainder(ph + 0.5, 1.0)], axis=-1)

    def bump(center: float, height: float) -> np.ndarray:  # a swing-height bump per foot phase
        return height * np.exp(-(((feet - center + 0.5) % 1.0 - 0.5) ** 2) / 0.002)

    z = bump(0.85, 0.1) + bump(0.45, 0.2)
    est = estimate_phases(ph, grf, z, valid, ratio=0.3)
    assert est.swing_source == "clock"
    assert np.allclose(est.apex_phase, 0.85, atol=0.01)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"apex_phase": 0.8}, "apex_phase"),  # a number, not a pair
        ({"apex_phase": [0.8]}, "apex_phase"),  # one foot
        ({"start_phase": None}, "start_phase"),
        ({"n_swings": 5}, "n_swings"),
        ({"stop_freq": 2.5, "stop_ratio": 1.5}, r"stop_ratio=1.5: allowed range \[0.05, 0.95\]"),
        ({"stop_freq": 2.5, "stop_ratio": math.nan}, r"stop_ratio=nan: allowed range"),
        ({"apex_phase": [0.8, 0.8, 0.8]}, "want 2 values"),  # not cut to two
        ({"meta": "x"}, "meta"),
        ({"format": "cassie_dash.phases/2"}, "not a phases file"),  # another format's fields
    ],
)
def test_a_malformed_phases_file_is_an_error_naming_it(tmp_path, fields, match) -> None:
    """A field of the wrong type or out of range is a ValueError naming the file and the
    field (the CLI's error line), not a TypeError / IndexError traceback, and a stop ratio the
    clock cannot run is refused on load, not at the dash's stop after the whole race."""
    import json

    raw = {"format": "cassie_dash.phases/1", "start_phase": 0.1, "apex_phase": [0.8, 0.8]}
    path = tmp_path / "phases.json"
    path.write_text(json.dumps(raw | fields))
    with pytest.raises(ValueError, match=match) as err:
        GaitPhases.load(path)
    assert str(path) in str(err.value)
    with pytest.raises(ValueError, match=r"stop_ratio=0.0: allowed range \[0.05, 0.95\]"):
        GaitPhases(start_phase=0.1, apex_phase=(0.8, 0.8), stop_freq=2.5, stop_ratio=0.0)


def test_a_phases_file_without_its_phases_or_a_folder_is_named(tmp_path) -> None:
    """A file without an apex phase names the field (not a TypeError); a folder given for the
    file says so; the stop ratio may be anywhere in the clock's range, its ends included."""
    import json

    from cassie_dash.gait.schedule import RATIO_RANGE

    path = tmp_path / "phases.json"
    path.write_text(json.dumps({"format": "cassie_dash.phases/1", "start_phase": 0.1}))
    with pytest.raises(ValueError, match=f"{path}: missing field 'apex_phase'"):
        GaitPhases.load(path)
    with pytest.raises(FileNotFoundError, match="is a folder: give its phases JSON file"):
        GaitPhases.load(tmp_path)
    for ratio in RATIO_RANGE:
        ph = GaitPhases(start_phase=0.1, apex_phase=(0.8, 0.8), stop_freq=2.5, stop_ratio=ratio)
        assert ph.stop_ratio == ratio
