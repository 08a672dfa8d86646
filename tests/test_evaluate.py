"""`evaluate_run`'s table against a plain per-world recomputation from the same rollout."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from cassie_dash.analysis import evaluate as E
from cassie_dash.analysis.rollout import Trace, cost_of_transport, eval_config, rollout
from cassie_dash.gait import clock
from cassie_dash.gait.schedule import HandTuned
from cassie_dash.learn.policy import Policy
from cassie_dash.model.constants import TOTAL_MASS
from cassie_dash.tasks.run import RunTask, RunTaskConfig

SHIPPED = Path(__file__).resolve().parents[1] / "policies" / "run"


class KickSome:
    """The shipped running policy, with every third world kicked off balance after 0.5 s:
    each group has worlds that run and a world that falls."""

    def __init__(self) -> None:
        self.policy = Policy.load(SHIPPED)
        self.meta = self.policy.meta
        self.k = 0

    def __getattr__(self, name: str):
        return getattr(self.policy, name)

    def reset(self, mask=None) -> None:
        self.policy.reset(mask)
        self.k = 0

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        a = self.policy.act(obs)
        if self.k >= 20:
            a[2::3] = 2.0
        self.k += 1
        return a


def test_the_table_matches_a_plain_recomputation(monkeypatch) -> None:
    speeds, episodes, seconds, settle, delta = [1.0, 2.0], 3, 2.0, 0.5, 0.05
    seen = {}
    real = E.rollout

    def spy(policy, env, cmd, ratio, freq, steps, **kw):
        seen.update(cmd=cmd.clone(), ratio=ratio.clone(), freq=freq.clone())
        seen["trace"] = real(policy, env, cmd, ratio, freq, steps, **kw)
        return seen["trace"]

    monkeypatch.setattr(E, "rollout", spy)
    ev = E.run_evaluation(
        KickSome(), speeds, seconds=seconds, settle_s=settle, ramp_s=0.5, episodes=episodes,
        ratio_delta=delta, physics_dt=0.0025, nthread=1,
    )  # fmt: skip
    rows = ev.rows
    tr, dt = seen["trace"], 0.025
    start, steps = round(settle / dt), round(seconds / dt)
    lo, hi = RunTaskConfig().ratio_range
    assert [r.command for r in rows] == speeds
    for i, v in enumerate(speeds):
        ratio = min(max(float(HandTuned()(torch.tensor([v]))[0]) + delta, lo), hi)
        world_speeds, cots, agree, chance = [], [], [], []
        for w in range(i * episodes, (i + 1) * episodes):
            assert float(seen["cmd"][w]) == v
            assert float(seen["ratio"][w]) == pytest.approx(ratio)
            up = [t for t in range(start, steps) if bool(tr.alive[t, w])]
            if up:
                world_speeds.append(sum(float(tr.base_vel[t, w, 0]) for t in up) / len(up))
            if not bool(tr.fell[w]):
                cots.append(float(cost_of_transport(tr, start)[w]))
            hits, n_stance, n_loaded = 0, [0, 0], [0, 0]
            for t in up:
                for foot, shift in ((0, 0.0), (1, 0.5)):
                    phi = torch.tensor([(float(tr.phase[t, w]) + shift) % 1.0])
                    stance = 1.0 - float(clock.swing_indicator(phi, torch.tensor([ratio])))
                    loaded = float(tr.foot_force[t, w, foot, 2]) > 30.0
                    hits += (stance > 0.5) == loaded
                    n_stance[foot] += stance > 0.5
                    n_loaded[foot] += loaded
            if up:
                agree.append(hits / (2 * len(up)))
                sp = [(a / len(up), b / len(up)) for a, b in zip(n_stance, n_loaded, strict=True)]
                chance.append(sum(a * b + (1 - a) * (1 - b) for a, b in sp) / 2)
                assert float(ev.world_agreement[w]) == pytest.approx(agree[-1], abs=1e-6)
                assert float(ev.world_speed[w]) == pytest.approx(world_speeds[-1], abs=1e-5)
        r = rows[i]
        mean_speed = sum(world_speeds) / len(world_speeds)
        assert r.mean_speed == pytest.approx(mean_speed, abs=1e-5)
        assert r.error == pytest.approx(abs(mean_speed - v), abs=1e-5)
        fell = [bool(tr.fell[w]) for w in range(i * episodes, (i + 1) * episodes)]
        assert r.fell_fraction == pytest.approx(sum(fell) / episodes)
        finite = [c for c in cots if math.isfinite(c)]
        if finite:
            assert r.cot == pytest.approx(sum(finite) / len(finite), rel=1e-5)
        else:
            assert math.isnan(r.cot)
        if agree:
            assert r.clock_agreement == pytest.approx(sum(agree) / len(agree), abs=1e-6)
            assert r.clock_chance == pytest.approx(sum(chance) / len(chance), abs=1e-6)
        else:
            assert math.isnan(r.clock_agreement) and math.isnan(r.clock_chance)
        ys = [abs(float(tr.base_pos[-1, w, 1])) for w in range(i * episodes, (i + 1) * episodes)]
        ys = [y for y, f in zip(ys, fell, strict=True) if not f]  # a fallen robot's y: no drift
        if ys:
            assert r.lateral_drift == pytest.approx(sum(ys) / len(ys), abs=1e-6)
        else:
            assert math.isnan(r.lateral_drift)
    seen["fell"] = tr.fell.tolist()
    assert any(seen["fell"]) and not all(seen["fell"])  # both kinds of world were measured


def test_recorded_qpos_is_the_worlds_pose() -> None:
    """`record_qpos` keeps the named worlds' whole qpos (their pelvis is the trace's base_pos,
    a fallen world's too) and changes nothing in the table."""
    kw = dict(seconds=1.0, settle_s=0.5, ramp_s=0.5, episodes=3, physics_dt=0.0025, nthread=1)
    worlds = E.first_episodes(2, 3)
    assert worlds == [0, 3]
    ev = E.run_evaluation(KickSome(), [1.0, 2.0], record_qpos=[0, 3, 5], **kw)
    tr = ev.trace
    assert tr.qpos is not None and tr.qpos.shape == (tr.steps, 3, 35)
    for k, w in enumerate([0, 3, 5]):
        assert torch.equal(tr.qpos[:, k, :3], tr.base_pos[:, w])
    assert bool(tr.fell[5]) and not bool(tr.fell[3])  # world 5 was kicked over, 3 was not
    assert E.as_dicts(E.evaluate_run(KickSome(), [1.0, 2.0], **kw)) == E.as_dicts(ev.rows)
    assert E.run_evaluation(KickSome(), [1.0], **kw).trace.qpos is None


