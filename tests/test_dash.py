"""The dash layer: the five-stage state machine on a scripted environment with scripted policies,
stop strategies, falls, LSTM-reset masks, bad input, phase estimation on synthetic traces."""

from __future__ import annotations

import math
from dataclasses import fields, replace
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from cassie_dash.dash.config import REASONS
from cassie_dash.dash.controller import (
    EVENTS,
    STAGES,
    STOP_STRATEGIES,
    DashConfig,
    DashController,
)
from cassie_dash.dash.phases import GaitPhases, circular_median, estimate_phases, phase_lock
from cassie_dash.dash.splits import crossing_times, split_marks
from cassie_dash.dash.trials import splits_of, summarize, wilson
from cassie_dash.gait.schedule import HandTuned
from cassie_dash.model.geometry import FOOT_REACH

DT = 0.025
CFG = DashConfig(
    speed=2.0, distance=1.0, stand_s=0.25, accel_s=0.25, decel_s=0.25, settle_s=0.1,
    neg_min_s=0.2, hold_s=0.25, max_race_s=5.0,
)  # fmt: skip
PHASES = GaitPhases(start_phase=0.3, apex_phase=(0.8, 0.8))


class FakeEnv:
    """Scripted stand-in for RunTask: the pelvis moves at the speed command while the running
    policy acts (action 1), stands still with both feet loaded under the standing policy
    (action 0); the clock advances by freq * dt; `fall_at` world -> step makes it terminate."""

    def __init__(self, n: int, fall_at: dict[int, int] | None = None):
        self.num_envs, self.policy_dt = n, DT
        self.phase = torch.zeros(n)
        self.speed_cmd, self.freq, self.ratio = torch.zeros(n), torch.ones(n), torch.zeros(n)
        self.fall_at = fall_at or {}
        self.k = 0
        self.auto_reset = True
        self._state = SimpleNamespace(
            base_pos=torch.zeros(n, 3),
            base_vel_h=torch.zeros(n, 3),
            foot_pos=torch.zeros(n, 2, 3),
            foot_force=torch.zeros(n, 2, 3),
        )
        self.log: list[dict[str, torch.Tensor]] = []

    def place(self, x0: float) -> None:
        self._state.base_pos[:, 0] = x0
        self._state.base_pos[:, 2] = 1.0
        self._state.foot_pos[:, :, 0] = x0

    def set_commands(self, speed, ratio, freq) -> None:
        self.speed_cmd, self.freq, self.ratio = speed.clone(), freq.clone(), ratio.clone()

    def get_observations(self) -> dict[str, torch.Tensor]:
        return {"policy": torch.zeros(self.num_envs, 40)}

    def step(self, action: torch.Tensor):
        run = action[:, 0] > 0.5
        self.log.append(
            {
                "phase": self.phase.clone(),
                "cmd": self.speed_cmd.clone(),
                "freq": self.freq,
                "ratio": self.ratio,
                "run": run,
            }
        )
        v = torch.where(run, self.speed_cmd, torch.zeros_like(self.speed_cmd))
        st = self._state
        st.base_pos[:, 0] += v * DT
        st.base_vel_h[:, 0] = v
        st.foot_pos[:, :, 0] = st.base_pos[:, 0:1]
        st.foot_force[:, :, 2] = torch.where(run, 0.0, 150.0)[:, None]
        self.phase = torch.remainder(self.phase + self.freq * DT, 1.0)
        term = torch.tensor([self.k >= self.fall_at.get(i, 10**9) for i in range(self.num_envs)])
        self.k += 1
        return None, torch.zeros(self.num_envs), term, {"terminated": term}


class FakePolicy:
    """Constant action `value`; records reset masks and observation widths."""

    def __init__(self, value: float):
        self.value = value
        self.resets: list[torch.Tensor | None] = []
        self.obs_dims: set[int] = set()

    def reset(self, mask: torch.Tensor | None = None) -> None:
        self.resets.append(None if mask is None else mask.clone())

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        self.obs_dims.add(int(obs.shape[1]))
        return torch.full((obs.shape[0], 10), self.value)


def run_fake(strategies, cfg=CFG, fall_at=None, run_value=1.0, phases=PHASES):
    env = FakeEnv(len(strategies), fall_at)
    run, stand = FakePolicy(run_value), FakePolicy(0.0)
    ctrl = DashController(
        env, run, stand, phases, cfg, strategies=strategies, place_start=lambda e, x: e.place(x)
    )
    return ctrl.run(), env, run, stand


