"""The shipped policies against the bars they were shipped on (opt-in: `make test-slow`, ~2 min).

Rerun after every ship: the running policy's evaluation must reproduce its `meta.json` table and
meet issue #9's bars (no falls, |error| <= 0.2 m/s at 0-5 m/s), and the dash with the shipped
pair must succeed and meet issue #8's times. Trajectories are deterministic per machine but
differ slightly between CPUs, so the comparison with the recorded table has a tolerance.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cassie_dash.cli import main

ROOT = Path(__file__).resolve().parents[1]
RUN, STAND = ROOT / "policies" / "run", ROOT / "policies" / "stand"
REPRODUCE_TOL = 0.05
"""Allowed difference from the recorded mean speeds [m/s] (seen across CPUs: <= 0.02)."""

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not (RUN / "policy.pt").is_file(), reason="no shipped running policy"),
]


def _last_json(capsys) -> dict:
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def _dash(capsys, tmp_path: Path, *flags: str) -> dict:
    argv = ["dash", "--run-policy", str(RUN), "--stand-policy", str(STAND), *flags]
    assert main([*argv, "--out", str(tmp_path / "dash"), "--json"]) == 0
    return _last_json(capsys)


def test_running_policy_reproduces_its_table(capsys) -> None:
    meta = json.loads((RUN / "meta.json").read_text())["eval"]
    recorded = {r["command"]: r for r in meta["speeds"]}
    speeds = ",".join(f"{v:g}" for v in recorded)
    seconds = meta["command"].split("--seconds")[1].split()[0]
    assert main(["eval", "run", "--policy", str(RUN), "--speeds", speeds, "--seconds", seconds,
                 "--json"]) == 0  # fmt: skip
    for row in _last_json(capsys)["speeds"]:
        want = recorded[row["command"]]
        assert row["fell_fraction"] == 0.0, row
        assert abs(row["mean_speed"] - row["command"]) <= 0.2, row  # issue #9
        assert abs(row["mean_speed"] - want["mean_speed"]) <= REPRODUCE_TOL, (row, want)


def test_dash_at_5_ms_beats_22_s(capsys, tmp_path) -> None:
    res = _dash(capsys, tmp_path, "--speed", "5")  # issue #8's judged command: one trial
    assert res["success"] is True, res
    assert res["time_s"] < 22.0, res  # the paper's ~22 s at 5 m/s


def test_dash_at_5_ms_mostly_succeeds_from_perturbed_starts(capsys, tmp_path) -> None:
    # 25 perturbed trials on 2026-12-20's host: 24 / 25 (trial 3, among these 5, falls after
    # the stop switch); the stop study's own draws: 25 / 25 (docs/RESULTS.md)
    res = _dash(capsys, tmp_path, "--speed", "5", "--trials", "5")
    assert res["success"] >= 0.8, res
    assert res["time_s"] < 22.0, res


@pytest.mark.xfail(
    strict=True,
    reason="issue #8's 4 m/s bar (< 24.4 s) is open: the policy cruises at its command (4.04 m/s) "
    "and 100.2 m at 4.04 m/s already take 24.8 s; the paper's policy ran ~0.2 m/s over it",
)
def test_dash_at_4_ms_beats_the_papers_24_4_s(capsys, tmp_path) -> None:
    res = _dash(capsys, tmp_path, "--speed", "4")
    assert res["success"] is True, res
    assert res["time_s"] < 24.4, res


def test_dash_at_4_ms_succeeds(capsys, tmp_path) -> None:
    res = _dash(capsys, tmp_path, "--speed", "4", "--trials", "5")
    assert res["success"] == 1.0, res
    assert res["time_s"] < 26.0, res  # a regression guard: 25.76-25.78 s since session 27


def test_standing_policy_meets_its_record(capsys) -> None:
    meta = json.loads((STAND / "meta.json").read_text())["eval"]
    argv = [
        "eval",
        "stand",
        "--policy",
        str(STAND),
        "--library",
        str(ROOT / "policies" / "poses.npz"),
    ]
    assert main([*argv, "--phases", str(RUN / "phases.json"), "--trials", "50", "--json"]) == 0
    res = _last_json(capsys)
    for key in ("success_apex", "success_random"):
        # 50 trials: allow two more failures than recorded (cross-CPU trajectories differ)
        assert res[key] >= meta[key] - 2 / 50, (key, res[key], meta[key])
