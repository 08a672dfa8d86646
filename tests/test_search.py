"""Gait-parameter search: grid, costs, normalization, score, top 5, cubic fit, CLI."""

from __future__ import annotations

import csv
import json
import sys

import numpy as np
import pytest
import torch

from cassie_dash.analysis.rollout import COT_MIN_DISTANCE, Trace, cost_of_transport
from cassie_dash.analysis.scoring import (
    COST_NAMES,
    fit_schedule,
    normalize_costs,
    score_table,
    scores,
    table_schedule,
    top_ranks,
)
from cassie_dash.analysis.search import (
    SearchConfig,
    gait_grid,
    settle_steps,
    validate,
    window_costs,
)
from cassie_dash.commands.analysis import search_main
from cassie_dash.gait.schedule import Polynomial, resolve
from cassie_dash.model.constants import JOINT_TORQUE_LIMIT, NOLOAD_SPEED_JOINT, TOTAL_MASS

from .helpers import Interrupt


class FakePolicy:
    """Holds the neutral pose; a stride frequency above 2.4 Hz makes it kick and fall."""

    def reset(self, mask=None) -> None:
        pass

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        a = torch.zeros(obs.shape[0], 10)
        a[obs[:, 38] > 2.4] = 1.0  # obs[38] = freq command
        return a


def test_grid_is_clipped_and_deduplicated() -> None:
    g = gait_grid(SearchConfig(speed_min=0.5, speed_max=5.0))
    speeds = np.unique(g["speed"])
    np.testing.assert_allclose(speeds, np.arange(1, 11) * 0.5)
    at = g["speed"] == 0.5  # hand 0.4, 1.25 Hz: nothing clipped
    assert at.sum() == 81
    np.testing.assert_allclose(np.unique(g["ratio"][at]), 0.2 + 0.05 * np.arange(9))
    np.testing.assert_allclose(np.unique(g["freq"][at]), 0.625 + 0.15625 * np.arange(9))
    top = g["speed"] == 5.0  # hand 0.8: 0.6 ... 1.0 clipped to 0.95 -> 0.6..0.95 (8 values)
    ratios = np.unique(g["ratio"][top])
    np.testing.assert_allclose(ratios, [0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95])
    assert top.sum() == 8 * 9
    assert len({(r, f) for r, f in zip(g["ratio"][top], g["freq"][top], strict=True)}) == 72


def test_settle_grows_linearly_with_speed() -> None:
    s = settle_steps(np.array([0.0, 0.5, 2.75, 5.0, 6.0]), SearchConfig())
    np.testing.assert_array_equal(s, [50, 50, 150, 250, 250])


@pytest.mark.parametrize("speeds", [(5.0, 0.5), (2.0, 2.0), (0.5, float("nan"))])
def test_settle_speeds_out_of_order_are_refused(speeds) -> None:
    """Reversed (or equal, or NaN) anchors would clamp every speed to one settling period."""
    with pytest.raises(ValueError, match=r"SearchConfig.settle_speeds=\(" + str(speeds[0])):
        validate(SearchConfig(settle_speeds=speeds), (0.0, 5.0))
    validate(SearchConfig(settle_speeds=(1.0, 4.0)), (0.0, 5.0))


def test_normalization_score_and_falls_by_hand() -> None:
    raw = {
        "speed_error": np.array([1.0, 2.0, 3.0, 9.0, 2.0]),
        "cot": np.array([0.2, 0.2, 0.2, 5.0, 0.2]),
        "torque": np.array([0.1, 0.3, 0.2, 1.0, 0.2]),
        "motor_speed": np.array([0.4, 0.4, 0.4, 0.0, 0.4]),
    }
    fell = np.array([False, False, False, True, False])
    norm = normalize_costs(raw, fell)
    # means over the four survivors: 2, 0.2, 0.2, 0.4
    np.testing.assert_allclose(norm["speed_error_norm"], [0.5, 1.0, 1.5, 4.5, 1.0])
    np.testing.assert_allclose(norm["torque_norm"], [0.5, 1.5, 1.0, 5.0, 1.0])
    np.testing.assert_allclose(norm["cot_norm"][[0, 1, 2, 4]], 1.0)
    for k in COST_NAMES:  # each normalized cost averages 1 over the survivors
        assert norm[f"{k}_norm"][~fell].mean() == pytest.approx(1.0)
    s = scores(norm, fell)
    np.testing.assert_allclose(s, [1 / 4.0, 1 / 5.5, 1 / 5.5, 0.0, 1 / 5.0])
    speed = np.array([1.0, 1.0, 1.0, 1.0, 2.0])
    np.testing.assert_array_equal(top_ranks(speed, s, fell, 5), [1, 2, 3, 0, 1])
    np.testing.assert_array_equal(top_ranks(speed, s, fell, 2), [1, 2, 0, 0, 1])


