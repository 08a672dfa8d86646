"""Dash trials and their statistics: intervals, paired stop comparisons, start placement,
splits and crossing times, the speed study."""

from __future__ import annotations

import math

import pytest
import torch

from cassie_dash.analysis.stats import wilson
from cassie_dash.dash.config import REASONS
from cassie_dash.dash.splits import crossing_times, split_marks
from cassie_dash.dash.trials import splits_of, summarize

from .dash_fakes import CFG, DT, PHASES, FakeEnv, FakePolicy, run_fake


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

    from cassie_dash.analysis.stats import mcnemar_p

    n, k = b + c, min(b, c)
    extreme = sum(1 for s in product((0, 1), repeat=n) if min(sum(s), n - sum(s)) <= k)
    assert mcnemar_p(b, c) == pytest.approx(min(1.0, extreme / 2**n) if n else 1.0)


def test_stop_pairs_counts_each_trial_once() -> None:
    """Trial i of every strategy is one pair: both / only a / only b / neither add up."""
    from cassie_dash.dash.outcome import DashOutcome
    from cassie_dash.dash.studies import stop_pairs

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
    # exact McNemar on the discordant pairs: 2 vs 0 of 2 -> 2 * (1/2)^2; 1 vs 1 -> 1
    assert r["p_mcnemar"] == pytest.approx(0.5)
    assert rows[("immediate", "apex")]["p_mcnemar"] == pytest.approx(1.0)
    assert rows[("immediate", "apex-neg")]["p_mcnemar"] == pytest.approx(0.5)  # 2 vs 0 again
    assert all(r["both"] + r["a_only"] + r["b_only"] + r["neither"] == 5 for r in rows.values())
    with pytest.raises(ValueError, match="stop_study batch"):
        stop_pairs(out, 3)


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
    t_end = torch.tensor([float("nan"), 1.5, float("nan"), 2.0, 0.1, float("nan")])  # failures
    got = crossing_times(time, x, t0, marks, t_end)
    for n in range(N):
        for j, m in enumerate(marks):
            want = float("nan")
            for k in range(T):
                if not time[k] >= t0[n] - 1e-9 or x[k, n] < m:
                    continue
                if time[k] > t_end[n] + 1e-9:  # after the failure: not the race
                    break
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


def test_the_records_at_the_start_and_at_the_failure_count() -> None:
    """t0's own record may begin a mark's interpolation (world 0 crosses 1 m on the first step
    after its start), and t_end is the last record that counts (world 1 reaches 1 m on it, 2 m
    after it)."""
    time = torch.tensor([0.1, 0.2, 0.3, 0.4], dtype=torch.float64)
    x = torch.tensor([0.0, 0.5, 1.5, 2.5], dtype=torch.float64)[:, None].expand(4, 2)
    t0 = torch.tensor([0.2, 0.1], dtype=torch.float64)
    t_end = torch.tensor([float("nan"), 0.3], dtype=torch.float64)
    got = crossing_times(time, x, t0, [1.0, 2.0], t_end)
    assert got[0].tolist() == pytest.approx([0.05, 0.15])  # 1 m at 0.25 s, 2 m at 0.35 s
    assert float(got[1, 0]) == pytest.approx(0.15) and math.isnan(float(got[1, 1]))


def test_a_failed_trial_has_no_splits_after_its_failure() -> None:
    """World 1 (0.3 m/s) times out at 2 s of race and steps on: no mark it passes afterwards
    is a split, though world 0's race is untouched."""
    from dataclasses import replace

    from cassie_dash.dash.controller import DashController

    cfg = replace(CFG, max_race_s=2.0, hold_s=5.0)
    ctrl = DashController(FakeEnv(2), FakePolicy(1.0), FakePolicy(0.0), PHASES, cfg,
                          place_start=lambda e, x: e.place(x), speeds=[2.0, 0.3])  # fmt: skip
    out = ctrl.run()
    sp = splits_of(out)
    t_acc = float(out.times[1, 1])
    assert out.reason[1] == REASONS.index("timeout") and out.failed_at[1] > t_acc + 2.0 - 1e-6
    assert math.isnan(out.failed_at[0]) and not math.isnan(float(sp.times[0, -1]))
    assert float(out.record.x[:, 1].max()) > cfg.distance  # it did pass the line, later
    assert torch.isnan(sp.times[1]).all() and math.isnan(float(sp.cruise_speed[1]))


