"""Running mechanics: gait events, per-stride metrics on synthetic forces, saturation, CLI."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from cassie_dash.analysis.events import (
    METRICS,
    WEIGHT,
    EventConfig,
    contacts,
    debounce,
    hysteresis,
    near_median,
    saturation,
    step_aerial,
    torque_available,
    world_metrics,
)
from cassie_dash.analysis.mechanics import aggregate
from cassie_dash.commands.analysis import mechanics_main, search_main
from cassie_dash.model.constants import JOINT_TORQUE_LIMIT, MOTOR_NAMES, NOLOAD_SPEED_JOINT

from .helpers import Interrupt

DT = 0.005
STRIDE, CONTACT, OFFSET, LENGTH = 100, 30, 50, 2.0  # samples, samples, samples, m
EXACT = {
    "stride_length": LENGTH,
    "stride_frequency": 1.0 / (STRIDE * DT),  # 2 Hz
    "swing_time": (STRIDE - CONTACT) * DT,  # 0.35 s
    "contact_time": CONTACT * DT,  # 0.15 s
    "aerial_time": (OFFSET - CONTACT) * DT,  # 0.1 s per step
    "aerial_x2": 2 * (OFFSET - CONTACT) * DT,
    "grf_eff": 1.5,
    "effective_impulse": 1.5 * CONTACT * DT,
}


def synthetic_gait(t_steps: int = 1000, force: float = 2.5 * WEIGHT):
    """(T, 2) vertical forces and foot x of a periodic run: left touches down at 10, 110, ...,
    right at 60, 160, ...; each foot moves LENGTH per stride (x held between touchdowns)."""
    fz = np.zeros((t_steps, 2))
    x = np.zeros((t_steps, 2))
    for foot, first in ((0, 10), (1, 10 + OFFSET)):
        for j, td in enumerate(range(first, t_steps, STRIDE)):
            fz[td : td + CONTACT, foot] = force
            x[td:, foot] = j * LENGTH + 0.3 * foot
    return fz, x


def metrics_of(fz: np.ndarray, x: np.ndarray, start: int = 0, cfg: EventConfig | None = None):
    cfg = cfg or EventConfig()
    c = contacts(fz, DT, cfg)
    return world_metrics(c, fz, x, start, DT, cfg.stride_tolerance)


def assert_exact(m: dict, expected: dict = EXACT) -> None:
    for k, v in expected.items():
        assert m[k] == pytest.approx(v, rel=1e-9), k


def test_hysteresis_switches_on_above_hi_and_off_below_lo() -> None:
    f = np.array([0, 40, 60, 40, 30, 20, 40, 60, 24, 26])
    got = hysteresis(f, on=50, off=25)
    np.testing.assert_array_equal(got, [0, 0, 1, 1, 1, 0, 0, 1, 0, 0])


def test_debounce_fills_short_gaps_and_drops_short_contacts() -> None:
    c = np.array([0, 1, 1, 1, 0, 1, 1, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 1, 1], dtype=bool)
    got = debounce(c, min_contact=2, min_gap=2)
    want = np.array([0, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1], dtype=bool)
    np.testing.assert_array_equal(got, want)


def test_synthetic_gait_gives_exact_metrics() -> None:
    fz, x = synthetic_gait()
    m = metrics_of(fz, x)
    assert_exact(m)
    assert m["n_strides"] == 9 + 9  # 10 touchdowns per foot -> 9 complete strides each
    # a settle excludes the early strides without changing the (periodic) numbers
    late = metrics_of(fz, x, start=300)
    assert_exact(late)
    assert late["n_strides"] == 6 + 6


def test_missed_contact_is_dropped_not_averaged_in() -> None:
    fz, x = synthetic_gait()
    fz[360 : 360 + CONTACT, 1] = 0.0  # the right foot's 4th contact is not seen
    m = metrics_of(fz, x)
    assert_exact(m)
    assert m["n_strides"] == 18 - 2  # its two strides merge into one double stride, dropped


def test_double_contact_and_scuff_are_debounced() -> None:
    fz, x = synthetic_gait()
    fz[420:422, 0] = 0.0  # a 10 ms bounce inside the left contact at 410
    fz[475:477, 0] = 200.0  # a 10 ms scuff in the left swing
    m = metrics_of(fz, x)
    expected = dict(EXACT)
    # that one contact's mean force is 2.5 W x 28/30; the other 17 strides keep 1.5
    grf_k = 2.5 * (CONTACT - 2) / CONTACT - 1.0
    expected["grf_eff"] = (17 * 1.5 + grf_k) / 18
    expected["effective_impulse"] = expected["grf_eff"] * CONTACT * DT
    assert m["n_strides"] == 18
    assert_exact(m, expected)


def test_walking_gait_has_zero_aerial_time() -> None:
    fz, x = synthetic_gait()
    fz = np.maximum(fz, np.roll(fz, 25, axis=0))  # contacts of 55 samples overlap (double support)
    m = metrics_of(fz, x)
    assert m["aerial_time"] == 0.0
    assert m["contact_time"] == pytest.approx(55 * DT)


def test_saturation_fraction_and_top_motor() -> None:
    lim = np.asarray(JOINT_TORQUE_LIMIT)
    tau = np.zeros((4, 2, 10))
    tau[:2, :, 0] = 0.99 * lim[0]  # left hip roll saturated half the time
    tau[:, :, 3] = -0.97 * lim[3]  # below the 0.98 threshold
    tau[:, :, 5] = -lim[5]  # right hip roll always (negative side)
    sat = saturation(tau, np.ones((4, 2), dtype=bool), 0.98)
    np.testing.assert_allclose(sat[:, 0], 0.5)
    np.testing.assert_allclose(sat[:, 3], 0.0)
    np.testing.assert_allclose(sat[:, 5], 1.0)
    per = {k: np.array([1.0, 5.0]) for k in (*METRICS, "mean_speed")}  # the fallen: 5
    per |= {"n_strides": np.array([4, 0]), "fell": np.array([False, True]), "saturation": sat}
    agg = aggregate(np.array([3.0, 3.0]), per, np.array([3.0]))
    assert agg["top_saturating"][0] == MOTOR_NAMES[5] == "right-hip-roll"
    assert agg["n_worlds"][0] == 2 and agg["n_fallen"][0] == 1
    assert agg["grf_eff"][0] == 1.0  # the fallen world is left out
    per["saturation"] = np.zeros_like(sat)
    agg = aggregate(np.array([3.0, 3.0]), per, np.array([3.0]))
    assert agg["top_saturating"][0] == "" and agg["top_saturation"][0] == 0.0


def test_speed_dependent_saturation_motoring_only() -> None:
    lim, w0 = np.asarray(JOINT_TORQUE_LIMIT), NOLOAD_SPEED_JOINT
    w = np.zeros((3, 1, 10))
    w[:, 0, 3] = 0.75 * w0[3]  # knee at 3/4 of its no-load speed: motoring limit = lim / 2
    tau = np.zeros((3, 1, 10))
    tau[0, 0, 3] = 0.5 * lim[3]  # motoring at the reduced limit
    tau[1, 0, 3] = -0.5 * lim[3]  # braking: the full limit is available
    tau[2, 0, 3] = 0.4 * lim[3]  # motoring below the limit
    avail = torque_available(tau, w)
    np.testing.assert_allclose(avail[:, 0, 3], [0.5 * lim[3], lim[3], 0.5 * lim[3]])
    alive = np.ones((3, 1), dtype=bool)
    np.testing.assert_allclose(saturation(tau, alive, 0.98, w)[0, 3], 1 / 3)
    np.testing.assert_allclose(saturation(tau, alive, 0.98)[0, 3], 0.0)  # static: never


def test_hysteresis_thresholds_are_strict_on_and_inclusive_off() -> None:
    """Contact starts strictly above `on` (a trace starting between the two is not in
    contact) and holds down to exactly `off`."""
    f = np.array([40, 50, 60, 25, 24, 50, 51])
    np.testing.assert_array_equal(hysteresis(f, on=50, off=25), [0, 0, 1, 1, 0, 0, 1])


def test_debounce_keeps_gaps_and_contacts_of_exactly_the_minimum() -> None:
    """Gaps shorter than min_gap are filled, not one of min_gap; contacts shorter than
    min_contact are dropped, not one of min_contact."""
    c = np.array([0, 1, 1, 1, 0, 0, 1, 1, 1, 0, 0, 0, 1, 1, 0, 0, 0], dtype=bool)
    want = c.copy()
    want[12:14] = False
    np.testing.assert_array_equal(debounce(c, min_contact=3, min_gap=2), want)


def test_contacts_fill_gaps_under_min_gap_s_and_keep_contacts_over_min_contact_s() -> None:
    """At 5 ms samples the defaults are 8 samples of gap (40 ms) and 6 of contact (30 ms): a
    7-sample gap is filled and a 7-sample contact kept."""
    cfg = EventConfig()
    fz = np.zeros(80)
    fz[10:30] = fz[37:50] = 300.0  # a 7-sample gap inside a contact
    fz[70:77] = 300.0  # a 7-sample contact
    want = np.zeros(80, dtype=bool)
    want[10:50] = want[70:77] = True
    np.testing.assert_array_equal(contacts(fz, DT, cfg), want)


def test_near_median_is_about_the_median_inclusive() -> None:
    """Durations within tol x median of the median (inclusive); the mean is not the centre."""
    np.testing.assert_array_equal(near_median(np.array([10.0, 10.0, 14.0, 6.0]), 0.4), True)
    got = near_median(np.array([10.0, 10.0, 10.0, 40.0, 40.0]), 0.4)
    np.testing.assert_array_equal(got, [True, True, True, False, False])


def test_a_touchdown_at_the_measurement_start_is_counted() -> None:
    """Strides and steps from a touchdown exactly at `start` are measured (start 310 is a
    left touchdown: 6 strides per foot; 7 left and 7 right touchdowns make 13 steps)."""
    fz, x = synthetic_gait()
    assert metrics_of(fz, x, start=310)["n_strides"] == 12
    c = contacts(fz, DT, EventConfig())
    assert len(step_aerial(c, 310, DT, 0.4)) == 13


def test_a_step_needs_a_touchdown_of_each_foot_after_the_first_sample() -> None:
    """A contact under way at the first sample is no touchdown, and two touchdowns of one foot
    are no step."""
    c = np.zeros((50, 2), dtype=bool)
    c[0:3, 0] = c[20:23, 0] = True
    c[10:13, 1] = c[30:33, 1] = True
    np.testing.assert_allclose(step_aerial(c, 0, DT, 0.4), [7 * DT, 7 * DT])
    c = np.zeros((50, 2), dtype=bool)
    c[10:13, 0] = c[20:23, 0] = c[40:43, 0] = True  # the left foot touches down twice ...
    c[30:33, 1] = True  # ... before the right one
    np.testing.assert_allclose(step_aerial(c, 0, DT, 0.4), [7 * DT, 7 * DT])


def test_uneven_strides_by_hand() -> None:
    """Unequal strides, contacts and forces, feet covering different lengths: the means are
    over strides (frequency = 1 / mean stride time, impulse = mean of GRF_eff x contact time),
    each foot's length from its own x."""
    t_steps = 300
    fz, x = np.zeros((t_steps, 2)), np.zeros((t_steps, 2))
    fz[10:40, 0] = fz[200:230, 0] = 2.5 * WEIGHT  # left: strides of 100 and 90 samples
    fz[110:130, 0] = 3.5 * WEIGHT  # its second contact: 20 samples, GRF_eff 2.5
    fz[60:90, 1] = fz[160:190, 1] = fz[260:290, 1] = 2.5 * WEIGHT  # right: 2 x 100 samples
    x[110:, 0], x[200:, 0] = 1.0, 2.0  # left: 1 m a stride
    x[160:, 1], x[260:, 1] = 2.0, 4.0  # right: 2 m a stride
    m = world_metrics(fz > 0, fz, x, 0, DT, 0.4)
    assert m["n_strides"] == 4
    expected = {
        "stride_length": 1.5,
        "stride_frequency": 1.0 / ((0.5 + 0.45 + 0.5 + 0.5) / 4),
        "contact_time": (0.15 + 0.1 + 0.15 + 0.15) / 4,
        "swing_time": 0.35,
        "grf_eff": (1.5 + 2.5 + 1.5 + 1.5) / 4,
        "effective_impulse": (1.5 * 0.15 + 2.5 * 0.1 + 1.5 * 0.15 + 1.5 * 0.15) / 4,
        # steps 10-60, 60-110, 110-160, 160-200, 200-260: 20, 20, 30, 10, 30 samples aloft
        "aerial_time": 110 * DT / 5,
        "aerial_x2": 2 * 110 * DT / 5,
    }
    assert_exact(m, expected)


