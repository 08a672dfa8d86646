"""The dash's five-stage state machine on a scripted environment with scripted policies:
every stage, every stop strategy, falls, stillness, LSTM-reset masks, time-outs, bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch

from cassie_dash.dash.config import DONE, REASONS
from cassie_dash.dash.controller import (
    EVENTS,
    RUN,
    STAGES,
    STAND,
    STOP_STRATEGIES,
    DashConfig,
    DashController,
)
from cassie_dash.dash.trials import splits_of, summarize
from cassie_dash.gait.schedule import HandTuned
from cassie_dash.model.geometry import FOOT_REACH

from .dash_fakes import CFG, DT, PHASES, FakeEnv, FakePolicy, ev, fake_controller, run_fake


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


def race_time(cfg: DashConfig) -> float:
    """Oracle: FakeEnv's race time, its pelvis moving at the command from `start_x`: on race
    step k the command is speed * min(1, (k + 1) dt / accel_s); the line is crossed at the
    interpolated time within the step that reaches it."""
    x, k = cfg.start_x, 0
    while True:
        v = cfg.speed * (min(1.0, (k + 1) * DT / cfg.accel_s) if cfg.accel_s > 0 else 1.0)
        if x + v * DT >= cfg.distance:
            return (k + (cfg.distance - x) / (v * DT)) * DT
        x, k = x + v * DT, k + 1


def test_every_stage_is_reached_and_timed() -> None:
    out, env, run, stand = run_fake(list(STOP_STRATEGIES))
    assert out.success.all() and env.auto_reset is False
    t = out.times
    assert torch.isfinite(t).all()
    assert (t[:, 1:] >= t[:, :-1] - 1e-6).all()  # events in order
    assert torch.allclose(ev(out, "accelerate"), torch.tensor(CFG.stand_s))
    assert torch.allclose(ev(out, "run"), torch.tensor(CFG.stand_s + CFG.accel_s))
    # independent race: ramp 0 -> 2 m/s over 10 steps from x = -0.2 to the line at 1 m
    expect = race_time(CFG)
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
    assert (cmds[k_sw[2] :, 2] == 0).all()  # the negative command ends at the switch
    # success is judged hold_s after the switch
    assert torch.allclose(ev(out, "end") - switch, torch.tensor(CFG.hold_s), atol=1e-6)


def test_fall_mid_run_is_a_failure_at_that_stage() -> None:
    k_run = round((CFG.stand_s + CFG.accel_s) / DT) + 2
    out, _, _, _ = run_fake(["apex-neg"] * 2, fall_at={1: k_run})
    assert bool(out.success[0]) and not bool(out.success[1])
    assert int(out.fell_stage[1]) == STAGES.index("run") and int(out.fell_stage[0]) == -1
    row = out.rows()[1]
    assert row["fell_stage"] == "run" and row["fail_reason"] == "fell"
    assert math.isnan(row["time_s"])
    assert row["t_fall"] == pytest.approx((k_run + 1) * DT)  # the step that terminated
    assert float(out.failed_at[1]) == pytest.approx(row["t_fall"])  # it failed when it fell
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
    ctrl = fake_controller(env, cfg)
    out = ctrl.run()
    assert out.success.tolist() == expect
    assert REASONS[int(out.reason[1])] == "moving"


class BobEnv(FakeEnv):
    """FakeEnv whose standing worlds bob up and down at 0.3 m/s, feet planted, no horizontal
    motion (a pelvis settling on its legs)."""

    def step(self, action: torch.Tensor):
        out = super().step(action)
        stand = action[:, 0] <= 0.5
        self._state.base_vel_h[:, 2] = torch.where(stand, 0.3, 0.0)
        return out


def test_the_one_sample_stillness_test_is_horizontal() -> None:
    """`still_window_s=0` judges the pelvis's horizontal speed at the last step, as the
    windowed test judges its horizontal displacement: vertical motion is not moving."""
    cfg = replace(CFG, still_window_s=0.0)
    ctrl = fake_controller(BobEnv(1), cfg)
    out = ctrl.run()
    assert out.success.tolist() == [True], REASONS[int(out.reason[0])]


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


def test_race_time_out_scales_with_the_speed():
    """The default time-out leaves a slow dash time to finish (100 m at 1 m/s needs 100 s)."""
    assert DashConfig(speed=1.0, accel_s=2.0).race_limit_s == pytest.approx(2 * (100.0 + 2.0))
    assert DashConfig(speed=5.0, accel_s=2.0).race_limit_s == pytest.approx(44.0)
    assert DashConfig(speed=5.0, distance=1.0).race_limit_s == 30.0
    assert DashConfig(speed=1.0, max_race_s=7.0).race_limit_s == 7.0
    with pytest.raises(ValueError, match="max_race_s"):
        DashConfig(max_race_s=0.0)


def test_a_too_long_default_time_out_names_the_speed_not_a_value_never_given() -> None:
    """speed 0.02 derives a 10002 s default limit: the error says so, not `max_race_s=10002.0`;
    a given max_race_s makes the slow speed valid, and is itself range-checked."""
    with pytest.raises(ValueError) as err:
        DashConfig(speed=0.02)
    msg = str(err.value)
    assert "speed=0.02" in msg and "2*(100/0.02 + 1) = 10002 s exceeds 3600 s" in msg
    assert "--max-race-s" in msg and "max_race_s=10002" not in msg
    assert DashConfig(speed=0.02, max_race_s=600.0).race_limit_s == 600.0
    with pytest.raises(ValueError, match=r"max_race_s=4000.0: allowed range \[0.1, 3600.0\]"):
        DashConfig(speed=0.02, max_race_s=4000.0)


def test_per_world_speeds_match_one_dash_per_speed() -> None:
    """Oracle: worlds with their own target speeds in one batch time the same as one batched
    dash per speed with the config's scalar speed; the time-out follows the slowest world."""
    speeds = [1.0, 2.0, 4.0]
    env = FakeEnv(len(speeds))
    ctrl = fake_controller(env, speeds=speeds)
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