def test_gait_runs_match_a_plain_loop() -> None:
    """The gait diagram's bars are exactly the runs of True, in seconds from t0."""
    from cassie_dash.analysis.figures import _runs

    rng = torch.Generator().manual_seed(3)
    for _ in range(20):
        mask = torch.rand(int(torch.randint(1, 30, (1,), generator=rng)), generator=rng) > 0.5
        m = mask.numpy()
        want, start = [], None
        for i, v in enumerate([*m.tolist(), False]):
            if v and start is None:
                start = i
            elif not v and start is not None:
                want.append((1.0 + start * 0.025, (i - start) * 0.025))
                start = None
        got = _runs(m, 1.0, 0.025)
        assert [w for _, w in got] == pytest.approx([w for _, w in want])
        assert [a for a, _ in got] == pytest.approx([a for a, _ in want])


def test_clock_stance_and_loaded_are_per_foot() -> None:
    """clock_stance puts a foot in stance on [0, 1 - ratio) of its own phase (the right foot
    half a cycle on); loaded is the vertical force above CONTACT_N (strictly)."""
    phase = torch.tensor([[0.1, 0.7], [0.55, 0.3]])  # (T=2, N=2)
    ratio = torch.tensor([0.4, 0.8])
    force = torch.zeros(2, 2, 2, 3)
    force[0, 0, 0, 2], force[1, 1, 1, 2] = E.CONTACT_N + 1, E.CONTACT_N - 1
    force[0, 1, 1, 2] = E.CONTACT_N  # exactly at it: not more than it, not loaded
    tr = SimpleNamespace(phase=phase, foot_force=force)
    st = E.clock_stance(tr, ratio)
    for t in range(2):
        for w in range(2):
            for foot in range(2):
                phi = (float(phase[t, w]) + 0.5 * foot) % 1.0
                assert bool(st[t, w, foot]) == (phi < 1.0 - float(ratio[w])), (t, w, foot)
    assert E.loaded(tr).tolist() == [
        [[True, False], [False, False]],
        [[False, False], [False, False]],
    ]


A, B = 0.2, 0.7  # phases: left in stance and right in swing / the other way round (ratio < 0.6)


