"""`analysis.factors` and `cassie-dash eval factors`: the variants, their pairing (the same
robots but for the varied factor), the paired fall comparison against a plain loop, the
command end to end on a tiny run and its refusals."""

from __future__ import annotations

import json
import math
from dataclasses import fields, replace
from types import SimpleNamespace

import pytest
import torch

from cassie_dash.analysis import factors as F
from cassie_dash.analysis.stats import mcnemar_p, wilson
from cassie_dash.cli import main
from cassie_dash.sim.randomize import RandomizationConfig, sample_params

from .helpers import Interrupt

SHIPPED = "policies/run"
PARAMS = {  # factor -> the sample_params entries it moves
    "friction": ("friction_scale",),
    "mass": ("mass_scale",),
    "load": ("mass_scale",),
    "com": ("com_offset",),
    "damping": ("damping_scale",),
    "spring": ("spring_scale",),
    "pd": ("kp_scale", "kd_scale"),
    "efficiency": ("torque_efficiency",),
    "contact": ("contact_stiffness_scale",),
    "delay": ("delay_s",),
}
BASE = RandomizationConfig(load=(1.1, 1.25), load_prob=0.5, delay=(0.0, 0.01))


def test_variants_are_the_references_and_one_pair_per_drawn_factor() -> None:
    vs = F.variants(RandomizationConfig())
    labels = [v.label for v in vs]
    drawn = [f for f in F.FACTORS if f not in ("load", "delay")]  # nominal by default
    assert labels == ["all", "noise only"] + [
        f"{m} {f}" for f in drawn for m in ("only", "without")
    ]
    by = {v.label: v for v in vs}
    assert by["all"].config == RandomizationConfig() and by["all"].reference is None
    assert F.drawn_factors(by["noise only"].config) == []
    only, without = by["only damping"].config, by["without damping"].config
    assert F.drawn_factors(only) == ["damping"] and only.damping == (0.5, 3.5)
    assert without.damping == (1.0, 1.0) and without == replace(
        RandomizationConfig(), damping=(1, 1)
    )
    assert (by["only damping"].reference, by["without damping"].reference) == ("noise only", "all")
    assert [v.label for v in F.variants(RandomizationConfig(), ["without"])][
        2
    ] == "without friction"
    with pytest.raises(ValueError, match="modes \\['sideways'\\]"):
        F.variants(RandomizationConfig(), ["sideways"])


@pytest.mark.parametrize("factor", [f for f in PARAMS if f not in F.UNPAIRED])
def test_a_variant_draws_the_same_robots_but_for_its_factor(factor: str) -> None:
    """The pairing the McNemar test rests on: with one seed, `without F` draws every other
    factor's numbers exactly as `all` does, and F's as the nominal model's."""
    by = {v.label: v.config for v in F.variants(BASE)}
    n, nbody, nv = 16, 5, 7
    a = sample_params(BASE, n, nbody, nv, torch.Generator().manual_seed(3))
    b = sample_params(by[f"without {factor}"], n, nbody, nv, torch.Generator().manual_seed(3))
    nominal = sample_params(RandomizationConfig(enabled=False), n, nbody, nv, torch.Generator())
    for name in a:
        if name not in PARAMS[factor]:
            assert torch.equal(a[name], b[name]), name
        elif factor == "mass":  # the whole-robot load stays: one factor across bodies
            assert torch.allclose(b[name], b[name][:, :1].expand(n, nbody))
            assert not torch.allclose(a[name], a[name][:, :1].expand(n, nbody))
        else:
            assert torch.allclose(b[name], nominal[name]) and not torch.allclose(a[name], b[name])


def test_paired_variants_start_the_same_worlds_in_the_task() -> None:
    """Past `sample_params`: the encoder offsets and start states drawn next match too."""
    from cassie_dash.analysis.rollout import eval_config
    from cassie_dash.tasks.run import RunTask

    by = {v.label: v.config for v in F.variants(RandomizationConfig())}
    envs = [RunTask(eval_config(4, dr=True, seed=5, randomization=by[k]))
            for k in ("all", "without damping", "only spring")]  # fmt: skip
    a = envs[0]
    for e in envs[1:]:
        assert torch.equal(e.encoder_offset, a.encoder_offset) or e is envs[2]
        assert torch.equal(e.sim.read().qpos, a.sim.read().qpos)
    assert torch.equal(envs[1].params["spring_scale"], a.params["spring_scale"])
    assert torch.equal(envs[2].params["spring_scale"], a.params["spring_scale"])
    assert torch.all(envs[1].params["damping_scale"] == 1)