def test_window_cot_is_undefined_in_place_and_backward() -> None:
    """A world that shuffles in place (1 mm) or drifts back gets NaN, not work / 1 mm."""
    t_steps, n = 4, 3
    x = torch.tensor([[0, 0, 0.0005, 0.001], [0, 0, -0.2, -0.4], [0, 0.5, 1.0, 1.5]]).T
    z = torch.zeros(t_steps, n, 3)
    tr = Trace(
        base_pos=torch.stack([x, torch.zeros_like(x), torch.ones_like(x)], -1),
        base_vel=z.clone(),
        foot_pos=torch.zeros(t_steps, n, 2, 3),
        foot_force=torch.zeros(t_steps, n, 2, 3),
        torque=torch.full((t_steps, n, 10), 10.0),
        motor_vel=torch.full((t_steps, n, 10), 1.0),
        action=torch.zeros(t_steps, n, 10),
        phase=z[..., 0],
        speed_cmd=z[..., 0],
        alive=torch.ones(t_steps, n, dtype=torch.bool),
        fell=torch.zeros(n, dtype=torch.bool),
        dt=0.025,
    )
    c = window_costs(tr, torch.tensor([1, 1, 1]), 3, torch.tensor([1.0, 1.0, 1.0]))
    assert np.isnan(c["cot"][0]) and np.isnan(c["cot"][1])
    work = 3 * 100.0 * 0.025  # 3 steps of 10 joints x 10 W
    np.testing.assert_allclose(c["cot"][2], work / (TOTAL_MASS * 9.81 * 1.5), 1e-5)


def test_an_undefined_cot_neither_rescales_the_others_nor_wins() -> None:
    """A survivor with an undefined cot is left out of the cot mean (the others' normalized
    cots and their order are those without it) and gets the survivors' worst cot."""
    raw = {
        "speed_error": np.array([0.1, 0.1, 0.1, 0.1, 0.1]),
        "cot": np.array([0.2, 0.4, np.nan, 0.3, 9.0]),
        "torque": np.array([0.2, 0.2, 0.2, 0.2, 0.2]),
        "motor_speed": np.array([0.3, 0.3, 0.3, 0.3, 0.3]),
    }
    fell = np.array([False, False, False, False, True])
    norm = normalize_costs(raw, fell)
    np.testing.assert_allclose(norm["cot_norm"][:4], [2 / 3, 4 / 3, 4 / 3, 1.0])  # mean 0.3
    without = normalize_costs({k: v[[0, 1, 3]] for k, v in raw.items()}, fell[[0, 1, 3]])
    np.testing.assert_allclose(norm["cot_norm"][[0, 1, 3]], without["cot_norm"])
    s = scores(norm, fell)
    assert 0.0 < s[2] <= s[1] < s[3] < s[0] and s[4] == 0.0
    assert np.isnan(raw["cot"][2])  # the raw column keeps saying undefined
    # every survivor undefined (e.g. a 0 m/s target): cot weighs alike, the rest ranks
    raw0 = raw | {"cot": np.full(5, np.nan), "torque": np.array([0.1, 0.3, 0.2, 0.2, 0.2])}
    norm0 = normalize_costs(raw0, fell)
    np.testing.assert_allclose(norm0["cot_norm"][:4], 1.0)
    s0 = scores(norm0, fell)
    assert np.all(s0[:4] > 0) and s0[0] > s0[2] > s0[1]
    speed = np.ones(5)
    np.testing.assert_array_equal(top_ranks(speed, s0, fell, 5), [1, 4, 2, 3, 0])


def test_top5_keeps_the_five_best_survivors_per_speed() -> None:
    rng = np.random.default_rng(0)
    speed = np.repeat([1.0, 2.0], 9)
    s = rng.permutation(18) / 18.0 + 0.01
    fell = np.zeros(18, dtype=bool)
    fell[[0, 10]] = True
    rank = top_ranks(speed, s, fell, 5)
    for v in (1.0, 2.0):
        at = np.flatnonzero((speed == v) & ~fell)
        best = at[np.argsort(-s[at])][:5]
        np.testing.assert_array_equal(rank[best], [1, 2, 3, 4, 5])
        assert (rank[(speed == v)] > 0).sum() == 5
    assert rank[0] == 0 and rank[10] == 0