def test_a_fall_on_the_crossing_step_is_no_split_either() -> None:
    """The controller gives no finish to a world that falls on the step it crosses the line
    (the record is the fallen robot); its splits agree: no finish, no cruising speed."""
    ref, _, _, _ = run_fake(["apex"])
    crossed = ref.record.x[:, 0] >= CFG.distance
    k = int(crossed.to(torch.int8).argmax())  # record k is after env step k (the first at 0)
    out, _, _, _ = run_fake(["apex"], fall_at={0: k})
    assert math.isfinite(float(ref.finish_time[0])) and out.reason[0] == REASONS.index("fell")
    assert float(out.fall[0, 1]) >= CFG.distance > float(out.record.x[k - 1, 0])
    assert math.isnan(float(out.finish_time[0]))
    sp = splits_of(out)
    assert math.isnan(float(sp.times[0, -1])) and math.isnan(float(sp.cruise_speed[0]))
    later, _, _, _ = run_fake(["apex"], fall_at={0: k + 1})  # a step later: it finished
    assert math.isfinite(float(splits_of(later).times[0, -1]))


def test_split_marks() -> None:
    assert split_marks(100.0) == [10.0 * i for i in range(1, 11)]
    assert split_marks(25.0) == [10.0, 20.0, 25.0]
    with pytest.raises(ValueError, match="distance=0"):
        split_marks(0.0)


def test_speed_study_rows_on_a_scripted_dash(monkeypatch, tmp_path) -> None:
    """One row per speed with its own trials; the scripted robot cruises at the command, so
    cruising = speed and the start costs the ramp's lost distance at every speed."""
    from cassie_dash.dash import studies as T
    from cassie_dash.dash import trials

    monkeypatch.setattr(trials, "make_dash_env", lambda n, **kw: FakeEnv(n))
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


def test_cruise_speed_is_the_second_halfs_and_the_start_loss_the_rest() -> None:
    """A scripted pelvis at 2 m/s to 40 m, then 4 m/s to the line at 100 m (x from -0.2 m, the
    signal at t = 1 s): cruising 4 m/s over 50-100 m, and the race time less 100.2 m at 4 m/s
    is what the start cost."""
    from types import SimpleNamespace

    from cassie_dash.dash.splits import dash_splits

    dt, t0, x0 = 0.025, 1.0, -0.2
    time = torch.arange(1, 2001) * dt
    t = (time - t0).clamp(min=0.0)
    t_fast = (40.0 - x0) / 2.0  # when the pelvis reaches 40 m
    x = torch.where(t < t_fast, x0 + 2.0 * t, 40.0 + 4.0 * (t - t_fast)).double()
    sp = dash_splits(SimpleNamespace(time=time.double(), x=x[:, None]), torch.tensor([t0]), 100.0)
    race = t_fast + 60.0 / 4.0
    assert float(sp.times[0, -1]) == pytest.approx(race, abs=1e-6)
    assert float(sp.cruise_speed[0]) == pytest.approx(4.0, abs=1e-6)
    assert float(sp.start_loss[0]) == pytest.approx(race - 100.2 / 4.0, abs=1e-6)
    assert float(sp.times[0, 1]) == pytest.approx((20.0 - x0) / 2.0, abs=1e-6)  # the 20 m mark


