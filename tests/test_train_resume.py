"""`train run|stand --resume`: a resume continues the run it names, and a flag changes only
what it says (the checkpoint's settings are the flags' defaults)."""

from __future__ import annotations

import json
import re
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from cassie_dash.cli import main
from cassie_dash.learn.checkpoint import load_checkpoint
from cassie_dash.learn.config import PPOConfig, config_from_dict, config_to_dict
from cassie_dash.tasks.manager import TermWeight
from cassie_dash.tasks.run import RunTaskConfig

TINY = ["--threads", "1", "--no-progress"]
ITERATION = 4 * 24  # samples of one iteration: 4 worlds x 24 steps


def _config(path: Path) -> dict:
    return json.loads(load_checkpoint(path)["config_json"])


def test_config_round_trips_through_its_dict() -> None:
    """What a checkpoint records rebuilds the same typed config: nested dataclasses, the
    dict of reward weights, tuples, optionals."""
    weights = RunTaskConfig().weights | {"forward_speed": TermWeight(weight=1.6, scale=4.0)}
    cfg = RunTaskConfig(fall_penalty=3.0, speed_range=(0.5, 4.0), weights=weights)
    cfg = replace(cfg, push=replace(cfg.push, speed=0.5, interval_s=(3.0, 7.0)))
    back, missing, unknown = config_from_dict(RunTaskConfig, config_to_dict(cfg))
    assert back == cfg
    assert (missing, unknown) == ([], [])
    ppo = PPOConfig(std_range=(0.1, 0.15), learning_rate=5e-5, critic_rnn_hidden_dim=0)
    assert config_from_dict(PPOConfig, config_to_dict(ppo))[0] == ppo


