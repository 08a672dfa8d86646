"""`cassie-dash ship run|stand`: a training checkpoint becomes a policy folder that loads, with
its evaluation recorded in meta.json by the same code `eval` runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cassie_dash.cli import main
from cassie_dash.learn.policy import Policy

TINY = ["--threads", "1", "--no-progress", "--envs", "4", "--samples", "96"]


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> dict[str, Path]:
    """One iteration of each task."""
    root = tmp_path_factory.mktemp("ship")
    for task in ("run", "stand"):
        assert main(["train", task, *TINY, "--out", str(root / task)]) == 0
    return {task: root / task / "latest.pt" for task in ("run", "stand")}


def test_ship_run_writes_a_loadable_folder_with_its_evaluation(
    checkpoints, tmp_path, monkeypatch
) -> None:
    from cassie_dash.analysis import evaluate as E

    calls: list[dict] = []
    real = E.evaluate_run

    def spy(policy, speeds, **kw):
        calls.append({"speeds": list(speeds), **kw})
        return real(policy, speeds, **kw)

    monkeypatch.setattr(E, "evaluate_run", spy)
    out = tmp_path / "run"
    argv = ["ship", "run", "--checkpoint", str(checkpoints["run"]), "--out", str(out)]
    assert main([*argv, "--eval-seconds", "4", "--speeds", "0,1"]) == 0
    assert len(calls) == 1 and calls[0]["speeds"] == [0.0, 1.0] and calls[0]["seconds"] == 4.0
    for name in ("policy.pt", "policy.onnx", "meta.json", "metrics.csv", "checkpoint.pt"):
        assert (out / name).is_file(), name
    meta = json.loads((out / "meta.json").read_text())
    assert meta["samples"] == 96 and meta["config"]["env"]["num_envs"] == 4
    rows = meta["eval"]["speeds"]
    assert [r["command"] for r in rows] == [0.0, 1.0]
    assert meta["eval"]["command"] == "cassie-dash eval run --speeds 0,1 --seconds 4.0"
    assert Policy.load(out).meta["samples"] == 96
    # phases and schedules recognise a policy by its weights: the checkpoint and its export agree
    from cassie_dash.learn.interface import measured_on_other, policy_record

    record = policy_record(out)
    assert record["weights"] and record["sha256"] != policy_record(checkpoints["run"])["sha256"]
    assert measured_on_other(record, checkpoints["run"], "phases") is None
    assert measured_on_other(record, checkpoints["stand"], "phases")  # another policy
    # without the evaluation and the checkpoint copy
    assert (
        main([*argv, "--eval-seconds", "0", "--no-keep-checkpoint", "--out", str(tmp_path / "b")])
        == 0
    )
    meta = json.loads((tmp_path / "b" / "meta.json").read_text())
    assert meta["eval"]["status"] == "not evaluated"
    assert not (tmp_path / "b" / "checkpoint.pt").exists()


def test_ship_stand_records_the_standing_evaluation(checkpoints, tmp_path, capsys) -> None:
    out = tmp_path / "stand"
    argv = ["ship", "stand", "--checkpoint", str(checkpoints["stand"]), "--out", str(out)]
    assert main([*argv, "--trials", "1"]) == 0  # the shipped pose library and phases
    ev = json.loads((out / "meta.json").read_text())["eval"]
    assert (
        ev["command"].startswith("cassie-dash eval stand --trials 1 --library")
        and ev["trials"] == 1
    )
    assert {"success_apex", "success_random", "nominal_held_s"} <= set(ev)
    assert main([*argv, "--trials", "0"]) == 0
    assert json.loads((out / "meta.json").read_text())["eval"]["status"] == "not evaluated"
    before = _files(out)
    assert main([*argv, "--trials", "1", "--phases", str(tmp_path / "none.json")]) == 2
    assert "none.json not found: the standing evaluation needs it" in capsys.readouterr().err
    assert _files(out) == before
    with pytest.raises(SystemExit) as e:  # a run-only flag: refused, not ignored
        main([*argv, "--eval-seconds", "0"])
    assert e.value.code == 2 and "--eval-seconds" in capsys.readouterr().err


def test_ship_of_a_missing_checkpoint_exits_2(tmp_path, capsys) -> None:
    out = tmp_path / "never"
    assert main(["ship", "run", "--checkpoint", str(tmp_path / "no.pt"), "--out", str(out)]) == 2
    assert "not found" in capsys.readouterr().err and not out.exists()


def _files(folder: Path) -> dict[str, bytes]:
    return {f.name: f.read_bytes() for f in sorted(folder.iterdir())}


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--speeds", "9"], "9 outside the allowed [0, 6] m/s"),
        (["--speeds", "1,abc"], "'abc' is not a number"),
        (["--speeds", "nan"], "nan outside the allowed"),
        (["--eval-seconds", "nan"], "--eval-seconds nan: 0 (skip) or in (3, 3600]"),
        (["--eval-seconds", "-1"], "--eval-seconds -1.0"),
        (["--checkpoint", "STAND"], "trained on task 'stand'; use `ship stand`"),
        (["--checkpoint", "JUNK"], "junk.pt"),
        (["--eval-seconds", "0", "--speeds", "1"], "--speeds with --eval-seconds 0"),
    ],
)
def test_a_refused_ship_leaves_the_folder_as_it_was(
    checkpoints, tmp_path, capsys, flags, message
) -> None:
    """The refusals come before anything is written: a shipped folder is never half replaced."""
    out = tmp_path / "run"
    argv = ["ship", "run", "--checkpoint", str(checkpoints["run"]), "--out", str(out)]
    assert main([*argv, "--eval-seconds", "0"]) == 0
    before = _files(out)
    (tmp_path / "junk.pt").write_text("junk")
    swap = {"STAND": str(checkpoints["stand"]), "JUNK": str(tmp_path / "junk.pt")}
    capsys.readouterr()
    assert main([*argv, *(swap.get(f, f) for f in flags)]) == 2
    assert message in capsys.readouterr().err
    assert _files(out) == before and not (tmp_path / ".run.shipping").exists()


def test_a_ship_that_fails_midway_leaves_the_folder_as_it_was(
    checkpoints, tmp_path, capsys, monkeypatch
) -> None:
    import cassie_dash.analysis.evaluate as E

    out = tmp_path / "run"
    argv = ["ship", "run", "--checkpoint", str(checkpoints["run"]), "--out", str(out)]
    assert main([*argv, "--eval-seconds", "0"]) == 0
    before = _files(out)

    def broken(*a, **k):
        raise ValueError("the evaluation broke")

    monkeypatch.setattr(E, "evaluate_run", broken)
    assert main([*argv, "--eval-seconds", "4"]) == 2
    assert "the evaluation broke" in capsys.readouterr().err
    assert _files(out) == before and not (tmp_path / ".run.shipping").exists()
    # re-shipping from the folder's own checkpoint keeps it where it is
    again = ["ship", "run", "--checkpoint", str(out / "checkpoint.pt"), "--out", str(out)]
    assert main([*again, "--eval-seconds", "0", "--no-keep-checkpoint"]) == 0
    assert (out / "checkpoint.pt").is_file() and not (out / "checkpoint.pt.previous").exists()
    # a ship without the checkpoint copy sets the previous ship's aside, not beside the new one
    assert main([*argv, "--eval-seconds", "0", "--no-keep-checkpoint"]) == 0
    assert not (out / "checkpoint.pt").exists() and (out / "checkpoint.pt.previous").is_file()
    assert "renamed to checkpoint.pt.previous" in capsys.readouterr().out
    (out / "file").write_text("x")
    for bad, message in (
        (out / "file", "exists and is not a folder"),
        (out / "file" / "x", "is a file"),
    ):
        assert main([*argv[:-1], str(bad), "--eval-seconds", "0"]) == 2
        assert message in capsys.readouterr().err
    # a failed first ship leaves no folder behind
    assert main([*argv[:-1], str(tmp_path / "new"), "--eval-seconds", "4"]) == 2
    assert not (tmp_path / "new").exists()


def test_ship_stand_refuses_evaluation_inputs_it_would_skip(checkpoints, tmp_path, capsys) -> None:
    argv = [
        "ship",
        "stand",
        "--checkpoint",
        str(checkpoints["stand"]),
        "--out",
        str(tmp_path / "s"),
    ]
    assert main([*argv, "--trials", "0", "--library", "/nonexistent.npz"]) == 2
    assert "--library with --trials 0" in capsys.readouterr().err and not (tmp_path / "s").exists()


def test_ship_copies_the_checkpoints_own_curve_only(checkpoints, tmp_path, capsys) -> None:
    """A kept checkpoint's `<stem>_metrics.csv` is its curve; a metrics.csv beside it that ends
    before the checkpoint's iteration is another run's and is not copied."""
    import shutil

    src = checkpoints["run"]
    curve = (src.parent / "metrics.csv").read_text()
    kept = tmp_path / "kept"
    kept.mkdir()
    shutil.copy(src, kept / "mine.pt")
    (kept / "mine_metrics.csv").write_text(curve)
    (kept / "metrics.csv").write_text(curve.splitlines()[0] + "\n")  # another, empty curve

    def ship(out: str) -> int:
        argv = ["--checkpoint", str(kept / "mine.pt"), "--out", str(tmp_path / out)]
        return main(["ship", "run", *argv, "--eval-seconds", "0", "--no-keep-checkpoint"])

    assert ship("a") == 0 and (tmp_path / "a" / "metrics.csv").read_text() == curve
    (kept / "mine_metrics.csv").unlink()
    capsys.readouterr()
    assert ship("b") == 0 and not (tmp_path / "b" / "metrics.csv").exists()
    assert "before the checkpoint's 1: not this policy's curve" in capsys.readouterr().out


def test_a_ship_killed_before_the_moves_leaves_no_folder(
    checkpoints, tmp_path, monkeypatch
) -> None:
    """The stage is beside --out: an interrupt (SIGINT here; SIGTERM skips every handler)
    before the moves creates no --out at all."""
    import cassie_dash.learn.policy as P

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(P, "export_policy", interrupted)
    out = tmp_path / "fresh"
    argv = ["ship", "run", "--checkpoint", str(checkpoints["run"]), "--out", str(out)]
    assert main([*argv, "--eval-seconds", "0"]) == 130  # "interrupted"
    assert not out.exists() and not (tmp_path / ".fresh.shipping").exists()