def test_the_start_loss_counts_the_course_from_where_the_pelvis_was_at_the_signal() -> None:
    """The pelvis creeps from -0.5 m to -0.2 m while standing, then runs at 4 m/s from the
    signal (t = 1 s, a record): a flying start, no loss, counted from x = -0.2 m at the signal,
    not from the first record nor the one before the signal."""
    from types import SimpleNamespace

    from cassie_dash.dash.splits import dash_splits

    dt, t0 = 0.025, 1.0
    time = torch.arange(1, 2001, dtype=torch.float64) * dt
    creep = -0.5 + 0.3 * (time - dt) / (t0 - dt)
    x = torch.where(time < t0 - 1e-9, creep, -0.2 + 4.0 * (time - t0))
    sp = dash_splits(SimpleNamespace(time=time, x=x[:, None]), torch.tensor([t0]), 100.0)
    assert float(sp.times[0, -1]) == pytest.approx(100.2 / 4.0, abs=1e-6)
    assert float(sp.start_loss[0]) == pytest.approx(0.0, abs=1e-6)


def test_stop_study_rows_count_finishes_and_failures_after_the_line(monkeypatch) -> None:
    """Per strategy: trials, how many reached the line, successes (Wilson interval) and the
    failures that came after the line (the stop's own), on a scripted outcome of 3 x 4."""
    from cassie_dash.dash import studies as S
    from cassie_dash.dash.outcome import DashOutcome

    ok = torch.tensor([[1, 1, 0, 0], [1, 1, 1, 0], [1, 1, 1, 1]], dtype=torch.bool).flatten()
    finish = torch.tensor([[20, 20, 20, float("nan")], [20] * 3 + [float("nan")], [20] * 4])
    n = ok.numel()
    nan = torch.full((n,), float("nan"))
    out = DashOutcome(
        success=ok, finish_time=finish.flatten().float(), times=nan[:, None],
        fell_stage=-torch.ones(n), fall=nan[:, None].expand(n, 2), reason=torch.zeros(n),
        speed=torch.ones(n), strategy=torch.arange(3).repeat_interleave(4), distance=100.0,
    )  # fmt: skip
    monkeypatch.setattr(S, "run_trials", lambda *a, **k: (out, None))
    rows, _, _ = S.stop_study(None, None, None, trials=4)
    got = {
        r["stop"]: (r["trials"], r["finished"], r["success"], r["failed_after_finish"])
        for r in rows
    }
    assert got == {"immediate": (4, 3, 2, 1), "apex": (4, 3, 3, 0), "apex-neg": (4, 4, 4, 0)}
    lo, hi = S.wilson(2, 4)
    assert (rows[0]["rate"], rows[0]["ci_low"], rows[0]["ci_high"]) == (0.5, lo, hi)


def test_run_trials_gives_each_world_its_strategy_and_speed(monkeypatch) -> None:
    """run_trials hands the per-world stop strategies and target speeds to the controller:
    each world's outcome carries its own, and its dash stops by it (immediate: the switch at
    the stop signal; the apex strategies later)."""
    from cassie_dash.dash import trials
    from cassie_dash.dash.config import EVENTS, STOP_STRATEGIES

    monkeypatch.setattr(trials, "make_dash_env", lambda n, **kw: FakeEnv(n))
    strategies, speeds = ["apex-neg", "immediate", "apex"], [1.0, 2.0, 1.5]
    out, _ = trials.run_trials(
        FakePolicy(1.0), FakePolicy(0.0), PHASES, CFG, trials=3, strategies=strategies,
        place_start=lambda e, x: e.place(x), speeds=speeds,
    )  # fmt: skip
    assert out.success.all()
    assert [STOP_STRATEGIES[int(s)] for s in out.strategy] == strategies
    assert out.speed.tolist() == speeds
    stop, switch = out.times[:, EVENTS.index("stop")], out.times[:, EVENTS.index("switch")]
    assert (
        float(switch[1]) == float(stop[1])
        and float(switch[0]) >= float(stop[0]) + CFG.neg_min_s - 1e-6
    )