def test_torque_available_edges() -> None:
    """Motoring at low speed is capped at the limit, beyond the no-load speed it is 0, and the
    sign of the speed does not matter, only whether torque and speed share it; zero torque is
    not motoring (the full limit)."""
    lim, w0 = np.asarray(JOINT_TORQUE_LIMIT), NOLOAD_SPEED_JOINT
    w = np.array([0.1, 1.2, -0.75, 0.75])[:, None] * w0  # (4, 10)
    tau = np.array([1.0, 1.0, -1.0, 0.0])[:, None] * lim
    np.testing.assert_allclose(
        torque_available(tau, w), np.array([1.0, 0.0, 0.5, 1.0])[:, None] * lim
    )


def test_saturation_at_exactly_the_limit_over_alive_samples_only() -> None:
    """A torque at exactly frac x limit counts; fallen samples count for nothing, a world
    fallen at every sample is 0 (not 0 / 0); free spinning at the no-load speed is not
    saturating."""
    lim = np.asarray(JOINT_TORQUE_LIMIT)
    tau = np.zeros((4, 3, 10))
    tau[:, :, 2] = lim[2]  # at the limit
    tau[2:, 0, 4] = lim[4]  # world 0: saturated only after its fall
    tau[0, 0, 4] = -lim[4]
    alive = np.ones((4, 3), dtype=bool)
    alive[2:, 0] = False
    alive[:, 2] = False
    sat = saturation(tau, alive, 1.0)
    np.testing.assert_allclose(sat[:, 2], [1.0, 1.0, 0.0])
    np.testing.assert_allclose(sat[:, 4], [0.5, 0.0, 0.0])
    w = np.zeros((4, 3, 10))
    w[..., 7] = NOLOAD_SPEED_JOINT[7]
    np.testing.assert_allclose(saturation(tau, alive, 0.98, w)[:, 7], 0.0)