class FeetEnv(FakeEnv):
    """FakeEnv whose standing worlds end wrong at the line: world 1 stands on unloaded feet
    (a foot in the air or a fall onto something else), world 2 keeps its left foot behind
    the line, world 3 has its right foot unloaded, world 4 both feet unloaded and its left
    foot behind the line; world 0 stands as FakeEnv does."""

    def step(self, action: torch.Tensor):
        out = super().step(action)
        stand = action[:, 0] <= 0.5
        st = self._state
        if bool(stand[1]):
            st.foot_force[1, :, 2] = 0.0
        for i in (2, 4):
            if bool(stand[i]) and float(st.base_pos[i, 0]) > CFG.distance:
                st.foot_pos[i, 0, 0] = CFG.distance - 0.1
        if bool(stand[3]):
            st.foot_force[3, 1, 2] = 0.0
        if bool(stand[4]):
            st.foot_force[4, :, 2] = 0.0
        return out


def test_unloaded_feet_and_a_foot_short_of_the_line_fail_the_dash() -> None:
    """The judge at the end of the hold: both feet loaded ("contact", one unloaded foot is
    enough to fail) and both feet and the pelvis past the line ("short"), each failing only
    its own world; a world failing both reports the first in REASONS order ("short")."""
    env = FeetEnv(5)
    ctrl = fake_controller(env)
    out = ctrl.run()
    assert out.success.tolist() == [True, False, False, False, False]
    assert [REASONS[int(r)] for r in out.reason[1:]] == ["contact", "short", "contact", "short"]
    assert torch.isfinite(out.finish_time).all()  # all five crossed the line in time
    assert torch.isfinite(ev(out, "end")).all()  # and were judged at the end of the hold


def test_race_time_out_fires_at_the_limit() -> None:
    """A runner that never reaches the line fails when the race limit runs out, not at the
    controller's step cap."""
    cfg = replace(CFG, max_race_s=0.5)
    out, env, _, _ = run_fake(["apex"], cfg=cfg, run_value=0.0)
    assert REASONS[int(out.reason[0])] == "timeout"
    k_limit = round((cfg.stand_s + cfg.race_limit_s) / DT)
    assert k_limit <= env.k <= k_limit + 2
    assert env.k < DashController(FakeEnv(1), FakePolicy(0), FakePolicy(0), PHASES, cfg).max_steps()


