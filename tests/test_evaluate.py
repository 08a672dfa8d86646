"""`evaluate_run`'s table against a plain per-world recomputation from the same rollout."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch

from cassie_dash.analysis import evaluate as E
from cassie_dash.analysis.rollout import cost_of_transport
from cassie_dash.gait import clock
from cassie_dash.gait.schedule import HandTuned
from cassie_dash.learn.policy import Policy
from cassie_dash.tasks.run import RunTaskConfig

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
    half a cycle on); loaded is the vertical force above CONTACT_N."""
    phase = torch.tensor([[0.1, 0.7], [0.55, 0.3]])  # (T=2, N=2)
    ratio = torch.tensor([0.4, 0.8])
    force = torch.zeros(2, 2, 2, 3)
    force[0, 0, 0, 2], force[1, 1, 1, 2] = E.CONTACT_N + 1, E.CONTACT_N - 1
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