def test_load_and_delay_variants_are_unpaired() -> None:
    """Their draws exist only where their range is set, so toggling them moves the stream."""
    n, nbody, nv = 8, 5, 7
    for v in F.variants(BASE):
        factor = v.label.split(" ", 1)[-1]
        assert v.paired == (factor not in F.UNPAIRED), v.label
    by = {v.label: v.config for v in F.variants(BASE)}
    a = sample_params(BASE, n, nbody, nv, torch.Generator().manual_seed(3))
    b = sample_params(by["without delay"], n, nbody, nv, torch.Generator().manual_seed(3))
    assert not torch.equal(a["mass_scale"], b["mass_scale"])  # the load draw moved
    from cassie_dash.analysis.rollout import eval_config
    from cassie_dash.tasks.run import RunTask

    by = {v.label: v.config for v in F.variants(replace(BASE, delay=(0.0, 0.0)))}
    e = [
        RunTask(eval_config(4, dr=True, seed=5, randomization=by[k]))
        for k in ("all", "without load")
    ]
    assert not torch.equal(e[0].encoder_offset, e[1].encoder_offset)  # the task's draws moved


def test_compare_falls_matches_a_plain_loop() -> None:
    g = torch.Generator().manual_seed(0)
    for _ in range(20):
        x, y = (torch.rand(40, generator=g) < 0.4 for _ in range(2))
        here = sum(1 for i in range(40) if x[i] and not y[i])
        ref = sum(1 for i in range(40) if y[i] and not x[i])
        out = F.compare_falls(x, y)
        assert (out["fell_only_here"], out["fell_only_ref"]) == (here, ref)
        assert out["p_mcnemar"] == mcnemar_p(here, ref)
    with pytest.raises(ValueError, match="shapes"):
        F.compare_falls(torch.zeros(3, dtype=torch.bool), torch.zeros(4, dtype=torch.bool))


def test_wilson_stays_within_0_and_1_and_is_undefined_without_trials() -> None:
    """The interval is clamped to [0, 1]: at 0 of n or n of n the formula can land a rounding
    error beyond (-3e-17 at 0 of 7, 1 + 2e-16 at 20 of 20); no trials give NaN, not a
    division error."""
    for n in (7, 9, 14):
        assert wilson(0, n)[0] == 0.0 and 0.0 < wilson(0, n)[1] < 1.0
    for n in (20, 32, 38):
        assert wilson(n, n)[1] == 1.0 and 0.0 < wilson(n, n)[0] < 1.0
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_compare_speeds_matches_a_plain_loop() -> None:
    g = torch.Generator().manual_seed(1)
    for _ in range(10):
        a, b = torch.rand(30, generator=g) * 4, torch.rand(30, generator=g) * 4
        a[3] = float("nan")
        up = torch.rand(30, generator=g) < 0.7
        d = [float(a[i] - b[i]) for i in range(30) if up[i] and not math.isnan(float(a[i]))]
        mean = sum(d) / len(d)
        sd = math.sqrt(sum((x - mean) ** 2 for x in d) / (len(d) - 1))
        out = F.compare_speeds(a, b, up)
        assert out["speed_vs_ref"] == round(mean, 3)
        assert out["speed_ci"] == round(1.959964 * sd / math.sqrt(len(d)), 3)
    one = F.compare_speeds(torch.ones(2), torch.zeros(2), torch.tensor([True, False]))
    assert one == {"speed_vs_ref": 1.0, "speed_ci": None}