def test_summary_means_are_over_their_own_trials() -> None:
    """time_s / avg_speed average the successful dashes; finish_time_s, cruise_speed and
    start_loss_s every dash that reached the line, one that fell after it included; a dash
    that fell before the line is in neither."""
    speeds = [2.0, 1.0, 2.0]
    probe = fake_controller(FakeEnv(3), speeds=speeds).run()
    after = round((CFG.stand_s + float(probe.finish_time[1])) / DT) + 2  # world 1 past the line
    env = FakeEnv(3, fall_at={1: after, 2: round(CFG.stand_s / DT) + 3})
    out = fake_controller(env, speeds=speeds).run()
    assert out.success.tolist() == [True, False, False]
    reached = torch.isfinite(out.finish_time)
    assert reached.tolist() == [True, True, False]
    s = summarize(out)
    t = out.finish_time
    assert s["time_s"] == pytest.approx(float(t[0]))
    assert s["avg_speed"] == pytest.approx(CFG.distance / float(t[0]))
    assert s["finish_time_s"] == pytest.approx(float(t[:2].mean())) and s["n_finished"] == 2
    assert float(t[1]) > float(t[0]) + 0.1  # the slower world moves the means
    sp = splits_of(out)
    assert s["cruise_speed"] == pytest.approx(float(sp.cruise_speed[:2].mean()))
    assert s["start_loss_s"] == pytest.approx(float(sp.start_loss[:2].mean()))
    assert abs(float(sp.cruise_speed[0]) - float(sp.cruise_speed[1])) > 0.5


class LeanEnv(FakeEnv):
    """FakeEnv whose world 1, once standing after its run, has its pelvis 5 cm short of the
    line at rest with both feet 5 cm past it (leaning back over the line)."""

    def step(self, action: torch.Tensor):
        out = super().step(action)
        st = self._state
        if bool(action[1, 0] <= 0.5) and float(st.base_pos[1, 0]) > 0.0:
            st.base_pos[1, 0] = CFG.distance - 0.05
            st.foot_pos[1, :, 0] = CFG.distance + 0.05
        return out


def test_a_pelvis_short_of_the_line_fails_though_the_feet_are_past() -> None:
    """The "short" test judges the pelvis as well as both feet: world 1's feet are past the line at
    the end of the hold but its pelvis is not (the window starts after it moved back)."""
    cfg = replace(CFG, still_window_s=0.1)
    ctrl = fake_controller(LeanEnv(2), cfg)
    out = ctrl.run()
    assert out.success.tolist() == [True, False]
    assert REASONS[int(out.reason[1])] == "short"


def test_a_foot_exactly_on_the_start_line_is_a_false_start() -> None:
    """A foot on the line counts as over it: world 0's left foot reaches exactly to the line
    (foot x + FOOT_REACH == 0) at the start signal, a false start; world 1, a millimetre
    behind, races."""

    def place(env: FakeEnv, x0: float) -> None:
        env.place(x0)
        env._state.foot_pos[:, :, 0] = -FOOT_REACH - 1e-3
        env._state.foot_pos[0, 0, 0] = -FOOT_REACH

    cfg = replace(CFG, stand_s=0.0)
    out = DashController(
        FakeEnv(2), FakePolicy(1.0), FakePolicy(0.0), PHASES, cfg, place_start=place
    ).run()
    assert [REASONS[int(r)] for r in out.reason] == ["false-start", ""]
    assert out.success.tolist() == [False, True]


@pytest.mark.parametrize(
    ("start_x", "accel_s"),
    [(-0.23, 0.25), (-0.2, 2.0), (-0.3, 0.0), (-0.2, 0.26)],
    ids=["mid-step-crossing", "crossing-in-the-ramp", "no-ramp", "ramp-between-steps"],
)
def test_the_race_time_matches_a_plain_loop(start_x: float, accel_s: float) -> None:
    """Oracle `race_time`: the finish interpolated within its step (not half way), a line
    crossed during the start ramp (the dash goes on to decelerate, with no run stage), a
    zero-length ramp (the run stage at the signal) and a ramp that ends between two steps
    (its last step's command capped at the target speed; the run stage from the next)."""
    cfg = replace(CFG, start_x=start_x, accel_s=accel_s)
    out, _, _, _ = run_fake(["apex"], cfg=cfg)
    assert out.success.tolist() == [True]
    assert float(out.finish_time[0]) == pytest.approx(race_time(cfg), abs=1e-4)
    assert float(out.record.cmd.max()) <= cfg.speed + 1e-6
    run_at = float(ev(out, "run")[0])
    if accel_s >= 2.0:
        assert math.isnan(run_at)
    else:
        assert run_at == pytest.approx(cfg.stand_s + math.ceil(accel_s / DT - 1e-6) * DT)


