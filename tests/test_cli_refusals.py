"""Bad input across commands: one `error:` line naming the value, exit 2, before any work
(a policy of the other task, a folder given as a schedule, a Warp device that is not here,
the shipped files reached by another spelling of their path)."""

from __future__ import annotations

import pytest

from cassie_dash.cli import main


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["eval", "run", "--policy", "policies/stand", "--seconds", "0.5", "--settle", "0.1"],
         "policies/stand is a standing policy (35 observations); this needs a running policy"),
        (["eval", "factors", "--policy", "policies/stand", "--episodes", "1"],
         "policies/stand is a standing policy"),
        (["eval", "stand", "--policy", "policies/run", "--trials", "1"],
         "policies/run is a running policy (40 observations); this needs a standing policy"),
        (["phases", "--policy", "policies/stand", "--out", "/tmp/never/p.json"],
         "policies/stand is a standing policy"),
        (["eval", "factors", "--speeds", "4,4", "--episodes", "1"],
         "--speeds 4,4: a speed given twice"),
        (["eval", "run", "--schedule", "policies", "--seconds", "0.5", "--settle", "0.1"],
         "schedule 'policies' is a folder"),
        (["bench", "warp", "--worlds", "1", "--steps", "1", "--device", "foo"],
         "--device 'foo': not a torch device"),
        (["ship", "run", "--checkpoint", "policies/run", "--out", "/tmp/never/run"],
         "checkpoint policies/run is a folder: give its .pt file"),
        (["train", "run", "--resume", "policies/run", "--out", "/tmp/never/train"],
         "policies/run is a folder, not a checkpoint file: give policies/run/checkpoint.pt"),
        (["eval", "stand", "--phases", "policies", "--trials", "1"],
         "phases file policies is a folder"),
        (["eval", "run", "--gait-window", "5", "--seconds", "4"],
         "--gait-window sets gait.png, which only --out DIR writes"),
        (["train", "run", "--seed", str(2**64), "--out", "/tmp/never/train"],
         f"seed={2**64}: allowed range [0, {2**63 - 1}]"),
        (["dash", "--seed", "-1", "--out", "/tmp/never/dash"], "seed=-1: allowed range [0, "),
    ],
)  # fmt: skip
def test_refused_before_any_work(argv, message, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_bench_warp_without_a_gpu_names_the_device(capsys) -> None:
    import torch

    if torch.cuda.is_available():
        pytest.skip("a CUDA device is here")
    assert main(["bench", "warp", "--worlds", "1", "--steps", "1", "--device", "cuda:0"]) == 2
    assert "--device cuda:0: no CUDA device on this machine" in capsys.readouterr().err


def test_the_shipped_phases_are_guarded_under_any_spelling(tmp_path) -> None:
    """`policies/run/../run/phases.json` is the shipped file too: another policy's phases may
    not overwrite it."""
    from types import SimpleNamespace

    from cassie_dash.commands.phases import check_shipped_out

    for out in ("policies/run/phases.json", "policies/run/../run/phases.json"):
        args = SimpleNamespace(out=out, policy="policies/campaign/scratch/w128_s1.pt")
        with pytest.raises(ValueError, match="is the shipped policy's"):
            check_shipped_out(args, "policies/run/phases.json")
    check_shipped_out(
        SimpleNamespace(out=str(tmp_path / "p.json"), policy="x"), "policies/run/phases.json"
    )