def test_config_from_dict_names_what_is_missing_and_dropped() -> None:
    data = config_to_dict(RunTaskConfig(kappa=50.0))
    del data["stop_prob"], data["randomization"]["load_prob"]
    data["retired_knob"] = 1.0
    back, missing, unknown = config_from_dict(RunTaskConfig, data)
    assert back.kappa == 50.0 and back.stop_prob == RunTaskConfig().stop_prob
    assert sorted(missing) == ["randomization.load_prob", "stop_prob"]
    assert unknown == ["retired_knob"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """One iteration of a run with settings away from every default."""
    out = tmp_path_factory.mktemp("resume") / "first"
    argv = ["train", "run", *TINY, "--out", str(out), "--envs", "4", "--seed", "2"]
    argv += ["--samples", str(ITERATION), "--task.fall-penalty", "3", "--task.kappa", "50"]
    argv += ["--ppo.learning-rate", "1e-4", "--task.weights.forward-speed.scale", "2.5"]
    assert main(argv) == 0
    return out / "latest.pt"


def test_resume_continues_with_the_checkpoints_settings(trained, tmp_path, capsys) -> None:
    """`--resume` alone goes on with the task, PPO settings, worlds and seed the checkpoint was
    trained with (before, every one of them fell back to today's defaults without a word)."""
    capsys.readouterr()
    out = tmp_path / "again"
    argv = ["train", "run", *TINY, "--out", str(out), "--resume", str(trained)]
    assert main([*argv, "--samples", str(2 * ITERATION)]) == 0
    said = capsys.readouterr().out
    assert f"resuming {trained} into {out} with the settings it was trained with" in said
    assert f"samples: {ITERATION} -> {2 * ITERATION}" in said
    first, then = _config(trained), _config(out / "latest.pt")
    assert load_checkpoint(out / "latest.pt")["iteration"] == 2
    for group in ("env", "ppo"):
        assert then[group] == first[group]
    assert then["env"]["fall_penalty"] == 3.0 and then["env"]["num_envs"] == 4
    assert then["env"]["weights"]["forward_speed"]["scale"] == 2.5
    assert then["ppo"]["learning_rate"] == 1e-4 and then["ppo"]["seed"] == 2


def test_a_flag_on_resume_changes_only_what_it_names(trained, tmp_path, capsys) -> None:
    capsys.readouterr()
    out = tmp_path / "changed"
    argv = ["train", "run", *TINY, "--out", str(out), "--resume", str(trained)]
    argv += ["--samples", str(2 * ITERATION), "--task.fall-penalty", "5", "--seed", "7"]
    assert main([*argv, "--ppo.init-std", "0.3"]) == 0
    said = capsys.readouterr().out
    assert "task.fall_penalty: 3.0 -> 5.0" in said and "seed: 2 -> 7" in said
    # the std is the checkpoint actor's: the flag is shown as moot, not as a change
    assert re.search(r"ppo.init_std: [0-9.]+ -> 0.3 \(no effect on a resume", said)
    then = _config(out / "latest.pt")
    assert then["env"]["fall_penalty"] == 5.0 and then["env"]["seed"] == 7
    assert then["env"]["kappa"] == 50.0 and then["ppo"]["learning_rate"] == 1e-4


def test_a_resume_at_its_budget_says_so(trained, tmp_path, capsys) -> None:
    """The budget is the checkpoint's by default: a resume at it trains nothing and says why."""
    capsys.readouterr()
    out = tmp_path / "done"
    assert main(["train", "run", *TINY, "--out", str(out), "--resume", str(trained)]) == 0
    said = capsys.readouterr().out
    assert f"its {ITERATION} samples reach the budget of {ITERATION}: nothing to train" in said
    assert not list(out.glob("model_*.pt"))  # no iteration ran, nothing new saved


def test_a_resume_goes_on_in_its_own_folder(trained, tmp_path) -> None:
    """The checkpoint's own folder holds its run: resuming there appends to the curve."""
    run = tmp_path / "run"
    shutil.copytree(trained.parent, run)
    argv = ["train", "run", *TINY, "--resume", str(run / "latest.pt"), "--out", str(run)]
    assert main([*argv, "--samples", str(2 * ITERATION)]) == 0
    rows = (run / "metrics.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["1", "2"]


@pytest.mark.parametrize(
    ("command", "resume", "msg"),
    [
        ("stand", None, "trained on task 'run'; use `train run`"),
        ("run", "missing.pt", "no such checkpoint file"),
    ],
)
def test_a_resume_that_cannot_continue_is_refused(
    trained, tmp_path, capsys, command: str, resume: str | None, msg: str
) -> None:
    """A checkpoint of the other task, or none at all: exit 2 with why, before a world is built
    or a run folder made."""
    out = tmp_path / "refused"
    path = str(tmp_path / resume) if resume else str(trained)
    assert main(["train", command, *TINY, "--out", str(out), "--resume", path]) == 2
    assert msg in capsys.readouterr().err
    assert not out.exists()


def test_what_stops_a_run_is_said_before_anything_is_built(trained, tmp_path, capsys) -> None:
    """A file as --out, a folder that holds a run, a device that is not here, mini-batches
    that do not divide the worlds: exit 2 with the flags to change, no traceback."""
    (tmp_path / "file").write_text("x")
    cases = [
        (["--out", str(tmp_path / "file")], "exists and is not a folder"),
        (["--out", str(trained.parent)], "already holds a run: --resume"),
        (["--device", "bogus"], "not a torch device"),
        (["--ppo.num-mini-batches", "3"], "num_envs=4 must divide by num_mini_batches=3"),
        (
            ["--task.model.timestep", "0.001"],
            "0.012 s; evaluation, search and the dash act every 0.025 s (40 Hz): give "
            "--task.substeps 25",
        ),
    ]
    if not torch.cuda.is_available():
        cases.append((["--device", "cuda"], "no CUDA device on this machine"))
    for flags, message in cases:
        out = ["--out", str(tmp_path / "new")] if "--out" not in flags else []
        assert main(["train", "run", *TINY, "--envs", "4", *out, *flags]) == 2
        assert message in capsys.readouterr().err
        assert not (tmp_path / "new").exists()
    other = tmp_path / "other-run"  # a resume into another run's folder would cut its curve
    other.mkdir()
    (other / "metrics.csv").write_text("iteration,samples\n1,96\n2,192\n")
    argv = ["train", "run", *TINY, "--resume", str(trained), "--out", str(other)]
    assert main(argv) == 2
    assert f"holds another run than {trained}'s: --out " in capsys.readouterr().err
    assert (other / "metrics.csv").read_text().endswith("2,192\n")
    assert not (other / "latest.pt").exists()
    shelf = tmp_path / "shelf"  # a checkpoint kept outside a run folder (as policies/ keeps them)
    shelf.mkdir()
    shutil.copy(trained, shelf / "kept.pt")
    assert main([*argv[:-4], "--resume", str(shelf / "kept.pt"), "--out", str(other)]) == 2
    err = capsys.readouterr().err
    assert "holds another run" in err and "own run folder" not in err


def test_an_out_below_a_file_is_refused_before_anything_is_built(tmp_path, capsys) -> None:
    """--out FILE/sub: one error line naming the file, exit 2 (was a NotADirectoryError
    traceback once the task was built)."""
    (tmp_path / "text.pt").write_text("x")
    out = tmp_path / "text.pt" / "sub"
    argv = ["train", "run", *TINY, "--envs", "4", "--ppo.num-mini-batches", "1", "--samples", "1"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"error: --out {out}: {tmp_path / 'text.pt'} is a file, not a folder" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("flag", ["--random-episode-starts", "--no-random-episode-starts"])
def test_random_episode_starts_are_refused_on_a_resume(trained, tmp_path, capsys, flag) -> None:
    """The runner draws random episode clocks at a fresh start only: with --resume the flag
    would be dropped without a word, so it is refused (before anything is built)."""
    out = tmp_path / "resumed"
    argv = ["train", "run", *TINY, "--out", str(out), "--resume", str(trained), flag]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "error: --random-episode-starts acts at a fresh start only: drop it with --resume" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("substeps", "timestep"), [(12, 0.025 / 12), (50, 0.0005), (25, 0.001), (5, 0.005)]
)
def test_every_25_ms_policy_step_is_accepted(substeps: int, timestep: float) -> None:
    from cassie_dash.commands.train_checks import policy_step as _policy_step

    assert _policy_step(substeps, timestep) is None
    assert "give --task.substeps" in (_policy_step(substeps + 1, timestep) or "")


def test_train_stand_records_whose_pose_library_it_learned(tmp_path) -> None:
    """The standing checkpoint names the running policy its pose library came from, which the
    dash compares with the running policy it hands over from."""
    import numpy as np

    from cassie_dash.dash.poses import save_poses

    lib = {k: np.zeros((3,), np.float32) for k in ("phase", "command", "ratio", "freq")}
    lib["qpos"] = np.zeros((3, 35), np.float32)
    lib["qvel"] = np.zeros((3, 32), np.float32)
    lib["qpos"][:, 2] = 1.0  # height
    lib["qpos"][:, 3] = 1.0  # identity quaternion
    source = {"path": "policies/x", "sha256": "s", "weights": "w"}
    save_poses(lib, tmp_path / "poses.npz", policy=source)
    out = tmp_path / "stand"
    argv = ["train", "stand", *TINY, "--envs", "4", "--ppo.num-mini-batches", "1"]
    poses = ["--task.pose-library", str(tmp_path / "poses.npz")]
    argv += ["--samples", "1", "--out", str(out), *poses]
    assert main(argv) == 0
    assert _config(out / "latest.pt")["train"]["extra"]["pose_library_policy"] == source


def test_train_stand_refuses_a_pose_library_given_that_is_not_one(
    tmp_path, capsys, monkeypatch
) -> None:
    """A --task.pose-library that is missing, a folder, not an .npz, or an .npz that is not a
    pose library: one error line, exit 2, no run folder (a missing one fell back to nominal
    starts without a word, the others were tracebacks). The default library, absent, still
    falls back to nominal starts, and says so."""
    (tmp_path / "folder").mkdir()
    (tmp_path / "poses.txt").write_text("x")
    (tmp_path / "bad.npz").write_text("x")
    out = tmp_path / "stand"
    argv = ["train", "stand", *TINY, "--envs", "4", "--ppo.num-mini-batches", "1"]
    argv += ["--samples", "1", "--out", str(out)]
    for name, why in [
        ("missing.npz", "no such file"),
        ("folder", "a folder"),
        ("poses.txt", "not an .npz file"),
    ]:
        assert main([*argv, "--task.pose-library", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err
        assert f"error: --task.pose-library {tmp_path / name}: {why}; give the .npz" in err
        assert not out.exists()
    assert main([*argv, "--task.pose-library", str(tmp_path / "bad.npz")]) == 2
    err = capsys.readouterr().err
    assert f"error: pose library {tmp_path / 'bad.npz'}: not an .npz of arrays" in err
    assert "Traceback" not in err and not out.exists()
    monkeypatch.chdir(tmp_path)  # no policies/poses.npz here
    assert main(argv) == 0
    assert "pose library policies/poses.npz missing: nominal starts only" in capsys.readouterr().out


def test_the_runs_own_options_reach_the_runner(tmp_path, capsys) -> None:
    """--log-interval, --random-episode-starts and --no-check-for-nan set the TrainConfig the
    run records; a log interval below 1 is refused before the run folder is made."""
    out = tmp_path / "run"
    argv = ["train", "run", *TINY, "--envs", "4", "--ppo.num-mini-batches", "1", "--samples", "1"]
    flags = ["--log-interval", "5", "--random-episode-starts", "--no-check-for-nan"]
    assert main([*argv, "--out", str(out), *flags]) == 0
    train = _config(out / "latest.pt")["train"]
    assert (train["log_interval"], train["init_at_random_ep_len"]) == (5, True)
    assert train["check_for_nan"] is False
    bad = tmp_path / "bad"
    with pytest.raises(SystemExit) as e:  # tyro reports the check's ValueError
        main([*argv, "--out", str(bad), "--log-interval", "0"])
    assert e.value.code == 2
    assert "log_interval=0: allowed range [1" in " ".join(capsys.readouterr().err.split())
    assert not bad.exists()


def test_a_resume_says_what_its_checkpoint_lacks_before_what_the_flags_change(
    trained, tmp_path, capsys
) -> None:
    """A setting the checkpoint does not record (or no longer a setting) is named with the
    default it takes, before the flags' changes from those defaults."""
    from cassie_dash.learn.checkpoint import atomic_save

    ck = load_checkpoint(trained)
    cfg = json.loads(ck["config_json"])
    del cfg["env"]["stop_prob"]
    cfg["env"]["retired_knob"] = 1.0
    ck["config_json"] = json.dumps(cfg)
    old = atomic_save(ck, tmp_path / "old.pt")
    capsys.readouterr()
    argv = ["train", "run", *TINY, "--out", str(tmp_path / "r"), "--resume", str(old)]
    assert main([*argv, "--samples", str(2 * ITERATION)]) == 0
    said = capsys.readouterr().out
    lacks = said.index("task.stop_prob: not recorded, today's default")
    dropped = said.index("task.retired_knob: no longer a setting, dropped")
    assert said.index("resuming") < lacks < said.index("changed by flags:")
    assert dropped < said.index("changed by flags:")