def test_the_deceleration_ramp_and_the_settle() -> None:
    """Past the line the command ramps linearly from the target speed to 0 over decel_s (its
    first step one step down, as the start ramp's is one step up), is 0 while settling, and
    the stop signal comes decel_s + settle_s after `decelerate`, the end of the step that
    reached the line."""
    out, _, _, _ = run_fake(["apex"])
    rec = out.record
    k_cross = int((rec.x[:, 0] >= CFG.distance).to(torch.int8).argmax())
    t_dec, t_stop = float(ev(out, "decelerate")[0]), float(ev(out, "stop")[0])
    assert t_dec == pytest.approx(float(rec.time[k_cross]))
    assert t_stop == pytest.approx(t_dec + CFG.decel_s + CFG.settle_s)
    begin = rec.time - DT  # when each record's step began
    steps = ((begin >= t_dec - 1e-6) & (begin < t_stop - 1e-6)).nonzero().flatten()
    assert len(steps) == round((CFG.decel_s + CFG.settle_s) / DT)
    for k in steps.tolist():
        expect = CFG.speed * max(0.0, 1.0 - (float(begin[k]) - t_dec + DT) / CFG.decel_s)
        assert float(rec.cmd[k, 0]) == pytest.approx(expect, abs=1e-5), k
    assert float(rec.cmd[steps[0], 0]) == pytest.approx(CFG.speed * (1.0 - DT / CFG.decel_s))
    assert float(rec.cmd[k_cross, 0]) == pytest.approx(CFG.speed)  # the crossing step: running


def test_a_line_crossed_in_the_start_ramp_decelerates_from_the_command_there() -> None:
    """With the line reached before the start ramp ends, the command ramps down from the one
    of the crossing step (under the target), never up to the target speed first."""
    cfg = replace(CFG, start_x=-0.2, accel_s=2.0)
    out, _, _, _ = run_fake(["apex"], cfg=cfg)
    rec = out.record
    k_cross = int((rec.x[:, 0] >= cfg.distance).to(torch.int8).argmax())
    at_line = float(rec.cmd[k_cross, 0])
    assert 0.0 < at_line < cfg.speed - 0.1  # the ramp had not reached the target
    after = rec.cmd[k_cross + 1 :, 0]
    assert float(after[0]) == pytest.approx(at_line * (1.0 - DT / cfg.decel_s), abs=1e-5)
    down = after[after >= 0.0]  # before any apex-neg command
    assert bool((down[1:] <= down[:-1] + 1e-6).all())


def test_the_record_holds_each_steps_stage_and_policy() -> None:
    """record.stage[k] is the stage step k was taken in: how many of the stages accelerate,
    run, decelerate and stop had begun by the step's start (DONE from the end on), so the
    step that reached the line is still 'run'; record.mode is RUN from the start signal to
    the switch, STAND otherwise."""
    strategies = ["immediate", "apex", "apex-neg"]
    out, _, _, _ = run_fake(strategies)
    rec = out.record
    begin = (rec.time - DT)[:, None]  # (T, 1)
    starts = out.times[:, [EVENTS.index(e) for e in ("accelerate", "run", "decelerate", "stop")]]
    stage = (starts[None, :, :] <= begin[:, :, None] + 1e-6).sum(-1)  # (T, N)
    stage = torch.where(begin >= ev(out, "end")[None, :] - 1e-6, DONE, stage)
    assert torch.equal(rec.stage, stage)
    running = (begin >= ev(out, "accelerate") - 1e-6) & (begin < ev(out, "switch") - 1e-6)
    assert torch.equal(rec.mode, torch.where(running, RUN, STAND))
    assert (rec.stage == DONE).any()  # the early finishers' records after their end


@pytest.mark.parametrize("apex", [(0.8, 0.8), (0.15, 0.6), (0.6, 0.15)])
def test_the_switch_comes_at_the_first_apex_after_the_wait(apex: tuple[float, float]) -> None:
    """Oracle: 'apex' hands over at the first step from the stop signal on whose last step
    took a foot (left at the clock's phase, right half a cycle on) past its own apex phase;
    'apex-neg' at the first such step from neg_min_s after the stop signal."""
    out, env, _, _ = run_fake(
        ["immediate", "apex", "apex-neg"], phases=replace(PHASES, apex_phase=apex)
    )
    assert out.success.all()
    phase = torch.stack([r["phase"] for r in env.log])  # (steps, worlds) at each step's start
    target = torch.tensor(apex)
    k_stop = (ev(out, "stop") / DT).round().long()
    k_sw = (ev(out, "switch") / DT).round().long()
    assert k_sw[0] == k_stop[0]
    for i, wait in ((1, 0.0), (2, CFG.neg_min_s)):
        k = int(k_stop[i]) + round(wait / DT)
        while True:
            p0, p1 = phase[k - 1, i], phase[k, i]
            feet0 = torch.stack([p0, p0 + 0.5]) % 1
            feet1 = torch.stack([p1, p1 + 0.5]) % 1
            if (((target - feet0) % 1) <= ((feet1 - feet0) % 1)).any():
                break
            k += 1
        assert int(k_sw[i]) == k, (i, apex)