def test_event_thresholds_may_coincide() -> None:
    """force_off may equal force_on (no hysteresis); above it is refused."""
    assert EventConfig(force_on=40.0, force_off=40.0).force_off == 40.0
    with pytest.raises(ValueError, match="force_off=41"):
        EventConfig(force_on=40.0, force_off=41.0)


class FakePolicy:
    def reset(self, mask=None) -> None:
        pass

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.zeros(obs.shape[0], 10)


def test_mechanics_quick_cli_writes_figure_and_csv(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # no search results lying around
    assert search_main(["--quick", "--out", "s"], policy=FakePolicy()) == 0
    argv = ["--quick", "--out", "m", "--schedule", "s/schedule.json", "--top5", "s/top5.csv"]
    assert mechanics_main([*argv, "--json"], policy=FakePolicy()) == 0
    info = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (tmp_path / "m" / "mechanics.png").stat().st_size > 10_000
    with open(tmp_path / "m" / "mechanics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {"schedule", "speed", *METRICS, "top_saturating"} <= set(rows[0])
    assert {r["schedule"] for r in rows} == {"hand", "optimized", "fitted", "human"}
    opt = [r for r in rows if r["schedule"] == "optimized"]
    assert [r["n_worlds"] for r in opt] == ["5", "5"]  # the top 5 at 2 and 4 m/s
    assert len(info["rows"]) == 6
    # with nothing found the study still runs: hand-tuned and human only
    assert mechanics_main(["--quick", "--out", "m2"], policy=FakePolicy()) == 0
    assert "no search results found" in capsys.readouterr().out


def test_mechanics_bad_schedule_exits_2(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # no runs/search results of this checkout's own searches
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"ratio": [0.5], "freq": [1.5]}))
    assert mechanics_main(["--quick", "--schedule", str(bad)], policy=FakePolicy()) == 2
    assert "needs fields" in capsys.readouterr().err
    argv = ["--quick", "--speed-max", "5.5", "--speed-step", "0.5", "--out", str(tmp_path)]
    assert mechanics_main([*argv, "--schedule", str(tmp_path / "none.json")]) == 2
    assert "file not found" in capsys.readouterr().err
    assert mechanics_main(["--speed-max", "5.5", "--out", str(tmp_path)], policy=FakePolicy()) == 2
    assert "outside the policy's trained range [0, 5]" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # tyro reports the config's own check, exit 2
        mechanics_main(["--quick", "--force-off", "60"], policy=FakePolicy())
    assert exc.value.code == 2
    assert "force_off=60" in capsys.readouterr().err
    for flags, message in (
        (["--saturation", "nan"], "saturation=nan"),
        (["--ramp", "300"], "ramp=300: allowed range"),
        (["--max-worlds", "0"], "max_worlds=0"),
        (["--threads", "0"], "threads=0: allowed range [1, 1024]"),
    ):
        with pytest.raises(SystemExit) as exc:
            mechanics_main(flags, policy=FakePolicy())
        assert exc.value.code == 2 and message in capsys.readouterr().err
    for body, message in (  # a top5.csv whose gait columns are not numbers: named, not a traceback
        ("speed,ratio,freq\nx,0.5,1.5\n", "column 'speed' must be numbers, got 'x'"),
        ("speed,ratio,freq\n2,0.5,fast\n", "column 'freq' must be numbers, got 'fast'"),
        ("speed,ratio,freq\n2,0.5\n", "column 'freq' must be numbers, got None"),
    ):
        (tmp_path / "top5.csv").write_text(body)
        argv = ["--quick", "--top5", str(tmp_path / "top5.csv"), "--out", str(tmp_path / "m")]
        assert mechanics_main(argv, policy=FakePolicy()) == 2
        assert message in capsys.readouterr().err
    (tmp_path / "f").write_text("x")
    assert mechanics_main(["--quick", "--out", str(tmp_path / "f")], policy=FakePolicy()) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