def constructed_trace() -> Trace:
    """Six worlds of 8 steps, the settle 4 steps (a [0, 2] m/s table of 3 episodes): world 1
    falls before the settle, 4 and 5 after it (at steps 6 and 7), world 2 steps in place; the
    steps before the settle and a fallen world's steps carry values that must not count."""
    n, steps = 6, 8
    alive = torch.ones(steps, n, dtype=torch.bool)
    alive[2:, 1], alive[6:, 4], alive[7:, 5] = False, False, False
    vx = torch.full((steps, n), 100.0)  # before the settle and fallen: left out
    vx[4:, 0] = torch.tensor([0.9, 1.1, 1.3, 0.9])  # mean 1.05
    vx[4:, 2] = torch.tensor([0.5, 0.7, 0.6, 0.6])  # 0.6
    vx[4:, 3] = torch.tensor([2.0, 2.2, 2.4, 2.2])  # 2.2
    vx[4:6, 4] = torch.tensor([1.5, 1.7])  # 1.6 while up
    vx[4:7, 5] = torch.tensor([1.8, 1.8, 2.1])  # 1.9 while up
    t = torch.arange(steps, dtype=torch.float32)
    x = torch.stack([0.5 * t, 1.0 * t, 0 * t, 0.25 * t, 0.5 * t, 0.25 * t], -1)
    y = torch.zeros(steps, n)
    y[-1] = torch.tensor([-0.3, 5.0, 0.1, 0.25, -3.0, 4.0])
    torque, motor_vel = torch.zeros(steps, n, 10), torch.zeros(steps, n, 10)
    torque[..., 0], motor_vel[..., 0] = 1.0, (t + 1)[:, None]  # step t: t + 1 W
    phase = torch.full((steps, n), A)
    phase[7, 0], phase[5, 5] = B, B
    load = torch.zeros(steps, n, 2, dtype=torch.bool)  # [left, right]
    load[:, 1] = True  # world 1 (fallen before the settle): no clock agreement at all
    load[4:, 0, 0] = torch.tensor([1, 1, 0, 0], dtype=torch.bool)
    load[4:, 0, 1] = torch.tensor([1, 0, 0, 0], dtype=torch.bool)
    load[:, 2, 0] = True
    load[4:, 3, 0] = True
    load[6:, 3, 1] = True
    load[4:, 4, 0] = torch.tensor([1, 0, 1, 1], dtype=torch.bool)  # the fallen steps agree
    load[4:, 5, 0] = torch.tensor([1, 0, 0, 0], dtype=torch.bool)
    load[4:, 5, 1] = torch.tensor([0, 1, 1, 0], dtype=torch.bool)
    force = torch.zeros(steps, n, 2, 3)
    force[..., 2] = load.float() * 200.0
    z = torch.zeros(steps, n)
    return Trace(
        base_pos=torch.stack([x, y, torch.ones_like(x)], -1), base_vel=torch.stack([vx, z, z], -1),
        foot_pos=torch.zeros(steps, n, 2, 3), foot_force=force, torque=torque,
        motor_vel=motor_vel, action=torch.zeros(steps, n, 10), phase=phase, speed_cmd=z,
        alive=alive, fell=~alive[-1], dt=0.025,
    )  # fmt: skip


def fake_rollout(seen: dict):
    """A stand-in for `rollout` that records what it was given and returns the constructed
    trace."""

    def run(policy, env, cmd, ratio, freq, steps, **kw) -> Trace:
        seen.update(cmd=cmd.clone(), ratio=ratio.clone(), freq=freq.clone(), steps=steps)
        return constructed_trace()

    return run


EVAL_KW = dict(seconds=0.2, settle_s=0.1, ramp_s=0.0, episodes=3, physics_dt=0.0025, nthread=1)


def test_the_table_by_hand_on_a_constructed_trace(monkeypatch) -> None:
    """Each number of a row is over its own episodes, the alive steps after the settle and
    (cot, drift) the worlds that did not fall: a world fallen before the settle has no speed
    or agreement (NaN, left out of the row's means), a survivor stepping in place no cot."""
    seen: dict = {}
    monkeypatch.setattr(E, "rollout", fake_rollout(seen))
    ev = E.run_evaluation(Policy.load(SHIPPED), [0.0, 2.0], **EVAL_KW)
    assert seen["steps"] == 8 and seen["cmd"].tolist() == [0.0] * 3 + [2.0] * 3
    r0, r2 = ev.rows
    world_speed = [1.05, math.nan, 0.6, 2.2, 1.6, 1.9]
    np.testing.assert_allclose(ev.world_speed.numpy(), world_speed, rtol=1e-6)
    agree = [5 / 8, math.nan, 1.0, 6 / 8, 3 / 4, 4 / 6]
    np.testing.assert_allclose(ev.world_agreement.numpy(), agree, rtol=1e-6)
    assert (r0.command, r2.command) == (0.0, 2.0)
    assert r0.mean_speed == pytest.approx((1.05 + 0.6) / 2) and r0.error == pytest.approx(0.825)
    assert r2.mean_speed == pytest.approx(1.9) and r2.error == pytest.approx(0.1)
    assert r0.fell_fraction == pytest.approx(1 / 3) and r2.fell_fraction == pytest.approx(2 / 3)
    work = (5 + 6 + 7 + 8) * 0.025  # steps 4..7 after the settle
    assert r0.cot == pytest.approx(work / (TOTAL_MASS * 9.81 * 2.0), rel=1e-5)  # world 2: NaN
    assert r2.cot == pytest.approx(work / (TOTAL_MASS * 9.81 * 1.0), rel=1e-5)
    assert r0.lateral_drift == pytest.approx(0.2) and r2.lateral_drift == pytest.approx(0.25)
    assert r0.clock_agreement == pytest.approx((5 / 8 + 1.0) / 2)
    assert r2.clock_agreement == pytest.approx((6 / 8 + 3 / 4 + 4 / 6) / 3)
    # chance s p + (1 - s)(1 - p) per foot: world 0 (left 3/4, 1/2; right 1/4, 1/4), world 2
    # and 3's left foot 1, world 3's right (0, 1/2), 4 (1, 1/2; 0, 0), 5 (2/3, 1/3; 1/3, 2/3)
    assert r0.clock_chance == pytest.approx(((0.5 + 0.625) / 2 + 1.0) / 2)
    assert r2.clock_chance == pytest.approx((0.75 + 0.75 + 4 / 9) / 3)