def test_cubic_fit_recovers_a_cubic_and_drops_degree() -> None:
    coef = (0.3, 0.05, 0.02, -0.003)  # lowest order first
    v = np.repeat(np.arange(1.0, 6.0), 5)
    spread = np.tile([-0.02, -0.01, 0.0, 0.01, 0.02], 5)  # zero mean per speed
    truth = sum(c * v**k for k, c in enumerate(coef))
    fit = fit_schedule(v, truth + spread, 2.0 * truth - spread, degree=3)
    np.testing.assert_allclose(fit.ratio_coef, coef, atol=1e-9)
    np.testing.assert_allclose(fit.freq_coef, 2.0 * np.array(coef), atol=1e-9)
    assert fit.speed_range == (1.0, 5.0)
    # two speeds: a line through the per-speed means (hand computed)
    fit = fit_schedule(np.array([2.0, 2.0, 4.0, 4.0]), np.array([0.4, 0.6, 0.7, 0.9]),
                       np.array([1.0, 1.0, 2.0, 2.0]))  # fmt: skip
    np.testing.assert_allclose(fit.ratio_coef, [0.2, 0.15], atol=1e-12)  # 0.5 at 2, 0.8 at 4
    np.testing.assert_allclose(fit.freq_coef, [0.0, 0.5], atol=1e-12)
    with pytest.raises(ValueError, match="2 speeds"):
        fit_schedule(np.array([2.0, 2.0]), np.array([0.4, 0.5]), np.array([1.0, 1.1]))


def test_window_costs_by_hand() -> None:
    t_steps, n, dt = 6, 2, 0.025
    vx = torch.tensor([[0, 0, 1, 3, 5, 5], [0, 0, 0, 4, 6, 9]], dtype=torch.float32).T
    x = torch.tensor([[0, 0.1, 0.2, 0.4, 0.7, 1.0], [0, 0, 0.1, 0.3, 0.6, 1.2]]).T
    lim = torch.tensor(JOINT_TORQUE_LIMIT, dtype=torch.float32)
    w = torch.zeros(10)
    w[0], w[1] = 2.0, -2.0  # joint 1 absorbs power: not counted
    z = torch.zeros(t_steps, n, 3)
    tr = Trace(
        base_pos=torch.stack([x, torch.zeros_like(x), torch.ones_like(x)], -1),
        base_vel=torch.stack([vx, torch.zeros_like(vx), torch.zeros_like(vx)], -1),
        foot_pos=torch.zeros(t_steps, n, 2, 3),
        foot_force=torch.zeros(t_steps, n, 2, 3),
        torque=(0.5 * lim).expand(t_steps, n, 10).clone(),
        motor_vel=w.expand(t_steps, n, 10).clone(),
        action=torch.zeros(t_steps, n, 10),
        phase=z[..., 0],
        speed_cmd=z[..., 0],
        alive=torch.ones(t_steps, n, dtype=torch.bool),
        fell=torch.zeros(n, dtype=torch.bool),
        dt=dt,
    )
    c = window_costs(tr, torch.tensor([2, 3]), 2, torch.tensor([2.5, 5.0]))
    np.testing.assert_allclose(c["mean_speed"], [2.0, 5.0])
    np.testing.assert_allclose(c["speed_error"], [0.5, 0.0])
    work = 2 * (0.5 * 112.5 * 2.0) * dt  # 2 steps of 112.5 W
    # world 0 covers 0.3 m in its window: under COT_MIN_DISTANCE, its cot is undefined
    assert np.isnan(c["cot"][0])
    np.testing.assert_allclose(c["cot"][1], work / (TOTAL_MASS * 9.81 * 0.5), 1e-5)
    np.testing.assert_allclose(c["torque"], 0.5, 1e-6)
    ms = (2.0 / NOLOAD_SPEED_JOINT[0] + 2.0 / NOLOAD_SPEED_JOINT[1]) / 10
    np.testing.assert_allclose(c["motor_speed"], ms, 1e-6)
    # the evaluation's cost of transport over the same steps: undefined under 0.5 m covered
    # (the last step: world 0 covers 0.3 m in it, world 1 0.6 m)
    cot = cost_of_transport(tr, 5).numpy()
    assert np.isnan(cot[0])
    np.testing.assert_allclose(cot[1], work / 2 / (TOTAL_MASS * 9.81 * 0.6), 1e-5)
    cot = cost_of_transport(tr, 4).numpy()  # two steps: 0.6 and 0.9 m
    np.testing.assert_allclose(cot, work / (TOTAL_MASS * 9.81 * np.array([0.6, 0.9])), 1e-5)