def test_a_top5_table_keeps_other_columns_and_names_a_bad_cell(tmp_path) -> None:
    """Columns the study does not need may be text (kept as text); a needed column names its
    first bad cell, wherever it is; a missing one is named."""
    from cassie_dash.analysis.figures import read_table

    need, path = ("speed", "ratio", "freq"), tmp_path / "top5.csv"
    path.write_text("speed,ratio,freq,note\n2,0.5,1.5,best\n3,0.5,1.6,\n")
    t = read_table(path, need)
    assert t["freq"].tolist() == [1.5, 1.6] and t["note"].tolist() == ["best", ""]
    path.write_text("speed,ratio,freq\n2,0.5,1.5\n3,0.5,fast\n")
    with pytest.raises(ValueError, match="column 'freq' must be numbers, got 'fast'"):
        read_table(path, need)
    path.write_text("speed,ratio\n2,0.5\n")
    with pytest.raises(ValueError, match=r"missing \['freq'\]"):
        read_table(path, need)


def test_the_policy_acts_at_40_hz_while_forces_are_recorded_hold_times_faster() -> None:
    from cassie_dash.analysis.mechanics import HoldPolicy

    class Counting:
        def __init__(self) -> None:
            self.calls = 0

        def reset(self, mask=None) -> None:
            pass

        def act(self, obs: torch.Tensor) -> torch.Tensor:
            self.calls += 1
            return torch.full((obs.shape[0], 10), float(self.calls))

    inner = Counting()
    held = HoldPolicy(inner, hold=5)
    actions = [float(held.act(torch.zeros(2, 40))[0, 0]) for _ in range(12)]
    assert inner.calls == 3 and actions == [1.0] * 5 + [2.0] * 5 + [3.0] * 2
    held.reset()
    assert float(held.act(torch.zeros(2, 40))[0, 0]) == 4.0  # a reset acts afresh