def test_factor_study_rows_compare_each_variant_with_its_reference(monkeypatch) -> None:
    """A fake evaluation whose worlds fall where damping is drawn (world i falls when
    i % 3 == 0) or efficiency (i % 4 == 0): the rows count and pair those falls per speed."""
    episodes, speeds = 12, [3.0, 4.0]

    def fake(policy, spd, episodes, dr, randomization, seed, **kw):
        assert dr and seed == 7 and kw == {"seconds": 2.0}
        i = torch.arange(episodes)
        one = (randomization.damping != (1, 1)) & (i % 3 == 0)
        one |= (randomization.efficiency != (1, 1)) & (i % 4 == 0)
        fell = one.repeat(len(spd))
        rows = [SimpleNamespace(mean_speed=v - 0.1) for v in spd]
        slow = 0.5 * float(randomization.damping != (1, 1))  # damping costs 0.5 m/s
        speed = torch.tensor(spd).repeat_interleave(episodes) - slow
        return SimpleNamespace(rows=rows, trace=SimpleNamespace(fell=fell), world_speed=speed)

    monkeypatch.setattr(F, "run_evaluation", fake)
    seen = []
    rows = F.factor_study(None, speeds, RandomizationConfig(), episodes=episodes, seed=7,
                          on_variant=lambda i, lab: seen.append((i, lab)), seconds=2.0)  # fmt: skip
    labels = [v.label for v in F.variants(RandomizationConfig())]
    assert seen == list(enumerate(labels)) and len(rows) == 2 * len(labels)
    by = {(r["variant"], r["command"]): r for r in rows}
    assert by[("all", 4.0)]["fell"] == "6/12" and by[("noise only", 3.0)]["fell"] == "0/12"
    wd = by[("without damping", 3.0)]  # falls 0, 4, 8 left; 3, 6, 9 saved
    assert wd["fell"] == "3/12" and (wd["fell_only_here"], wd["fell_only_ref"]) == (0, 3)
    assert wd["p_mcnemar"] == mcnemar_p(0, 3) and wd["reference"] == "all"
    od = by[("only damping", 4.0)]
    assert od["fell"] == "4/12" and (od["fell_only_here"], od["fell_only_ref"]) == (4, 0)
    assert by[("only friction", 3.0)]["p_mcnemar"] == 1.0
    assert all(r["fell_lo"] <= r["fell_fraction"] <= r["fell_hi"] for r in rows)
    assert by[("all", 3.0)]["p_mcnemar"] is None and by[("all", 3.0)]["mean_speed"] == 2.9
    assert by[("all", 3.0)]["paired"] is None and wd["paired"] is True
    assert (wd["speed_vs_ref"], wd["speed_ci"]) == (0.5, 0.0)  # paired over 8 standing worlds
    assert by[("only damping", 4.0)]["speed_vs_ref"] == -0.5


def test_unpaired_variants_get_no_mcnemar(monkeypatch) -> None:
    def fake(policy, spd, episodes, **kw):
        fell = (torch.arange(episodes) % 2 == 0).repeat(len(spd))
        tr, speed = SimpleNamespace(fell=fell), torch.ones(episodes * len(spd))
        return SimpleNamespace(rows=[SimpleNamespace(mean_speed=1.0)], trace=tr, world_speed=speed)

    monkeypatch.setattr(F, "run_evaluation", fake)
    rows = {r["variant"]: r for r in F.factor_study(None, [1.0], BASE, episodes=4)}
    assert rows["without load"]["paired"] is False and rows["without load"]["p_mcnemar"] is None
    assert rows["only delay"]["p_mcnemar"] is None and rows["without mass"]["p_mcnemar"] == 1.0


def _counting_fake(calls: list, stop_at: int | None = None):
    """A fake evaluation that records each call's config and raises Interrupt at call
    `stop_at`; falls depend on the world index and the damping range."""

    def fake(policy, spd, episodes, randomization, seed, **kw):
        if stop_at is not None and len(calls) == stop_at:
            raise Interrupt
        calls.append(randomization)
        i = torch.arange(episodes * len(spd))
        fell = (i % 3 == 0) & torch.tensor(randomization.damping != (1, 1))
        rows = [SimpleNamespace(mean_speed=v + 0.25 * len(calls)) for v in spd]
        return SimpleNamespace(rows=rows, trace=SimpleNamespace(fell=fell), world_speed=i * 0.5)

    return fake


def test_factor_study_resumes_from_the_variants_it_saved(tmp_path, monkeypatch) -> None:
    """Interrupted at the fourth variant, a rerun with the same cache evaluates only the
    variants not saved and gives the rows of an uninterrupted study; another key, all again."""
    from cassie_dash.analysis.chunk_cache import ChunkCache

    n = len(F.variants(RandomizationConfig()))
    calls: list = []
    monkeypatch.setattr(F, "run_evaluation", _counting_fake(calls))
    whole = F.factor_study(None, [3.0, 4.0], RandomizationConfig(), episodes=6)
    assert len(calls) == n
    cache = ChunkCache(tmp_path / "c", "key")
    calls.clear()
    monkeypatch.setattr(F, "run_evaluation", _counting_fake(calls, stop_at=3))
    with pytest.raises(Interrupt):
        F.factor_study(None, [3.0, 4.0], RandomizationConfig(), episodes=6, cache=cache)
    assert len(list((tmp_path / "c").glob("chunk*.npz"))) == 3
    first, calls[:] = list(calls), []
    monkeypatch.setattr(F, "run_evaluation", _counting_fake(calls))
    resumed = F.factor_study(None, [3.0, 4.0], RandomizationConfig(), episodes=6, cache=cache)
    assert [c for c in first + calls] == [v.config for v in F.variants(RandomizationConfig())]
    # the fake's mean speed counts its calls: the rerun's first three rows are the saved ones
    assert resumed[:6] == whole[:6] and len(resumed) == len(whole)
    assert [r["fell"] for r in resumed] == [r["fell"] for r in whole]
    calls.clear()
    other = ChunkCache(tmp_path / "c", "another key")
    F.factor_study(None, [3.0, 4.0], RandomizationConfig(), episodes=6, cache=other)
    assert len(calls) == n