def test_a_cost_zero_for_every_survivor_still_ranks_the_rest() -> None:
    """A cost all survivors share at 0 (e.g. no motor speed) normalizes to 0, not 0 / 0: the
    scores stay finite and rank by the other costs."""
    raw = {
        "speed_error": np.array([1.0, 3.0, 2.0]),
        "cot": np.array([0.2, 0.2, 0.2]),
        "torque": np.array([0.5, 0.5, 0.5]),
        "motor_speed": np.zeros(3),
    }
    fell = np.zeros(3, dtype=bool)
    norm = normalize_costs(raw, fell)
    np.testing.assert_array_equal(norm["motor_speed_norm"], 0.0)
    s = scores(norm, fell)
    np.testing.assert_allclose(s, [1 / 3.5, 1 / 4.5, 1 / 4.0])
    np.testing.assert_array_equal(top_ranks(np.ones(3), s, fell, 2), [1, 0, 2])


def test_a_not_finite_score_is_zero_and_a_fallen_undefined_cot_stays_undefined() -> None:
    """A survivor with a NaN cost other than cot scores 0 (never NaN, which would sort as
    neither best nor worst); a fallen combination's NaN cot is not given the survivors' worst
    (its cot_norm stays NaN, as its raw cot)."""
    raw = {
        "speed_error": np.array([0.1, 0.2, 0.1, 0.1]),
        "cot": np.array([0.2, 0.4, 0.3, np.nan]),
        "torque": np.array([0.2, np.nan, 0.2, 0.2]),
        "motor_speed": np.array([0.3, 0.3, 0.3, 0.3]),
    }
    fell = np.array([False, False, False, True])
    norm = normalize_costs(raw, fell)
    assert np.isnan(norm["cot_norm"][3])
    s = scores(norm, fell)
    assert s[1] == 0.0 and s[3] == 0.0 and s[0] > s[2] > 0.0


def test_top_ranks_break_ties_in_grid_order() -> None:
    """Equal scores rank in grid order (a stable sort), also past the small-array sort."""
    n = 200
    speed = np.ones(n)
    score = np.full(n, 0.5)
    score[[7, 150]] = 0.9
    rank = top_ranks(speed, score, np.zeros(n, dtype=bool), 5)
    assert rank[7] == 1 and rank[150] == 2
    np.testing.assert_array_equal(np.flatnonzero(rank > 2), [0, 1, 2])


def test_score_table_keeps_k_per_speed() -> None:
    """The table's rank column marks the k best survivors of each speed (k from the caller)."""
    grid = {"speed": np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0]), "ratio": np.full(6, 0.5),
            "freq": np.full(6, 1.5)}  # fmt: skip
    raw = {
        "speed_error": np.array([0.3, 0.1, 0.2, 0.2, 0.1, 0.3]),
        "cot": np.full(6, 0.2),
        "torque": np.full(6, 0.2),
        "motor_speed": np.full(6, 0.3),
        "mean_speed": np.full(6, 1.0),
        "fell": np.array([0, 0, 0, 0, 1, 0]),
    }
    table = score_table(grid, raw, 2)
    np.testing.assert_array_equal(table["rank"], [0, 1, 2, 1, 0, 2])
    assert table["score"][4] == 0.0 and table["fell"].tolist() == [0, 0, 0, 0, 1, 0]


def test_the_table_schedule_means_each_speed_and_needs_two() -> None:
    """table_schedule: per distinct speed the mean ratio and freq; one speed is refused."""
    fit = table_schedule(np.array([3.0, 1.0, 3.0, 1.0]), np.array([0.6, 0.4, 0.8, 0.5]),
                         np.array([2.0, 1.0, 2.5, 1.5]))  # fmt: skip
    assert fit.speeds == (1.0, 3.0)
    np.testing.assert_allclose(fit.ratio, [0.45, 0.7])
    np.testing.assert_allclose(fit.freq, [1.25, 2.25])
    with pytest.raises(ValueError, match="schedule table: need points at >= 2 speeds"):
        table_schedule(np.array([2.0, 2.0]), np.array([0.4, 0.5]), np.array([1.0, 1.1]))


def _cot_trace(x: list[float]) -> Trace:
    """One world whose pelvis x is `x` (recorded after each step), 10 W of motor power a step."""
    t = len(x)
    xs = torch.tensor(x)[:, None]
    return Trace(
        base_pos=torch.stack([xs, torch.zeros_like(xs), torch.ones_like(xs)], -1),
        base_vel=torch.zeros(t, 1, 3), foot_pos=torch.zeros(t, 1, 2, 3),
        foot_force=torch.zeros(t, 1, 2, 3), torque=torch.full((t, 1, 10), 1.0),
        motor_vel=torch.full((t, 1, 10), 1.0), action=torch.zeros(t, 1, 10),
        phase=torch.zeros(t, 1), speed_cmd=torch.zeros(t, 1),
        alive=torch.ones(t, 1, dtype=torch.bool), fell=torch.zeros(1, dtype=torch.bool), dt=0.025,
    )  # fmt: skip


