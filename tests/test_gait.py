"""Gait clock and schedules."""

from __future__ import annotations

import json

import pytest
import torch

from cassie_dash.gait import clock
from cassie_dash.gait.schedule import HandTuned, Interpolated, Polynomial, past_its_range, resolve


def test_hand_tuned_values() -> None:
    v = torch.tensor([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    ratio, freq = HandTuned()(v)
    exp_r = [0.4, 0.4, 0.4 + 0.4 / 3, 0.4 + 0.8 / 3, 0.8, 0.8]
    exp_f = [1.25, 1.25, 1.5625, 1.875, 1.875, 1.875]
    assert torch.allclose(ratio, torch.tensor(exp_r))
    assert torch.allclose(freq, torch.tensor(exp_f))


def test_swing_height_target_values() -> None:
    from cassie_dash.gait.schedule import swing_height

    v = torch.tensor([0.0, 1.0, 2.0, 2.5, 3.0, 5.0])
    assert torch.allclose(swing_height(v), torch.tensor([0.1, 0.1, 0.2, 0.25, 0.3, 0.3]))


def test_clock_features_are_sin_then_cos() -> None:
    f = clock.clock_features(torch.tensor([0.0, 0.25, 0.5]))
    assert torch.allclose(f, torch.tensor([[0.0, 1.0], [1.0, 0.0], [0.0, -1.0]]), atol=1e-6)


@pytest.mark.parametrize("kappa", [25.0, 100.0, 400.0])
def test_swing_edges_have_the_von_mises_width(kappa: float) -> None:
    """At the swing's start the indicator is 1/2; one angular std (1 / sqrt(kappa) rad) into
    the swing it is the logistic's value there, 1 / (1 + exp(-pi / sqrt(3))) = 0.860."""
    ratio, std = torch.tensor(0.4), 1.0 / kappa**0.5 / (2 * torch.pi)
    at = torch.tensor([0.6, 0.6 + std, 0.6 - std])
    got = clock.swing_indicator(at, ratio, kappa)
    want = 1.0 / (1.0 + torch.exp(torch.tensor(-torch.pi / 3**0.5)))
    assert torch.allclose(got, torch.stack([torch.tensor(0.5), want, 1 - want]), atol=1e-4)


def test_swing_indicator_matches_plain_loop() -> None:
    """Oracle: the batched indicator equals the piecewise definition away from the edges."""
    phi = torch.rand(2000, generator=torch.Generator().manual_seed(0))
    ratio = 0.2 + 0.6 * torch.rand(2000, generator=torch.Generator().manual_seed(1))
    ind = clock.swing_indicator(phi, ratio, kappa=100.0)
    for p, r, i in zip(phi.tolist(), ratio.tolist(), ind.tolist(), strict=True):
        d_edge = min(abs(p - (1 - r)), p, 1 - p)
        if d_edge > 0.08:
            assert abs(i - (1.0 if p >= 1 - r else 0.0)) < 1e-3


@pytest.mark.parametrize("kappa", [4.0, 25.0, 100.0])
@pytest.mark.parametrize("ratio", [0.05, 0.4, 0.95])
def test_indicator_continuous_across_wrap_and_averages_the_ratio(kappa, ratio) -> None:
    r = torch.tensor(ratio, dtype=torch.float64)
    a = clock.swing_indicator(torch.tensor(1.0 - 1e-9, dtype=torch.float64), r, kappa)
    b = clock.swing_indicator(torch.tensor(0.0, dtype=torch.float64), r, kappa)
    assert abs(float(a - b)) < 1e-6
    phi = (torch.arange(20000, dtype=torch.float64) + 0.5) / 20000
    mean = float(clock.swing_indicator(phi, r, kappa).mean())
    assert mean == pytest.approx(ratio, abs=1e-6)


def test_two_flight_phases_when_ratio_above_half() -> None:
    """Both feet swing at once twice per cycle for ratio > 0.5."""
    phi = torch.linspace(0, 1, 1001)[:-1]
    feet = clock.foot_phases(phi)
    sw = clock.swing_indicator(feet, torch.tensor(0.7)) > 0.5
    both = (sw[:, 0] & sw[:, 1]).int()
    rises = int(((both[1:] - both[:-1]) == 1).sum()) + int(both[0] and not both[-1])
    assert rises == 2
    assert abs(float(both.float().mean()) - 2 * (0.7 - 0.5)) < 0.01


def test_the_right_foot_runs_half_a_cycle_behind_the_left() -> None:
    feet = clock.foot_phases(torch.tensor([0.1, 0.7, 0.5]))
    assert torch.allclose(feet, torch.tensor([[0.1, 0.6], [0.7, 0.2], [0.5, 0.0]]), atol=1e-6)


def test_advance_wraps() -> None:
    p = clock.advance(torch.tensor([0.95]), torch.tensor([2.0]), 0.05)
    assert torch.allclose(p, torch.tensor([0.05]), atol=1e-6)


def test_polynomial_roundtrip_and_clip(tmp_path) -> None:
    s = Polynomial(ratio_coef=(0.4, 0.1), freq_coef=(1.0, 0.5, 0.0, 0.01), speed_range=(0.5, 5))
    f = tmp_path / "s.json"
    s.save(f)
    s2 = resolve(str(f))
    v = torch.tensor([0.0, 2.0, 9.0])
    r, fr = s2(v)
    assert torch.allclose(r, torch.tensor([0.45, 0.6, 0.9]))
    assert fr.max() <= 3.0
    assert s2.speed_range == (0.5, 5.0)


def test_bad_schedule_files(tmp_path) -> None:
    f = tmp_path / "bad.json"
    f.write_text(json.dumps({"ratio": [1]}))
    with pytest.raises(ValueError, match="needs fields"):
        Polynomial.load(f)
    f.write_text(json.dumps({"ratio_coef": [1], "freq_coef": [1], "speed_range": [3, 1]}))
    with pytest.raises(ValueError, match="speed_range"):
        Polynomial.load(f)
    with pytest.raises(ValueError, match="not 'hand', 'optimized', 'table' or an existing JSON"):
        resolve(str(tmp_path / "missing.json"))


def test_interpolated_matches_plain_loop(tmp_path) -> None:
    """Oracle: the batched table equals a per-speed linear interpolation, clamped at the ends."""
    s = Interpolated(
        speeds=(0.5, 2.0, 3.0, 5.0), ratio=(0.3, 0.4, 0.6, 0.99), freq=(1.5, 1.2, 2.0, 2.0)
    )
    f = tmp_path / "t.json"
    s.save(f)
    s2 = resolve(str(f))
    v = torch.linspace(0.0, 6.0, 61)
    r, fr = s2(v)
    for vi, ri, fi in zip(v.tolist(), r.tolist(), fr.tolist(), strict=True):
        x = min(max(vi, 0.5), 5.0)
        k = next(j for j in range(3) if x <= s.speeds[j + 1])
        w = (x - s.speeds[k]) / (s.speeds[k + 1] - s.speeds[k])
        exp_r = min(s.ratio[k] + w * (s.ratio[k + 1] - s.ratio[k]), 0.95)  # clipped to valid
        exp_f = s.freq[k] + w * (s.freq[k + 1] - s.freq[k])
        assert ri == pytest.approx(exp_r, abs=1e-6) and fi == pytest.approx(exp_f, abs=1e-6)


def test_bad_interpolated_tables(tmp_path) -> None:
    with pytest.raises(ValueError, match="ascending"):
        Interpolated(speeds=(1.0, 1.0), ratio=(0.3, 0.4), freq=(1.0, 1.0))
    with pytest.raises(ValueError, match="knots"):
        Interpolated(speeds=(1.0, 2.0), ratio=(0.3,), freq=(1.0, 1.0))
    f = tmp_path / "t.json"
    f.write_text(json.dumps({"speeds": [1, 2], "ratio": [0.3, 0.4]}))
    with pytest.raises(ValueError, match="needs exactly"):
        resolve(str(f))


def test_shipped_schedules_resolve() -> None:
    for name in ("hand", "optimized", "table"):
        r, f = resolve(name)(torch.tensor([0.0, 2.5, 5.0]))
        assert ((r >= 0.05) & (r <= 0.95)).all() and ((f >= 0.5) & (f <= 3.0)).all()


def test_a_schedule_records_the_policy_it_was_searched_on(tmp_path, capsys) -> None:
    """A search's schedules record the policy file they were fitted on; running another policy
    on them is flagged (the optimum of one policy's gaits is not another's)."""
    from cassie_dash.gait.schedule import fitted_on, schedule_path
    from cassie_dash.learn.interface import policy_sha256, warn_other_policy

    mine, other = tmp_path / "mine.pt", tmp_path / "other.pt"
    mine.write_bytes(b"weights a")
    other.write_bytes(b"weights b")
    record = {"path": str(mine), "sha256": policy_sha256(mine)}
    for sched, name in (
        (Polynomial((0.4,), (1.25,), (0.0, 5.0)), "fit.json"),
        (Interpolated((0.0, 5.0), (0.4, 0.8), (1.25, 1.9)), "table.json"),
    ):
        sched.save(tmp_path / name, policy=record)
        assert resolve(str(tmp_path / name)) == sched  # the record is not part of the gait
        assert fitted_on(str(tmp_path / name)) == record
        warn_other_policy(str(tmp_path / name), mine)
        assert capsys.readouterr().err == ""
        warn_other_policy(str(tmp_path / name), other)
        err = capsys.readouterr().err
        assert "was measured on another policy" in err and str(other) in err
    assert fitted_on("hand") is None and schedule_path("hand") is None
    odd = json.loads((tmp_path / "fit.json").read_text()) | {"policy": "policies/run"}
    (tmp_path / "odd.json").write_text(json.dumps(odd))  # a hand-edited record: ignored
    assert fitted_on(str(tmp_path / "odd.json")) is None
    # the shipped ones were searched on the shipped running policy
    assert fitted_on("optimized")["sha256"] == policy_sha256(
        schedule_path("optimized").parent / "run"
    )


def test_a_speed_past_a_fitted_schedule_is_named(tmp_path, capsys) -> None:
    """A fit or table ends at the fastest speed its search kept a gait at; a command past it
    runs that speed's gait, and eval / dash say so (below it is the ramp's: not named)."""
    fit = Polynomial((0.3, 0.1), (1.0, 0.3), (0.5, 4.5))
    table = Interpolated((1.0, 4.0), (0.4, 0.6), (1.5, 2.5))
    assert past_its_range(fit, [0.0, 2.0, 4.5]) is None and past_its_range(HandTuned(), [9]) is None
    assert "speed 5 m/s is past the optimized schedule's top speed 4.5 m/s" in str(
        past_its_range(fit, [5.0, 3.0, 5.0])
    )
    assert "4.5, 5 m/s is past the table schedule's top speed 4 m/s" in str(
        past_its_range(table, [4.5, 5.0])
    )
    from cassie_dash.cli import main

    fit.save(tmp_path / "fit.json")
    argv = ["dash", "--schedule", str(tmp_path / "fit.json"), "--study-speed", "4", "5"]
    assert main([*argv, "--trials", "10000"]) == 2  # refused after the schedule's check
    assert "warning: speed 5 m/s is past the optimized schedule's top" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("fields", "msg"),
    [
        ({"ratio_coef": [float("nan")], "freq_coef": [1.0], "speed_range": [0, 5]}, "ratio_coef"),
        ({"ratio_coef": [0.4], "freq_coef": [1.0], "speed_range": [0, float("inf")]}, "inf"),
        ({"ratio_coef": 0.4, "freq_coef": [1.0], "speed_range": [0, 5]}, "ratio_coef=0.4"),
        ({"ratio_coef": [None], "freq_coef": [1.0], "speed_range": [0, 5]}, "ratio_coef"),
        ({"ratio_coef": [0.4], "freq_coef": [1.0], "speed_range": [0]}, r"speed_range=\[0\]"),
        ({"ratio_coef": [0.4], "freq_coef": [1.0], "speed_range": [0, 5, 9]}, "speed_range"),
        ({"speeds": [0, float("nan"), 2], "ratio": [0.4] * 3, "freq": [1.0] * 3}, "speeds"),
        ({"speeds": [0, 1, 2], "ratio": [0.4, float("nan"), 0.5], "freq": [1.0] * 3}, "ratio"),
        ({"speeds": 1, "ratio": [0.4], "freq": [1.0]}, "speeds=1"),
        ({"speeds": [1, 2], "ratio": [0.3, 0.4], "freq": [1, 1], "rate": 1}, r"unknown \['rate'\]"),
    ],
)
def test_a_malformed_schedule_file_is_refused_by_name(tmp_path, capsys, fields, msg) -> None:
    """A NaN or infinite value, or a field of the wrong shape, is a ValueError naming the file
    and the field (not a NaN gait, nor a TypeError / IndexError traceback from the CLI)."""
    from cassie_dash.cli import main

    f = tmp_path / "bad.json"
    f.write_text(json.dumps(fields))
    with pytest.raises(ValueError, match=msg) as e:
        resolve(str(f))
    assert str(f) in str(e.value)
    argv = ["dash", "--schedule", str(f), "--study-speed", "4", "5", "--trials", "10000"]
    assert main(argv) == 2
    assert f"error: schedule file {f}" in capsys.readouterr().err