def test_the_race_time_out_runs_during_the_start_ramp_too() -> None:
    """A limit shorter than the start ramp: a runner that stands fails at the limit, still in
    the accelerate stage (no run stage begins)."""
    cfg = replace(CFG, accel_s=1.0, max_race_s=0.5)
    out, _, _, _ = run_fake(["apex"], cfg=cfg, run_value=0.0)
    assert REASONS[int(out.reason[0])] == "timeout"
    assert torch.isnan(ev(out, "run")[0])
    assert float(out.failed_at[0]) == pytest.approx(cfg.stand_s + cfg.race_limit_s, abs=2 * DT)


class StuckClockEnv(FakeEnv):
    """FakeEnv whose gait clock never moves: no foot ever passes its apex."""

    def step(self, action: torch.Tensor):
        phase = self.phase.clone()
        out = super().step(action)
        self.phase = phase
        return out


def test_a_dash_cut_by_the_step_cap_fails_as_a_time_out() -> None:
    """An 'apex' world waits for an apex that never comes: the controller's step cap ends it
    as a time-out (a reason and a failure time), while an 'immediate' world beside it
    succeeds."""
    env = StuckClockEnv(2)
    ctrl = fake_controller(env, strategies=["immediate", "apex"])
    out = ctrl.run()
    assert env.k == ctrl.max_steps()
    assert out.success.tolist() == [True, False]
    assert out.rows()[1]["fail_reason"] == "timeout" and torch.isnan(ev(out, "switch")[1])
    assert float(out.failed_at[1]) == pytest.approx(ctrl.max_steps() * DT)


def test_a_slow_dash_is_not_cut_by_the_step_cap() -> None:
    """The step cap leaves room for the whole race time-out: at 0.25 m/s the 1.2 m race takes
    about 5 s, longer than all the other stages together, and succeeds."""
    cfg = replace(CFG, speed=0.25, max_race_s=None)
    out, _, _, _ = run_fake(["apex"], cfg=cfg)
    assert out.success.tolist() == [True]
    assert float(out.finish_time[0]) == pytest.approx(race_time(cfg), abs=1e-4)


def test_per_world_speeds_time_out_at_the_slowest_worlds_limit() -> None:
    """The default time-out (twice the ideal race plus the ramp, at least 30 s) is the slowest
    world's: over 20 m, 40.5 s at 1 m/s (30 s at 4 m/s)."""
    cfg = replace(CFG, distance=20.0, max_race_s=None)
    assert replace(cfg, speed=4.0).race_limit_s == 30.0
    ctrl = DashController(
        FakeEnv(2), FakePolicy(1.0), FakePolicy(0.0), PHASES, cfg, speeds=[4.0, 1.0]
    )
    assert ctrl.cfg.race_limit_s == pytest.approx(2 * (20.0 + CFG.accel_s))


def test_a_fall_while_standing_is_named_at_the_stand_stage() -> None:
    """A world that falls before the start signal fails at stage 'stand' (code 0, not the -1
    of no fall) and never starts."""
    out, _, _, _ = run_fake(["apex", "apex"], fall_at={1: 2})
    rows = out.rows()
    assert rows[1]["fell_stage"] == "stand" and rows[1]["fail_reason"] == "fell"
    assert rows[0]["fell_stage"] == "" and rows[0]["success"] is True
    assert int(out.fell_stage[1]) == STAGES.index("stand")
    assert torch.isnan(ev(out, "accelerate")[1])


def test_rows_carry_each_trials_own_events_and_strategy() -> None:
    """trials.csv rows: each t_<event> is that event's time for that trial, `stop` its own
    strategy."""
    strategies = ["apex-neg", "immediate", "apex"]
    out, _, _, _ = run_fake(strategies)
    for i, row in enumerate(out.rows()):
        assert row["trial"] == i and row["stop"] == strategies[i]
        assert [row[f"t_{e}"] for e in EVENTS] == pytest.approx(out.times[i].tolist())