def test_eval_factors_command_resumes_an_interrupted_study(tmp_path, monkeypatch) -> None:
    """The command keeps the finished variants beside --out; the same command again runs the
    rest; another seed is another study."""
    argv = ["eval", "factors", "--policy", SHIPPED, "--speeds", "1", "--episodes", "3"]
    argv += ["--mode", "alone", "--out", str(tmp_path / "f.csv")]
    n = len(F.variants(RandomizationConfig(), ("alone",)))
    calls: list = []
    monkeypatch.setattr(F, "run_evaluation", _counting_fake(calls, stop_at=2))
    with pytest.raises(Interrupt):
        main(argv)
    assert len(list((tmp_path / ".f.csv.chunks").glob("chunk*.npz"))) == 2
    assert not (tmp_path / "f.csv").exists()
    calls.clear()
    monkeypatch.setattr(F, "run_evaluation", _counting_fake(calls))
    assert main(argv) == 0 and len(calls) == n - 2
    assert not (tmp_path / ".f.csv.chunks").exists() and (tmp_path / "f.csv").is_file()
    monkeypatch.setattr(F, "run_evaluation", _counting_fake(calls, stop_at=n - 2 + 1))
    with pytest.raises(Interrupt):
        main([*argv, "--seed", "1"])
    calls.clear()
    monkeypatch.setattr(F, "run_evaluation", _counting_fake(calls))
    assert main(argv) == 0 and len(calls) == n  # seed 0 again: the seed-1 variant is not it


def test_eval_factors_command_end_to_end(tmp_path, capsys) -> None:
    """Two drawn factors, `without` only: all, noise only and two variants, a CSV and JSON."""
    nominal = [f"--randomization.{f.name.replace('_', '-')}" for f in fields(RandomizationConfig)]
    argv = ["eval", "factors", "--policy", SHIPPED, "--speeds", "1", "--episodes", "2"]
    argv += ["--seconds", "0.5", "--settle", "0.25", "--ramp", "0.25", "--mode", "without"]
    for flag in nominal:
        name = flag.split(".")[1]
        if name in ("com", "encoder-offset"):
            argv += [flag, "0"]
        elif name not in ("enabled", "load-prob", "delay", "load", "damping", "efficiency"):
            argv += [flag, "1", "1"]
    argv += ["--out", str(tmp_path / "f.csv"), "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [r["variant"] for r in out["rows"]] == [
        "all", "noise only", "without damping", "without efficiency",
    ]  # fmt: skip
    assert (tmp_path / "f.csv").read_text().splitlines()[0].startswith("variant,command,fell,")
    assert not (tmp_path / ".f.csv.chunks").exists()  # the saved variants go with the table


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--speeds", "4,fast"], "--speeds '4,fast'"),
        (["--episodes", "0"], "--episodes 0: allowed range [1, 10000]"),
        (["--speeds", "9"], "allowed range [0, 6]"),
        (["--randomization.damping", "1", "1", "--randomization.friction", "1", "1",
          "--randomization.mass", "1", "1", "--randomization.com", "0",
          "--randomization.spring", "1", "1", "--randomization.kp", "1", "1",
          "--randomization.kd", "1", "1", "--randomization.efficiency", "1", "1",
          "--randomization.contact-stiffness", "1", "1",
          "--randomization.encoder-offset", "0"], "nothing to vary"),
    ],
)  # fmt: skip
def test_eval_factors_names_bad_input(extra, message, capsys) -> None:
    assert main(["eval", "factors", "--policy", SHIPPED, "--episodes", "1", *extra]) == 2
    assert message in capsys.readouterr().err