def ev(out, name: str) -> torch.Tensor:
    return out.times[:, EVENTS.index(name)]


def test_a_foot_over_the_start_line_is_a_false_start() -> None:
    """World 1's right foot reaches the line at the start signal: it fails as a false start
    and never runs; world 0, with both feet a hair behind, races."""

    def place(env: FakeEnv, x0: float) -> None:
        env.place(x0)
        env._state.foot_pos[0, :, 0] = -FOOT_REACH - 1e-3
        env._state.foot_pos[1, 1, 0] = -FOOT_REACH + 1e-3

    env = FakeEnv(2)
    run, stand = FakePolicy(1.0), FakePolicy(0.0)
    cfg = replace(CFG, stand_s=0.0)  # the signal comes before a step could move the feet
    ctrl = DashController(env, run, stand, PHASES, cfg, place_start=place)
    out = ctrl.run()
    assert out.success.tolist() == [True, False]
    assert REASONS[int(out.reason[1])] == "false-start"
    assert torch.isnan(out.times[1, EVENTS.index("accelerate")])
    assert not torch.isfinite(out.finish_time[1]) and torch.isfinite(out.finish_time[0])
    assert out.rows()[1]["fail_reason"] == "false-start"


def test_every_stage_is_reached_and_timed() -> None:
    out, env, run, stand = run_fake(list(STOP_STRATEGIES))
    assert out.success.all() and env.auto_reset is False
    t = out.times
    assert torch.isfinite(t).all()
    assert (t[:, 1:] >= t[:, :-1] - 1e-6).all()  # events in order
    assert torch.allclose(ev(out, "accelerate"), torch.tensor(CFG.stand_s))
    assert torch.allclose(ev(out, "run"), torch.tensor(CFG.stand_s + CFG.accel_s))
    # independent race: ramp 0 -> 2 m/s over 10 steps from x = -0.5 to the line at 1 m
    x, k = CFG.start_x, 0
    while True:
        v = CFG.speed * min(1.0, (k + 1) * DT / CFG.accel_s)
        if x + v * DT >= CFG.distance:
            expect = (k + (CFG.distance - x) / (v * DT)) * DT
            break
        x, k = x + v * DT, k + 1
    assert torch.allclose(out.finish_time, torch.tensor(expect), atol=1e-4)
    assert torch.allclose(out.avg_speed, CFG.distance / out.finish_time)
    assert run.obs_dims == {40} and stand.obs_dims == {35}
    # the running policy takes over at the start phase
    first_run = next(r for r in env.log if r["run"].all())
    assert torch.allclose(first_run["phase"], torch.tensor(PHASES.start_phase))
    s = summarize(out)
    assert (
        s["trials"] == 3 and s["success"] == 1.0 and math.isclose(s["time_s"], expect, abs_tol=1e-4)
    )
    rows = out.rows()
    assert rows[0]["fell_stage"] == "" and rows[0]["success"] is True


def test_stop_strategies() -> None:
    out, env, _, _ = run_fake(["immediate", "apex", "apex-neg"])
    stop, switch = ev(out, "stop"), ev(out, "switch")
    assert switch[0] == stop[0]  # immediate
    assert switch[2] - stop[2] >= CFG.neg_min_s - 1e-6  # apex-neg waits at the negative command
    k_sw = (switch / DT).round().long()
    for i in (1, 2):  # a foot passed its apex during the step before the switch
        p0 = env.log[k_sw[i] - 1]["phase"][i]
        p1 = env.log[k_sw[i]]["phase"][i]
        feet0 = torch.stack([p0, p0 + 0.5]) % 1
        feet1 = torch.stack([p1, p1 + 0.5]) % 1
        passed = ((0.8 - feet0) % 1) <= ((feet1 - feet0) % 1)
        assert passed.any()
    k_stop = (stop / DT).round().long()
    cmds = torch.stack([r["cmd"] for r in env.log])
    assert torch.allclose(cmds[k_stop[2] : k_sw[2], 2], torch.tensor(CFG.neg_speed))
    assert (cmds[k_stop[1] : k_sw[1], 1] == 0).all()  # plain apex: stepping in place