def test_cost_of_transport_from_the_first_step_and_at_the_minimum_distance() -> None:
    """From step 0 the distance runs from the first record (there is none before it); exactly
    COT_MIN_DISTANCE covered is enough for a defined cot."""
    mg = TOTAL_MASS * 9.81
    tr = _cot_trace([1.0, 1.25, 1.5, 2.0])
    work = 4 * 10.0 * 0.025
    np.testing.assert_allclose(cost_of_transport(tr, 0).numpy(), [work / (mg * 1.0)], 1e-5)
    tr = _cot_trace([0.0, 0.0, 0.25, 0.5])
    assert COT_MIN_DISTANCE == 0.5
    np.testing.assert_allclose(cost_of_transport(tr, 1).numpy(), [3 * 10 * 0.025 / (mg * 0.5)],
                               1e-5)  # fmt: skip


def _read(path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


class _Ref:
    def __init__(self, value) -> None:
        self.value = value


class FakeRay:
    """Just enough of Ray for `--ray-address`: tasks run at once, here, in order."""

    def __init__(self) -> None:
        self.started, self.cpus, self.submitted = False, [], []

    def is_initialized(self) -> bool:
        return self.started

    def init(self, address=None, log_to_driver=True) -> None:
        self.started = True

    def remote(self, num_cpus: int):
        self.cpus.append(num_cpus)
        submitted = self.submitted

        def wrap(fn):
            class Remote:
                @staticmethod
                def remote(*args, **kwargs):
                    submitted.append(kwargs)
                    return _Ref(
                        fn(*(a.value if isinstance(a, _Ref) else a for a in args), **kwargs)
                    )

            return Remote()

        return wrap

    def put(self, obj) -> _Ref:
        return _Ref(obj)

    def wait(self, refs, num_returns=1):
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref: _Ref):
        return ref.value


def test_a_chunk_ramps_over_its_ramp_fraction_and_is_measured_after_its_settle(
    monkeypatch,
) -> None:
    """Each world's command ramps from 0 to its speed over round(settle * ramp_frac) steps,
    the rollout lasts the longest settle + window, and the costs are taken over each world's
    own [settle, settle + window)."""
    from cassie_dash.analysis import search as S

    seen: list[torch.Tensor] = []

    class Recording(FakePolicy):
        def act(self, obs: torch.Tensor) -> torch.Tensor:
            seen.append(obs[:, 39].clone())  # obs[39] = speed command
            return super().act(obs)

    spy: dict = {}
    real = S.window_costs

    def window_spy(tr, settle, window, target):
        spy.update(settle=settle.tolist(), window=window, steps=tr.base_pos.shape[0])
        return real(tr, settle, window, target)

    monkeypatch.setattr(S, "window_costs", window_spy)
    cfg = SearchConfig(ramp_frac=0.25, window=6, threads=1)
    speed, settle = np.array([2.0, 4.0]), np.array([8, 12])
    S.chunk_costs(Recording(), speed, np.array([0.5, 0.6]), np.array([1.5, 1.6]), settle, cfg)
    cmd = torch.stack(seen)
    assert cmd.shape == (12 + 6, 2)
    for w, ramp in ((0, 2), (1, 3)):
        want = [speed[w] * min(1.0, (k + 1) / ramp) for k in range(18)]
        assert torch.allclose(cmd[:, w], torch.tensor(want, dtype=torch.float32)), w
    assert spy == {"settle": [8, 12], "window": 6, "steps": 18}


def test_a_fall_after_a_worlds_window_is_not_its_fall() -> None:
    """A chunk runs to its longest settle + window; a world measured earlier that falls in the
    steps past its own window did not fall in its measurement: its result is the same whatever
    it is batched with."""
    from cassie_dash.analysis import search as S

    class KickLate:  # kicks world 0 over from step 14 on, just past its window [8, 14)
        def __init__(self) -> None:
            self.k = 0

        def reset(self, mask=None) -> None:
            self.k = 0

        def act(self, obs: torch.Tensor) -> torch.Tensor:
            a = torch.zeros(obs.shape[0], 10)
            a[0] = 1.0 if self.k >= 14 else 0.0
            self.k += 1
            return a

    cfg = SearchConfig(window=6, threads=1, physics_dt=0.0025)
    sp, ra, fr = np.array([2.0, 4.0]), np.array([0.5, 0.6]), np.array([1.5, 1.6])
    alone = S.chunk_costs(KickLate(), sp[:1], ra[:1], fr[:1], np.array([8]), cfg)
    both = S.chunk_costs(KickLate(), sp, ra, fr, np.array([8, 20]), cfg)
    assert not alone["fell"][0] and not both["fell"][0]
    for k in ("mean_speed", "speed_error", "torque", "motor_speed"):
        np.testing.assert_allclose(both[k][0], alone[k][0], rtol=1e-6)
    # the kick does fell it within the chunk's 26 steps: measured late, it has fallen
    late = S.chunk_costs(KickLate(), sp[:1], ra[:1], fr[:1], np.array([20]), cfg)
    assert late["fell"][0]