def test_gait_offsets_are_applied_then_clamped_to_the_trained_ranges(monkeypatch) -> None:
    """ratio + ratio_delta and freq + freq_delta, each clamped to the task's range (the hand
    schedule: 0.4, 1.25 Hz at 0 m/s; 0.5333, 1.5625 Hz at 2 m/s)."""
    seen: dict = {}
    monkeypatch.setattr(E, "rollout", fake_rollout(seen))
    ev = E.run_evaluation(
        Policy.load(SHIPPED), [0.0, 2.0], ratio_delta=0.45, freq_delta=1.6, **EVAL_KW
    )
    (rlo, rhi), (flo, fhi) = RunTaskConfig().ratio_range, RunTaskConfig().freq_range
    assert (rhi, fhi) == (0.95, 3.0)
    np.testing.assert_allclose(ev.ratio.numpy(), [0.85] * 3 + [rhi] * 3, rtol=1e-6)
    np.testing.assert_allclose(ev.freq.numpy(), [2.85] * 3 + [fhi] * 3, rtol=1e-6)
    assert torch.equal(seen["ratio"], ev.ratio) and torch.equal(seen["freq"], ev.freq)
    ev = E.run_evaluation(
        Policy.load(SHIPPED), [0.0, 2.0], ratio_delta=-0.4, freq_delta=-1.0, **EVAL_KW
    )
    np.testing.assert_allclose(ev.ratio.numpy(), [rlo] * 3 + [0.4 / 3] * 3, rtol=1e-5)
    np.testing.assert_allclose(ev.freq.numpy(), [flo] * 3 + [0.5625] * 3, rtol=1e-5)


def test_the_run_must_outlast_the_settle_by_a_step(monkeypatch) -> None:
    """seconds equal to the settle leaves no step to average: refused before any simulation."""
    monkeypatch.setattr(E, "rollout", fake_rollout({}))
    with pytest.raises(ValueError, match="must exceed the 0.5 s settle"):
        E.run_evaluation(Policy.load(SHIPPED), [1.0], seconds=0.5, settle_s=0.5)
    with pytest.raises(ValueError, match=r"speeds \[6.5\]"):
        E.run_evaluation(Policy.load(SHIPPED), [6.5, 1.0], seconds=1.0, settle_s=0.5)


class Still:
    """Holds the neutral pose (zero action)."""

    def reset(self, mask=None) -> None:
        pass

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.zeros(obs.shape[0], 10)


def test_rollout_ramps_the_command_and_keeps_a_fall(monkeypatch) -> None:
    """Over ramp_s (4 steps) the command is speed x (t + 1) / 4 at step t, the full speed from
    the ramp's last step; a world once terminated stays not alive (and fell) even when the env
    stops saying so."""
    env = RunTask(eval_config(2, nthread=1))
    real_step, calls = env.step, []

    def step(action: torch.Tensor):
        out = real_step(action)
        calls.append(1)
        out[3]["terminated"] = torch.tensor([False, len(calls) == 3])  # world 1 at step 2 only
        return out

    monkeypatch.setattr(env, "step", step)
    cmd = torch.tensor([2.0, 1.0])
    tr = rollout(Still(), env, cmd, *HandTuned()(cmd), 6, ramp_s=4 * 0.025)
    ramp = torch.tensor([0.25, 0.5, 0.75, 1.0, 1.0, 1.0])
    torch.testing.assert_close(tr.speed_cmd, ramp[:, None] * cmd)
    assert tr.alive[:, 0].all() and tr.alive[:, 1].tolist() == [True, True] + [False] * 4
    assert tr.fell.tolist() == [False, True]