def test_a_chunk_ramps_and_is_measured_in_records_of_the_held_policy(monkeypatch) -> None:
    """chunk_mechanics with hold h = 2: (settle + window) * h records, the command ramps over
    ramp * h records, the metrics start after settle * h records (not settle)."""
    from cassie_dash.analysis import mechanics as M

    seen: dict = {}
    real_rollout, real_metrics = M.rollout, M.trace_metrics

    def rollout_spy(policy, env, speed, ratio, freq, steps, speed_fn=None, **kw):
        seen["steps"] = steps
        seen["cmd"] = [float(speed_fn(t)[0]) for t in range(steps)]
        return real_rollout(policy, env, speed, ratio, freq, steps, speed_fn=speed_fn, **kw)

    def metrics_spy(tr, start, cfg):
        seen["start"] = start
        return real_metrics(tr, start, cfg)

    monkeypatch.setattr(M, "rollout", rollout_spy)
    monkeypatch.setattr(M, "trace_metrics", metrics_spy)
    cfg = M.MechanicsConfig.quick(hold=2, settle=4, ramp=3, window=6, threads=1)
    one = np.array([2.0])
    M.chunk_mechanics(FakePolicy(), one, np.array([0.5]), np.array([1.5]), cfg)
    assert seen["steps"] == (4 + 6) * 2 and seen["start"] == 4 * 2
    assert seen["cmd"][:6] == pytest.approx([2.0 * (t + 1) / 6 for t in range(6)])
    assert seen["cmd"][6:] == pytest.approx([2.0] * (20 - 6))