def test_search_on_ray_matches_the_local_search(tmp_path, monkeypatch) -> None:
    """--ray-address runs the same chunks as Ray tasks (one per chunk, `--threads` CPUs each)."""
    argv = ["--quick", "--threads", "1"]
    assert search_main([*argv, "--out", str(tmp_path / "here")], policy=FakePolicy()) == 0
    fake = FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    argv += ["--ray-address", "local", "--out", str(tmp_path / "ray")]
    assert search_main(argv, policy=FakePolicy()) == 0
    assert fake.started and fake.cpus == [1]
    assert _read(tmp_path / "ray" / "grid.csv") == _read(tmp_path / "here" / "grid.csv")


def test_search_quick_cli_writes_the_four_outputs(tmp_path, capsys) -> None:
    out = tmp_path / "search"
    assert search_main(["--quick", "--out", str(out), "--json"], policy=FakePolicy()) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    info = json.loads(last)
    for name in ("grid.csv", "top5.csv", "schedule.json", "schedule.png"):
        assert (out / name).is_file(), name
    grid = _read(out / "grid.csv")
    need = ["speed", "ratio", "freq", *COST_NAMES, *(f"{k}_norm" for k in COST_NAMES)]
    assert set(need + ["score", "fell"]) <= set(grid[0])
    assert len(grid) == 18  # 2 speeds x 3 x 3, nothing clipped at 2 and 4 m/s
    for r in grid:  # the fake kicks at 2.5 Hz: those fall and score 0
        assert (r["fell"] == "1") == (float(r["freq"]) > 2.4)
        assert (float(r["score"]) == 0.0) == (r["fell"] == "1")
    top = _read(out / "top5.csv")
    assert {"speed", "rank", "ratio", "freq", "score"} <= set(top[0])
    assert sorted(r["rank"] for r in top if r["speed"] == "2") == list("12345")
    assert all(r["fell"] == "0" for r in top)
    sched = Polynomial.load(out / "schedule.json")
    assert list(sched.ratio_coef) == pytest.approx(info["ratio_coef"])
    # oracle: a least-squares fit through two speeds' top 5 passes through their means
    for v in (2.0, 4.0):
        rows = [r for r in top if float(r["speed"]) == v]
        r, f = sched(torch.tensor([v]))
        assert float(r) == pytest.approx(np.mean([float(x["ratio"]) for x in rows]), abs=1e-5)
        assert float(f) == pytest.approx(np.mean([float(x["freq"]) for x in rows]), abs=1e-5)
    assert info["paths"]["schedule"] == str(out / "schedule.json")
    table = resolve(str(out / "table.json"))  # per-speed means of the top 5
    for v in (2.0, 4.0):
        rows = [r for r in top if float(r["speed"]) == v]
        r, f = table(torch.tensor([v]))
        assert float(r) == pytest.approx(sum(float(x["ratio"]) for x in rows) / len(rows))
        assert float(f) == pytest.approx(sum(float(x["freq"]) for x in rows) / len(rows))
    # a search of one speed fits nothing, and leaves no earlier schedule to pass for its own
    small = {"speed-min": 2, "speed-max": 2, "ratio-points": 3, "freq-points": 3, "window": 10}
    small |= {"settle-min": 10, "settle-max": 10}
    argv = [*(x for k, v in small.items() for x in (f"--{k}", str(v))), "--out", str(out)]
    assert search_main(argv, policy=FakePolicy()) == 0
    assert "no schedule fitted" in capsys.readouterr().out
    assert (out / "grid.csv").is_file()
    assert not any((out / n).exists() for n in ("schedule.json", "table.json", "schedule.png"))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--speed-max", "6"], "speed 5.5 m/s: outside the policy's trained range [0, 5]"),
        (["--speed-min", "3", "--speed-max", "2"], "empty speed grid"),
        (["--ratio-points", "0"], "ratio_points=0: allowed range [1, 101]"),
        (["--ratio-points", "100000"], "ratio_points=100000"),
        (["--top-k", "100"], "top_k=100: more than the 81 combinations"),
        (["--freq-offset", "inf"], "freq_offset=inf: allowed range (0, 2.5]"),
        (["--speed-min", "nan"], "speed_min=nan: need a finite speed"),
        (["--speed-step", "1e-4"], "speed_step=0.0001: 45001 speeds from 0.5 to 5.0 m/s"),
        (["--policy", "/nonexistent/policy"], "not found"),
        (["--physics-dt", "0"], "physics_dt=0.0 s"),
        (["--physics-dt", "0.0007"], "whole multiple"),
        (["--threads", "0"], "threads=0: allowed range [1, 1024]"),
        (["--max-worlds", "0"], "max_worlds=0: allowed range [1, 100000]"),
        (["--quick", "--settle-speeds", "5", "0.5"], "settle_speeds=(5.0, 0.5): need two"),
    ],
)
def test_search_bad_input_exits_2(tmp_path, capsys, argv, message) -> None:
    pol = None if "--policy" in argv else FakePolicy()
    assert search_main([*argv, "--out", str(tmp_path)], policy=pol) == 2
    assert message in capsys.readouterr().err