def test_fall_mid_run_is_a_failure_at_that_stage() -> None:
    k_run = round((CFG.stand_s + CFG.accel_s) / DT) + 2
    out, _, _, _ = run_fake(["apex-neg"] * 2, fall_at={1: k_run})
    assert bool(out.success[0]) and not bool(out.success[1])
    assert int(out.fell_stage[1]) == STAGES.index("run") and int(out.fell_stage[0]) == -1
    row = out.rows()[1]
    assert row["fell_stage"] == "run" and row["fail_reason"] == "fell"
    assert math.isnan(row["time_s"])
    assert row["t_fall"] == pytest.approx((k_run + 1) * DT)  # the step that terminated
    assert row["x_fall"] == pytest.approx(float(out.record.x[k_run, 1]))
    assert math.isnan(out.rows()[0]["t_fall"]) and math.isnan(out.rows()[0]["x_fall"])
    s = summarize(out)
    assert s["success"] == 0.5 and s["n_success"] == 1


class SwayEnv(FakeEnv):
    """FakeEnv whose standing worlds move sideways: world 0 sways (y = A sin, one period per
    0.2 s: peak speed 0.31 m/s, no net motion), world 1 drifts at 0.1 m/s, world 2 is still."""

    def step(self, action: torch.Tensor):
        out = super().step(action)
        stand = action[:, 0] <= 0.5
        w = 2 * math.pi / 0.2
        sway_y, sway_v = 0.01 * math.sin(w * self.k * DT), 0.01 * w * math.cos(w * self.k * DT)
        y = torch.tensor([sway_y, self._state.base_pos[1, 1] + 0.1 * DT, 0.0])
        v = torch.tensor([sway_v, 0.1, 0.0])
        self._state.base_pos[:, 1] = torch.where(stand, y, self._state.base_pos[:, 1])
        self._state.base_vel_h[:, 1] = torch.where(stand, v, 0.0)
        return out


@pytest.mark.parametrize(
    "window, expect", [(0.2, [True, False, True]), (0.0, [False, False, True])]
)
def test_stillness_is_judged_over_a_window(window: float, expect: list[bool]) -> None:
    """Sway with the feet planted passes the windowed test (and fails the one-sample one);
    a steady drift fails both."""
    env = SwayEnv(3)
    cfg = replace(CFG, still_window_s=window)
    ctrl = DashController(
        env, FakePolicy(1.0), FakePolicy(0.0), PHASES, cfg, place_start=lambda e, x: e.place(x)
    )
    out = ctrl.run()
    assert out.success.tolist() == expect
    assert REASONS[int(out.reason[1])] == "moving"


def test_lstm_reset_only_for_switching_worlds() -> None:
    _, _, run, stand = run_fake(["immediate", "apex-neg", "immediate"])
    assert run.resets[0] is None and stand.resets[0] is None  # start: fresh state everywhere
    assert [m.tolist() for m in run.resets[1:]] == [[True, True, True]]  # start signal
    assert [m.tolist() for m in stand.resets[1:]] == [[True, False, True], [False, True, False]]


def test_timeout_when_the_line_is_never_reached() -> None:
    cfg = DashConfig(**{**CFG.__dict__, "max_race_s": 0.5})
    out, _, _, _ = run_fake(["apex"], cfg=cfg, run_value=0.0)  # a "runner" that stands
    assert not bool(out.success[0]) and out.rows()[0]["fail_reason"] == "timeout"
    assert summarize(out)["success"] is False and summarize(out)["time_s"] is None


def test_stop_clock_after_the_deceleration_ramp() -> None:
    """With the phases' stop_freq the clock runs at it from the end of the deceleration ramp to
    the switch (the apex phases were measured there); before, the schedule's clock."""
    strategies = ["immediate", "apex", "apex-neg"]
    out, env, _, _ = run_fake(strategies, phases=replace(PHASES, stop_freq=2.5, stop_ratio=0.3))
    assert out.success.all()
    freq = torch.stack([r["freq"] for r in env.log])  # (steps, worlds)
    ratio = torch.stack([r["ratio"] for r in env.log])
    k_settle = ((ev(out, "decelerate") + CFG.decel_s) / DT).round().long()
    k_sw = (ev(out, "switch") / DT).round().long()
    for i in range(len(strategies)):
        assert (freq[: k_settle[i], i] <= 1.875 + 1e-6).all()  # the hand-tuned schedule's
        assert torch.allclose(freq[k_settle[i] : k_sw[i] + 1, i], torch.tensor(2.5))
        assert (ratio[: k_settle[i], i] >= 0.4 - 1e-6).all()  # the schedule's (0.4 at 0 m/s)
        assert torch.allclose(ratio[k_settle[i] : k_sw[i] + 1, i], torch.tensor(0.3))
    _, plain, _, _ = run_fake(strategies)
    assert all((r["freq"] <= 1.875 + 1e-6).all() for r in plain.log)
    with pytest.raises(ValueError, match=r"stop_freq=9.0 Hz: allowed range \[0.5, 3.0\]"):
        replace(PHASES, stop_freq=9.0)