def test_strides_are_counted_from_the_measurement_start(monkeypatch) -> None:
    """trace_metrics passes the window's first record to the stride metrics."""
    from cassie_dash.analysis import mechanics as M
    from cassie_dash.analysis.rollout import Trace

    fz, x = synthetic_gait(400)
    t, n = fz.shape[0], 1
    zeros = torch.zeros(t, n)
    foot_pos = torch.zeros(t, n, 2, 3)
    foot_pos[:, 0, :, 0] = torch.from_numpy(x).float()
    force = torch.zeros(t, n, 2, 3)
    force[:, 0, :, 2] = torch.from_numpy(fz).float()
    tr = Trace(
        base_pos=torch.zeros(t, n, 3), base_vel=torch.zeros(t, n, 3), foot_pos=foot_pos,
        foot_force=force, torque=torch.zeros(t, n, 10), motor_vel=torch.zeros(t, n, 10),
        action=torch.zeros(t, n, 10), phase=zeros, speed_cmd=zeros,
        alive=torch.ones(t, n, dtype=torch.bool), fell=torch.zeros(n, dtype=torch.bool), dt=DT,
    )  # fmt: skip
    cfg = M.MechanicsConfig.quick()
    late = M.trace_metrics(tr, 200, cfg)
    assert late["n_strides"][0] == metrics_of(fz, x, start=200)["n_strides"]
    assert late["n_strides"][0] < M.trace_metrics(tr, 0, cfg)["n_strides"][0]


def test_an_interrupted_mechanics_study_resumes_from_its_saved_chunks(tmp_path, monkeypatch):
    """Chunks of 2 worlds; interrupted in the second chunk, a rerun keyed by the same policy id
    simulates only the chunks not saved and writes the table an uninterrupted study writes;
    another id is another study. The chunk folder goes once the outputs are written."""
    from cassie_dash.analysis import mechanics as M

    real, calls = M.chunk_mechanics, []

    def counted(policy, speed, ratio, freq, cfg, on_step=None, stop_at=None):
        if len(calls) == stop_at:
            raise Interrupt
        calls.append(speed.tolist())
        return real(policy, speed, ratio, freq, cfg, on_step)

    cfg = M.MechanicsConfig.quick(max_worlds=2, speed_step=1.0, threads=1)  # 3 worlds: 2 chunks
    whole = M.run_mechanics(FakePolicy(), cfg, tmp_path / "a", progress=False)["table"]
    monkeypatch.setattr(M, "chunk_mechanics", lambda *a, **k: counted(*a, **k, stop_at=1))
    with pytest.raises(Interrupt):
        M.run_mechanics(FakePolicy(), cfg, tmp_path / "b", progress=False, policy_id="p")
    assert calls == [[2.0, 3.0]] and len(list((tmp_path / "b").glob(".mechanics_chunks/*")))
    calls.clear()
    monkeypatch.setattr(M, "chunk_mechanics", counted)
    res = M.run_mechanics(FakePolicy(), cfg, tmp_path / "b", progress=False, policy_id="p")
    assert calls == [[4.0]] and not (tmp_path / "b" / ".mechanics_chunks").exists()
    assert (tmp_path / "b" / "mechanics.csv").read_text() == (
        tmp_path / "a" / "mechanics.csv"
    ).read_text()
    assert res["table"]["speed"] == whole["speed"]
    monkeypatch.setattr(M, "chunk_mechanics", lambda *a, **k: counted(*a, **k, stop_at=2))
    with pytest.raises(Interrupt):
        M.run_mechanics(FakePolicy(), cfg, tmp_path / "c", progress=False, policy_id="p")
    calls.clear()
    monkeypatch.setattr(M, "chunk_mechanics", counted)
    M.run_mechanics(FakePolicy(), cfg, tmp_path / "c", progress=False, policy_id="q")
    assert calls == [[2.0, 3.0], [4.0]]