def test_search_into_a_file_is_refused_before_the_search(tmp_path, capsys) -> None:
    (tmp_path / "f").write_text("x")
    assert search_main(["--quick", "--out", str(tmp_path / "f")], policy=FakePolicy()) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


def test_ray_address_without_ray_is_a_clear_error(tmp_path, capsys) -> None:
    try:
        import ray  # noqa: F401

        pytest.skip("ray is installed")
    except ImportError:
        pass
    argv = ["--quick", "--out", str(tmp_path), "--ray-address", "local"]
    assert search_main(argv, policy=FakePolicy()) == 2
    assert "needs Ray" in capsys.readouterr().err


@pytest.mark.slow
def test_search_over_local_ray(tmp_path) -> None:
    pytest.importorskip("ray")
    import ray

    class Local:  # defined here so Ray ships it by value
        def reset(self, mask=None) -> None:
            pass

        def act(self, obs: torch.Tensor) -> torch.Tensor:
            return torch.zeros(obs.shape[0], 10)

    ray.init(num_cpus=2, include_dashboard=False)
    try:
        argv = ["--quick", "--out", str(tmp_path), "--max-worlds", "6", "--ray-address", "local"]
        assert search_main(argv, policy=Local()) == 0
    finally:
        ray.shutdown()
    assert len(_read(tmp_path / "grid.csv")) == 18


def test_a_grid_wider_than_the_policys_training_is_said() -> None:
    from cassie_dash.analysis.search import wider_than_trained

    narrow = FakePolicy()
    narrow.meta = {"config": {"env": {"ratio_offset": 0.2, "freq_offset": 0.3}}}
    said = wider_than_trained(narrow, SearchConfig())
    assert said == ["freq_offset: the grid spans +-0.625 Hz, the training +-0.3 Hz"]
    assert wider_than_trained(narrow, SearchConfig(freq_offset=0.3)) == []
    assert wider_than_trained(FakePolicy(), SearchConfig()) == []  # nothing recorded


RESUME_CFG = SearchConfig.quick(max_worlds=5, threads=1)  # 18 combinations in 4 chunks
WHO = {"path": "p.pt", "sha256": "a", "weights": "w1"}  # what a policy file would record


def _interrupted_search(tmp_path, monkeypatch) -> tuple[object, list[int]]:
    """A reference search in tmp/ref, then one in tmp/run stopped during its third chunk (the
    user's Ctrl-C); returns the search module, with `chunk_costs` counting the chunks it runs
    (sizes) and interrupting whenever it reaches the third call of its list."""
    import cassie_dash.analysis.search as S

    S.run_search(FakePolicy(), RESUME_CFG, tmp_path / "ref", progress=False, fitted_on=WHO)
    real, calls = S.chunk_costs, []

    def flaky(*a, **kw):
        calls.append(len(kw["speed"]))
        if len(calls) == 3:
            raise Interrupt
        return real(*a, **kw)

    monkeypatch.setattr(S, "chunk_costs", flaky)
    with pytest.raises(Interrupt):
        S.run_search(FakePolicy(), RESUME_CFG, tmp_path / "run", progress=False, fitted_on=WHO)
    assert len(list((tmp_path / "run" / ".search_chunks").glob("*.npz"))) == 2
    return S, calls