@pytest.mark.parametrize("accel_gait", ["ramp", "target"])
def test_gait_inputs_during_the_start_ramp(accel_gait: str) -> None:
    cfg = replace(CFG, accel_gait=accel_gait)
    _, env, _, _ = run_fake(["apex"], cfg=cfg)
    top = next(i for i, r in enumerate(env.log) if float(r["cmd"][0]) >= cfg.speed - 1e-6)
    ramp = [r for r in env.log[:top] if float(r["cmd"][0]) > 0.0]  # the start ramp only
    assert len(ramp) >= 5
    for r in ramp:  # the gait of the target speed, or of the ramped command
        at = torch.tensor([cfg.speed]) if accel_gait == "target" else r["cmd"]
        assert torch.allclose(r["freq"], HandTuned()(at)[1])
    assert not torch.allclose(HandTuned()(ramp[0]["cmd"])[1], HandTuned()(torch.tensor([2.0]))[1])


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("accel_gait", "fast", "accel_gait='fast': allowed ramp, target"),
        ("speed", 6.0, r"speed=6.0 m/s: allowed range \(0, 5\]"),
        ("speed", 0.0, "speed=0.0"),
        ("stop", "sideways", "stop='sideways': allowed immediate, apex, apex-neg"),
        ("neg_speed", 0.5, r"neg_speed=0.5: allowed range \[-1.0, 0.0\]"),
        ("still_window_s", -1.0, r"still_window_s=-1.0: allowed range \[0.0, 600.0\]"),
    ],
)
def test_bad_config_is_rejected(field: str, value, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DashConfig(**{field: value})
    with pytest.raises(ValueError, match="stop strategy 'x'"):
        DashController(FakeEnv(1), FakePolicy(1), FakePolicy(0), PHASES, CFG, strategies=["x"])


def test_wilson_interval() -> None:
    lo, hi = wilson(10, 20)
    assert math.isclose(lo, 0.2993, abs_tol=1e-3) and math.isclose(hi, 0.7007, abs_tol=1e-3)
    assert wilson(0, 25)[0] == 0.0 and math.isclose(wilson(0, 25)[1], 0.1332, abs_tol=1e-3)
    assert wilson(25, 25)[1] == 1.0


@pytest.mark.parametrize(("b", "c"), [(0, 0), (0, 5), (3, 3), (1, 7), (9, 2), (0, 12)])
def test_mcnemar_p_against_enumeration(b: int, c: int) -> None:
    """Oracle: over all 2^n equally likely splits of the n = b + c discordant pairs, the share
    at least as lopsided as the observed one (two-sided, capped at 1)."""
    from itertools import product

    from cassie_dash.dash.trials import mcnemar_p

    n, k = b + c, min(b, c)
    extreme = sum(1 for s in product((0, 1), repeat=n) if min(sum(s), n - sum(s)) <= k)
    assert mcnemar_p(b, c) == pytest.approx(min(1.0, extreme / 2**n) if n else 1.0)


def test_stop_pairs_counts_each_trial_once() -> None:
    """Trial i of every strategy is one pair: both / only a / only b / neither add up."""
    from cassie_dash.dash.outcome import DashOutcome
    from cassie_dash.dash.trials import stop_pairs

    ok = torch.tensor([[1, 1, 0, 0, 1], [1, 0, 1, 0, 1], [0, 0, 0, 0, 1]], dtype=torch.bool)
    n = ok.numel()
    nan = torch.full((n,), float("nan"))
    out = DashOutcome(
        success=ok.flatten(), finish_time=nan, times=nan[:, None], fell_stage=-torch.ones(n),
        fall=nan[:, None].expand(n, 2), reason=torch.zeros(n), speed=torch.ones(n),
        strategy=torch.arange(3).repeat_interleave(5), distance=100.0,
    )  # fmt: skip
    rows = {(r["a"], r["b"]): r for r in stop_pairs(out, 5)}
    r = rows[("immediate", "apex")]
    assert (r["both"], r["a_only"], r["b_only"], r["neither"]) == (2, 1, 1, 1)
    r = rows[("apex", "apex-neg")]
    assert (r["both"], r["a_only"], r["b_only"], r["neither"]) == (1, 2, 0, 2)
    assert all(r["both"] + r["a_only"] + r["b_only"] + r["neither"] == 5 for r in rows.values())
    with pytest.raises(ValueError, match="stop_study batch"):
        stop_pairs(out, 3)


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


def test_race_time_out_scales_with_the_speed():
    """The default time-out leaves a slow dash time to finish (100 m at 1 m/s needs 100 s)."""
    assert DashConfig(speed=1.0, accel_s=2.0).race_limit_s == pytest.approx(2 * (100.0 + 2.0))
    assert DashConfig(speed=5.0, accel_s=2.0).race_limit_s == pytest.approx(44.0)
    assert DashConfig(speed=5.0, distance=1.0).race_limit_s == 30.0
    assert DashConfig(speed=1.0, max_race_s=7.0).race_limit_s == 7.0
    with pytest.raises(ValueError, match="max_race_s"):
        DashConfig(max_race_s=0.0)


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


def test_dash_start_faces_down_the_track() -> None:
    """The trials start at x0, y = 0, at rest, heading +x; they differ by the hip joints."""
    from cassie_dash.dash.controller import place_at_start
    from cassie_dash.dash.trials import make_dash_env
    from cassie_dash.tasks.env import HIP_QPOS_IDX

    env = make_dash_env(3, nthread=1)
    place_at_start(env, -0.5)
    s = env.sim.read()
    assert torch.allclose(s.qpos[:, 3:7], torch.tensor([1.0, 0.0, 0.0, 0.0]).expand(3, 4))
    assert torch.allclose(s.qpos[:, :2], torch.tensor([-0.5, 0.0]).expand(3, 2))
    assert float(s.qvel.abs().max()) == 0.0
    hips = s.qpos[:, list(HIP_QPOS_IDX)]
    assert not torch.allclose(hips[0], hips[1])


def test_paired_starts_pair_the_randomized_robots() -> None:
    """With randomization, a paired world gets its source's robot as well as its pose: the same
    model parameters and encoder offsets, and (sensor noise off) the same motion bit for bit,
    while unpaired worlds differ."""
    from cassie_dash.dash.controller import place_at_start
    from cassie_dash.dash.trials import make_dash_env
    from cassie_dash.tasks.env import NoiseConfig

    env = make_dash_env(4, dr=True, nthread=1, noise=NoiseConfig(enabled=False))
    place_at_start(env, -0.2, torch.tensor([0, 1, 0, 1]))
    for name, v in env.params.items():
        assert torch.equal(v[0], v[2]) and torch.equal(v[1], v[3]), name
    assert not torch.equal(env.params["friction_scale"][0], env.params["friction_scale"][1])
    assert torch.equal(env.encoder_offset[0], env.encoder_offset[2])
    robot = env._obs["policy"][:, :35]  # the rest: commands and clock, which the dash sets
    assert torch.equal(robot[0], robot[2]) and not torch.equal(robot[0], robot[1])
    env.auto_reset = False
    for _ in range(10):
        env.step(0.3 * torch.ones(4, 10))
    q = env.sim.read().qpos
    assert torch.equal(q[0], q[2]) and torch.equal(q[1], q[3])
    assert not torch.allclose(q[0], q[1])


def test_splits_of_a_scripted_dash() -> None:
    """The finish split is the controller's race time; cruising is the commanded speed; the
    start costs the linear ramp's lost distance: sum over its 10 steps of (1 - (k+1)/10) dt."""
    out, _, _, _ = run_fake(["apex", "apex"])
    sp = splits_of(out)
    assert sp is not None and sp.marks == [1.0]
    assert torch.allclose(sp.times[:, -1], out.finish_time, atol=1e-5)
    assert torch.allclose(sp.cruise_speed, torch.tensor(CFG.speed), atol=1e-4)
    steps = round(CFG.accel_s / DT)
    lost = DT * sum(1 - (k + 1) / steps for k in range(steps))
    assert torch.allclose(sp.start_loss, torch.tensor(lost), atol=1e-4)
    s = summarize(out)
    assert math.isclose(s["start_loss_s"], lost, abs_tol=1e-4)


def test_crossing_times_match_a_plain_loop() -> None:
    """Oracle: the batched first crossing after each world's start, interpolated, against a
    loop over worlds and records; a world never started or short of a mark gives NaN."""
    g = torch.Generator().manual_seed(3)
    T, N, dt = 200, 6, 0.025
    time = dt * torch.arange(1, T + 1, dtype=torch.float32)
    v = 2.0 + torch.randn(T, N, generator=g)  # noisy, sometimes backwards
    x = -0.2 + (v * dt).cumsum(0)
    x[:, 4] = -0.2  # world 4 never moves
    t0 = torch.tensor([0.0, 0.5, 1.0, 0.3, 0.0, float("nan")])
    marks = [1.0, 3.0, 5.0, 50.0]
    got = crossing_times(time, x, t0, marks)
    for n in range(N):
        for j, m in enumerate(marks):
            want = float("nan")
            for k in range(T):
                if not time[k] >= t0[n] - 1e-9 or x[k, n] < m:
                    continue
                t = float(time[k])
                if k > 0 and time[k - 1] >= t0[n] - 1e-9 and x[k - 1, n] < m:
                    frac = (m - x[k - 1, n]) / (x[k, n] - x[k - 1, n])
                    t = float(time[k - 1] + frac * dt)
                want = t - float(t0[n])
                break
            if math.isnan(want):
                assert math.isnan(float(got[n, j])), (n, j)
            else:
                assert float(got[n, j]) == pytest.approx(want, abs=1e-4), (n, j)


def test_split_marks() -> None:
    assert split_marks(100.0) == [10.0 * i for i in range(1, 11)]
    assert split_marks(25.0) == [10.0, 20.0, 25.0]
    with pytest.raises(ValueError, match="distance=0"):
        split_marks(0.0)


def test_per_world_speeds_match_one_dash_per_speed() -> None:
    """Oracle: worlds with their own target speeds in one batch time the same as one batched
    dash per speed with the config's scalar speed; the time-out follows the slowest world."""
    speeds = [1.0, 2.0, 4.0]
    env = FakeEnv(len(speeds))
    ctrl = DashController(
        env, FakePolicy(1.0), FakePolicy(0.0), PHASES, CFG, place_start=lambda e, x: e.place(x),
        speeds=speeds,
    )  # fmt: skip
    assert ctrl.cfg.race_limit_s == replace(CFG, speed=1.0).race_limit_s
    both = ctrl.run()
    for i, v in enumerate(speeds):
        one, _, _, _ = run_fake(["apex"], cfg=replace(CFG, speed=v))
        assert bool(both.success[i]) and bool(one.success[0])
        assert float(both.finish_time[i]) == pytest.approx(float(one.finish_time[0]))
    assert (both.finish_time[0] > both.finish_time[1]) & (both.finish_time[1] > both.finish_time[2])


@pytest.mark.parametrize(("speeds", "match"), [([2.0, 6.0], "speed=6.0"), ([2.0], "1 given")])
def test_bad_per_world_speeds_are_rejected(speeds: list[float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DashController(FakeEnv(2), FakePolicy(1.0), FakePolicy(0.0), PHASES, CFG, speeds=speeds)


def test_speed_study_rows_on_a_scripted_dash(monkeypatch, tmp_path) -> None:
    """One row per speed with its own trials; the scripted robot cruises at the command, so
    cruising = speed and the start costs the ramp's lost distance at every speed."""
    from cassie_dash.dash import trials as T

    monkeypatch.setattr(T, "make_dash_env", lambda n, **kw: FakeEnv(n))
    monkeypatch.setattr(T, "place_at_start", lambda env, x0, source=None: env.place(x0))
    rows, out, _ = T.speed_study(
        FakePolicy(1.0), FakePolicy(0.0), PHASES, [1.0, 2.0], CFG, trials=3
    )
    assert [(r["speed"], r["trials"], r["success"]) for r in rows] == [(1.0, 3, 3), (2.0, 3, 3)]
    assert int(out.success.numel()) == 6
    for r in rows:
        assert r["cruise_speed"] == pytest.approx(r["speed"], abs=1e-4)
        steps = round(CFG.accel_s / DT)
        assert r["start_loss_s"] == pytest.approx(
            DT * sum(1 - (k + 1) / steps for k in range(steps)), abs=1e-4
        )
    assert rows[0]["time_s"] > rows[1]["time_s"]
    T.write_speed_study_csv(rows, tmp_path / "s.csv")
    assert (tmp_path / "s.csv").read_text().splitlines()[0].startswith("speed,trials,finished")
    with pytest.raises(ValueError, match="at least one"):
        T.speed_study(FakePolicy(1.0), FakePolicy(0.0), PHASES, [], CFG)