def test_an_interrupted_search_resumes_from_its_finished_chunks(tmp_path, monkeypatch) -> None:
    """Chunks finished before an interruption are kept (keyed by policy and config) and not run
    again; the resumed search's grid equals an uninterrupted one's; the chunk folder goes once
    the outputs are written; another policy's chunks are not taken."""
    S, calls = _interrupted_search(tmp_path, monkeypatch)
    out = tmp_path / "run"
    calls.clear()
    S.run_search(FakePolicy(), RESUME_CFG, out, progress=False, fitted_on=WHO)
    assert calls == [5, 3]  # only the chunks the interruption left
    assert _read(out / "grid.csv") == _read(tmp_path / "ref" / "grid.csv")
    assert not (out / ".search_chunks").exists()
    # another policy's chunk files are ignored (and replaced)
    calls.clear()
    with pytest.raises(Interrupt):
        S.run_search(FakePolicy(), RESUME_CFG, out, progress=False, fitted_on=WHO)
    calls[:] = [0, 0, 0]  # no more interruptions
    S.run_search(FakePolicy(), RESUME_CFG, out, progress=False, fitted_on=WHO | {"weights": "w2"})
    assert len(calls) == 3 + 4  # every chunk again


def test_a_search_resumed_on_ray_runs_only_the_rest(tmp_path, monkeypatch) -> None:
    """The chunks left by an interruption go to Ray; the finished ones come from the folder."""
    S, calls = _interrupted_search(tmp_path, monkeypatch)
    calls[:] = [0, 0, 0]  # no more interruptions
    fake = FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    out = tmp_path / "run"
    S.run_search(FakePolicy(), RESUME_CFG, out, progress=False, ray_address="local", fitted_on=WHO)
    assert fake.cpus == [1] and len(fake.submitted) == 2  # the third and fourth chunks
    assert _read(out / "grid.csv") == _read(tmp_path / "ref" / "grid.csv")


def test_a_search_resumes_only_its_own_studys_chunks(tmp_path, monkeypatch) -> None:
    """The chunk key holds what made the chunks (the config but its threads, the MuJoCo
    version, the cost format): a resume that changed any of them runs every chunk again."""
    import shutil
    from dataclasses import replace

    import mujoco

    S, calls = _interrupted_search(tmp_path, monkeypatch)
    chunks = tmp_path / "run" / ".search_chunks"
    shutil.copytree(chunks, tmp_path / "kept")

    def resume(cfg=RESUME_CFG) -> int:  # chunks run by a resume of the interrupted search
        shutil.rmtree(chunks, ignore_errors=True)
        shutil.copytree(tmp_path / "kept", chunks)
        calls[:] = [0, 0, 0]  # no more interruptions
        S.run_search(FakePolicy(), cfg, tmp_path / "run", progress=False, fitted_on=WHO)
        return len(calls) - 3

    assert resume(replace(RESUME_CFG, threads=2)) == 2  # the same costs with more CPUs
    assert resume(replace(RESUME_CFG, window=RESUME_CFG.window + 1)) == 4  # other costs
    with monkeypatch.context() as m:
        m.setattr(mujoco, "__version__", "0.0.0")  # another simulator
        assert resume() == 4
    with monkeypatch.context() as m:
        m.setattr(S, "CHUNK_FORMAT", S.CHUNK_FORMAT + "-next")  # costs that mean otherwise
        assert resume() == 4


def test_a_chunk_file_is_taken_only_for_its_own_combinations(tmp_path) -> None:
    """A chunk's key also covers its inputs (other combinations are another chunk); an
    unreadable file is run again, not an error; the key's column is not a result's."""
    from cassie_dash.analysis.chunk_cache import KEY_FIELD, ChunkCache

    job = {"speed": np.array([2.0, 2.0]), "ratio": np.array([0.5, 0.6]), "freq": np.ones(2)}
    cache = ChunkCache(tmp_path / "c", "study")
    cache.save(0, job, {"cost": np.array([1.0, 2.0])})
    assert cache.load(0, job)["cost"].tolist() == [1.0, 2.0]
    assert ChunkCache(tmp_path / "c", "other study").load(0, job) is None
    assert cache.load(0, job | {"ratio": np.array([0.5, 0.7])}) is None
    assert cache.load(1, job) is None  # nothing saved there
    path = tmp_path / "c" / "chunk00000.npz"
    whole = path.read_bytes()
    for broken in (b"not an npz", whole[: len(whole) // 2], b""):  # garbage, truncated, empty
        path.write_bytes(broken)
        assert cache.load(0, job) is None
    with pytest.raises(ValueError, match="reserved"):
        cache.save(0, job, {KEY_FIELD: np.zeros(2)})
