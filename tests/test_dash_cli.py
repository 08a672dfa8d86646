"""The dash layer on the real simulator (few worlds, few steps, 1 m track) and its commands."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from cassie_dash.cli import main
from cassie_dash.dash.controller import DashConfig, DashController, place_at_start
from cassie_dash.dash.phases import GaitPhases
from cassie_dash.dash.poses import PoseConfig, collect_poses, save_poses
from cassie_dash.dash.trials import make_dash_env
from cassie_dash.learn.interface import policy_sha256
from cassie_dash.learn.policy import Policy, PolicyNet
from cassie_dash.tasks.stand import load_pose_library, pose_library_source

from .helpers import egl_renders

SHORT = [
    "--distance", "1", "--stand-s", "0.1", "--accel-s", "0.1", "--max-race-s", "0.2",
    "--decel-s", "0.1", "--settle-s", "0.0", "--hold-s", "0.1", "--threads", "1",
]  # fmt: skip


class ZeroPolicy:
    """Holds the neutral pose; records observation widths."""

    def __init__(self):
        self.dims: set[int] = set()

    def reset(self, mask=None) -> None:
        pass

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        self.dims.add(int(obs.shape[1]))
        return torch.zeros(obs.shape[0], 10)


@pytest.fixture(scope="module")
def policies(tmp_path_factory) -> dict[str, str]:
    torch.manual_seed(0)
    root = tmp_path_factory.mktemp("dash")
    run, stand = root / "run", root / "stand"
    Policy(PolicyNet(40, 10, rnn_hidden_dim=16, hidden_dims=(16,))).save(run)
    Policy(PolicyNet(35, 10, rnn_hidden_dim=16, hidden_dims=(16,))).save(stand)
    GaitPhases(start_phase=0.05, apex_phase=(0.8, 0.8)).save(run / "phases.json")
    return {"run": str(run), "stand": str(stand), "root": str(root)}


def test_real_env_start_behind_the_line_and_observation_widths() -> None:
    env = make_dash_env(2, nthread=1)
    place_at_start(env, -0.5)
    st = env._state
    assert torch.allclose(st.base_pos[:, 0], torch.tensor(-0.5)) and (st.foot_pos[..., 0] < 0).all()
    assert env.cfg.substeps == 50 and env.sim.physics_dt == pytest.approx(0.0005)
    assert not env.cfg.noise.enabled and not env.cfg.randomization.enabled
    run, stand = ZeroPolicy(), ZeroPolicy()
    cfg = DashConfig(distance=1.0, stand_s=0.1, accel_s=0.1, max_race_s=0.2)
    ph = GaitPhases(start_phase=0.05, apex_phase=(0.8, 0.8))
    out = DashController(env, run, stand, ph, cfg).run()
    assert run.dims == {40} and stand.dims == {35}
    assert out.rows()[0]["fail_reason"] in ("timeout", "fell")
    assert out.record is not None and out.record.x.shape[1] == 2


def test_dash_command_writes_outputs_and_json(policies, tmp_path, capsys) -> None:
    out = tmp_path / "dash"
    argv = ["dash", "--run-policy", policies["run"], "--stand-policy", policies["stand"]]
    assert main([*argv, *SHORT, "--trials", "2", "--out", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(res) >= {"time_s", "avg_speed", "success", "trials"} and res["trials"] == 2
    assert 0.0 <= res["success"] <= 1.0
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert len(rows) == 2
    assert {"trial", "time_s", "avg_speed", "success", "t_accelerate", "fell_stage"} <= set(rows[0])
    assert (out / "speed.png").stat().st_size > 1000 and (out / "summary.json").is_file()


def test_randomized_dash_writes_each_trials_robot(policies, tmp_path, capsys) -> None:
    out = tmp_path / "dr"
    argv = ["dash", "--run-policy", policies["run"], "--stand-policy", policies["stand"]]
    assert main([*argv, *SHORT, "--trials", "3", "--dr", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "robots.csv").open()))
    trials = list(csv.DictReader((out / "trials.csv").open()))
    assert [r["trial"] for r in rows] == ["0", "1", "2"]
    assert [r["success"] for r in rows] == [t["success"] for t in trials]
    friction = [float(r["friction"]) for r in rows]
    assert all(0.8 <= f <= 1.2 for f in friction) and len(set(friction)) == 3
    assert all(0.75 <= float(r["mass"]) <= 1.25 for r in rows)
    assert all(0.9 <= float(r["efficiency"]) <= 1.0 for r in rows)
    # a nominal rerun into the same folder: the --dr run's robots.csv would read as its own
    (out / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main([*argv, *SHORT, "--trials", "1", "--out", str(out)]) == 0
    assert not (out / "robots.csv").exists() and (out / "notes.txt").read_text() == "mine"
    assert f"removed stale {out / 'robots.csv'}" in capsys.readouterr().out


def test_robot_rows_mass_is_the_whole_robots_mass_ratio() -> None:
    """Oracle: the vectorized whole-robot mass multiplier against a plain loop over bodies."""
    from cassie_dash.dash.trials import robot_rows

    env = make_dash_env(2, dr=True, nthread=1)
    out = DashController(
        env, ZeroPolicy(), ZeroPolicy(), GaitPhases(start_phase=0.05, apex_phase=(0.8, 0.8)),
        DashConfig(distance=1.0, stand_s=0.1, accel_s=0.1, max_race_s=0.2),
    ).run()  # fmt: skip
    nominal = env.sim.model.body_mass
    for i, row in enumerate(robot_rows(env, out)):
        scale = env.params["mass_scale"][i]
        loop = sum(float(m) * float(s) for m, s in zip(nominal, scale, strict=True))
        assert row["mass"] == pytest.approx(loop / float(nominal.sum()), rel=1e-5)
        assert row["friction"] == pytest.approx(float(env.params["friction_scale"][i]))


def test_stop_study_command(policies, tmp_path, capsys) -> None:
    out = tmp_path / "study"
    argv = ["dash", "--run-policy", policies["run"], "--stand-policy", policies["stand"]]
    assert main([*argv, *SHORT, "--study-stop", "--trials", "1", "--out", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [r["stop"] for r in res["study"]] == ["immediate", "apex", "apex-neg"]
    for r in res["study"]:
        assert 0.0 <= r["ci_low"] <= r["rate"] <= r["ci_high"] <= 1.0
    assert len(list(csv.DictReader((out / "stop_study.csv").open()))) == 3
    pairs = list(csv.DictReader((out / "stop_pairs.csv").open()))
    assert [(r["a"], r["b"]) for r in pairs] == [(p["a"], p["b"]) for p in res["pairs"]]
    assert len(pairs) == 3 and all(0.0 <= float(r["p_mcnemar"]) <= 1.0 for r in pairs)


def test_speed_study_command_pairs_randomized_robots(policies, tmp_path, capsys) -> None:
    """With --dr, trial i at every speed drives robot i: robots.csv shows the pairing."""
    out = tmp_path / "speeds"
    argv = ["dash", "--run-policy", policies["run"], "--stand-policy", policies["stand"]]
    argv += [*SHORT, "--study-speed", "1", "2", "--trials", "2", "--dr", "--out", str(out)]
    assert main([*argv, "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    res = json.loads(lines[-1])
    assert [(r["speed"], r["trials"]) for r in res["study"]] == [(1.0, 2), (2.0, 2)]
    wrote = next(line for line in lines if line.startswith("wrote "))
    assert set(wrote.removeprefix("wrote ").split(", ")) == {str(p) for p in out.iterdir()}
    assert len(list(csv.DictReader((out / "speed_study.csv").open()))) == 2
    assert (out / "speed_study.png").stat().st_size > 1000
    trials = list(csv.DictReader((out / "trials.csv").open()))
    assert [float(t["speed"]) for t in trials] == [1.0, 1.0, 2.0, 2.0]
    robots = list(csv.DictReader((out / "robots.csv").open()))
    assert [r["robot"] for r in robots] == ["0", "1", "0", "1"]
    for col in ("friction", "mass", "kp", "efficiency", "contact_stiffness"):
        assert robots[0][col] == robots[2][col] and robots[1][col] == robots[3][col], col
    assert robots[0]["friction"] != robots[1]["friction"]


def test_bad_input_exits_2(policies, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as e:  # tyro reports the config's ValueError
        main(["dash", "--speed", "7"])
    assert e.value.code == 2
    assert "speed=7.0 m/s: allowed range (0, 5]" in capsys.readouterr().err
    # outputs that cannot be written are refused before the simulation that fills them
    (tmp_path / "file").write_text("x")
    for argv, message in (
        (["dash", "--out", str(tmp_path / "file")], "exists and is not a folder"),
        (["phases", "--out", str(tmp_path)], "is a folder; give a file name"),
        (["poses", "--out", str(tmp_path / "file" / "p.npz")], "is a file, not a folder"),
        (["poses", "--every", "1000"], "every=1000: at most the 320 steps"),
        # the shipped files are not overwritten with another policy's or another robot's
        *(
            (
                [c, "--policy", policies["run"]],
                f"is the shipped policy's; --policy {policies['run']} is not policies/run",
            )
            for c in ("phases", "poses")
        ),
        (
            ["poses", "--dr"],
            "poses.npz is the shipped policy's; --dr (the shipped library is nominal)",
        ),
        *(
            ([c, "--threads", "0"], "--threads 0: allowed range [1, 1024]")
            for c in ("dash", "phases", "poses")
        ),
    ):
        assert main(argv) == 2
        assert message in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["dash", "--phases", str(bad)]) == 2
    assert f"phases file {bad}: not a JSON file" in capsys.readouterr().err
    missing = tmp_path / "no-stand"
    argv = ["dash", "--run-policy", policies["run"], "--stand-policy", str(missing)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"stand policy: {missing / 'policy.pt'} missing" in err and "run policy" not in err
    argv = ["dash", "--run-policy", policies["run"], "--stand-policy", policies["stand"]]
    assert main([*argv, "--schedule", "no-such.json"]) == 2
    assert "schedule 'no-such.json'" in capsys.readouterr().err
    assert main([*argv, "--phases", str(tmp_path / "none.json")]) == 2
    assert "cassie-dash phases" in capsys.readouterr().err
    assert main([*argv, "--study-speed", "2", "6"]) == 2
    assert "speed=6.0 m/s: allowed range (0, 5]" in capsys.readouterr().err
    assert main([*argv, "--study-speed", "2", "--study-stop"]) == 2
    assert "choose one study" in capsys.readouterr().err
    assert main([*argv, "--study-speed"]) == 2  # the flag with no speeds is not a plain dash
    assert "give at least one speed" in capsys.readouterr().err
    assert main([*argv, "--best-speed", "--speed", "3"]) == 2  # one would be dropped
    assert "--best-speed with --speed 3.0: choose one" in capsys.readouterr().err
    assert main([*argv, "--study-stop", "--video"]) == 2  # the study would render nothing
    assert "--video with --study-stop" in capsys.readouterr().err
    assert main([*argv, "--study-speed", "4", "--best-speed"]) == 2
    assert "--best-speed with --study-speed" in capsys.readouterr().err
    # flags a study would drop, and trial counts past one batch, named as given
    for flags, message in (
        (["--study-speed", "4", "4"], "--study-speed 4 4: a speed given twice"),
        (["--study-speed", "4", "5", "--speed", "3"], "--speed 3 with --study-speed"),
        (["--study-stop", "--stop", "immediate"], "--stop immediate with --study-stop"),
        (["--study-stop", "--trials", "5000"], "trials=5000: allowed range [1, 3333] per strategy"),
        (["--study-speed", "3", "4", "--trials", "6000"], "[1, 5000] per speed"),
        (["--trials", "10001"], "trials=10001: allowed range [1, 10000] (one batch"),
    ):
        assert main([*argv, *flags]) == 2, flags
        assert message in capsys.readouterr().err, flags


def test_a_flag_a_study_drops_is_refused_at_its_default_value_too(policies, tmp_path, capsys):
    """`--speed 4` and `--stop apex` are the defaults, but given they are still given: a study
    (or --best-speed) that drops them says so, as it does for any other value."""
    argv = ["dash", "--run-policy", policies["run"], "--stand-policy", policies["stand"]]
    argv += [*SHORT, "--trials", "1", "--out", str(tmp_path / "o")]
    for flags, message in (
        (["--study-speed", "3", "5", "--speed", "4"], "--speed 4 with --study-speed"),
        (["--study-speed", "3", "--speed=4.0"], "--speed 4 with --study-speed"),
        (["--study-stop", "--stop", "apex"], "--stop apex with --study-stop"),
        (["--best-speed", "--speed", "4"], "--best-speed with --speed 4.0: choose one"),
    ):
        assert main([*argv, *flags]) == 2, flags
        assert message in capsys.readouterr().err, flags
    assert not (tmp_path / "o").exists()  # refused before any simulation


def test_pose_library_roundtrip(tmp_path) -> None:
    cfg = PoseConfig(commands=(0.0, -0.2), repeats=1, steps=12, settle_steps=2, every=5, nthread=1)
    lib = collect_poses(ZeroPolicy(), cfg)
    path = tmp_path / "poses.npz"
    save_poses(lib, path)
    back = load_pose_library(path)
    k = back["qpos"].shape[0]
    assert back["qpos"].shape == (k, 35) and back["qvel"].shape == (k, 32) and 2 <= k <= 4
    cmds = np.unique(back["command"].numpy())
    assert all(np.isclose(c, 0.0) or np.isclose(c, -0.2) for c in cmds)
    assert path.stat().st_size < 1_000_000
    assert pose_library_source(path) is None  # it records no running policy unless told
    save_poses(lib, path, policy={"path": "p", "weights": "abc"}, cfg=cfg)
    assert pose_library_source(path)["policy"] == {"path": "p", "weights": "abc"}
    assert pose_library_source(path)["config"]["commands"] == [0.0, -0.2]
    assert load_pose_library(path).keys() == back.keys()  # the record is not a pose array


def test_dash_warns_of_a_standing_policy_tuned_on_another_runner(policies, tmp_path) -> None:
    """A standing policy records whose pose library it was trained on; the dash warns when it
    catches another running policy, names none when it is the same or nothing is recorded."""
    from cassie_dash.dash.trials import load_policies, stand_tuned_on_other
    from cassie_dash.learn.interface import policy_record

    other = tmp_path / "other"
    Policy(PolicyNet(40, 10, rnn_hidden_dim=8, hidden_dims=(8,))).save(other)
    run, stand = load_policies(policies["run"], policies["stand"])
    assert stand_tuned_on_other(stand, policies["run"]) is None  # nothing recorded
    stand.meta["config"] = {"train": {"extra": {"pose_library_policy": policy_record(other)}}}
    assert stand_tuned_on_other(stand, str(other)) is None
    warning = stand_tuned_on_other(stand, policies["run"])
    assert "pose library was measured on another policy" in warning and str(other) in warning
    assert f"stop states of {policies['run']} first" in warning


def test_pose_library_of_randomized_robots() -> None:
    """`dr`: the same rollouts on randomized robots give other states (same seed, same starts)."""
    cfg = PoseConfig(commands=(0.0,), repeats=2, steps=12, settle_steps=2, every=5, nthread=1)
    nominal, randomized = (
        collect_poses(ZeroPolicy(), cfg),
        collect_poses(ZeroPolicy(), replace(cfg, dr=True)),
    )
    assert nominal["qpos"].shape == randomized["qpos"].shape
    assert not np.allclose(nominal["qpos"], randomized["qpos"], atol=1e-4)
    again = collect_poses(ZeroPolicy(), replace(cfg, dr=True))
    assert np.array_equal(randomized["qpos"], again["qpos"])


def test_stand_task_adds_the_mirrored_library(tmp_path) -> None:
    from cassie_dash.model.mirror import mirror_qpos, mirror_qvel
    from cassie_dash.tasks.stand import StandTask, StandTaskConfig, mirrored_library

    cfg = PoseConfig(commands=(0.0, 0.5), repeats=1, steps=14, settle_steps=2, every=3, nthread=1)
    lib = collect_poses(ZeroPolicy(), cfg)
    lib = {k: torch.as_tensor(v) for k, v in lib.items()}
    k = lib["qpos"].shape[0]
    both = mirrored_library(lib)
    assert both["qpos"].shape == (2 * k, 35) and both["command"].shape == (2 * k,)
    torch.testing.assert_close(mirror_qpos(both["qpos"][k:]), lib["qpos"])  # an involution
    torch.testing.assert_close(mirror_qvel(both["qvel"][k:]), lib["qvel"])
    torch.testing.assert_close(torch.remainder(both["phase"][k:] - lib["phase"], 1.0),
                               torch.full((k,), 0.5))  # fmt: skip
    # a mirrored state is not the state itself: the pelvis y and the legs swap
    assert not torch.allclose(both["qpos"][k:], lib["qpos"])
    for mirror, size in ((True, 2 * k), (False, k)):
        task_cfg = StandTaskConfig(num_envs=2, nthread=1, mirror_library=mirror)
        env = StandTask(task_cfg, library={n: v.clone() for n, v in lib.items()})
        assert env.library["qpos"].shape[0] == size


def test_phases_command_writes_json_and_figures(policies, tmp_path, monkeypatch, capsys) -> None:
    from dataclasses import asdict

    from cassie_dash.dash import phases as P

    from .test_dash_phases import synthetic_gait

    phase, grf, z = synthetic_gait([0.0, 0.37])
    valid = np.ones(phase.shape, dtype=bool)

    def fake_measure(policy, cfg, progress=False):  # synthetic traces instead of a rollout
        est = P.estimate_phases(phase, grf, z, valid, ratio=0.4)
        meta = {"gait": {"speed": 0.0}, "config": asdict(cfg), "fell_worlds": 0}
        return P.GaitPhases(**{**asdict(est), "meta": meta}), P.PhaseTraces(phase, grf, z, valid)

    monkeypatch.setattr(P, "measure_phases", fake_measure)
    out = tmp_path / "ph" / "phases.json"
    argv = ["phases", "--policy", policies["run"], "--out", str(out)]  # the 2.5 Hz stop clock
    assert main([*argv, "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    back = GaitPhases.load(out)
    assert abs(back.start_phase - 0.05) < 0.01 and res["start_phase"] == back.start_phase
    assert back.meta["policy"]["sha256"] == policy_sha256(policies["run"])
    assert "cassie-dash phases --policy" in back.meta["command"]
    assert "--stop-freq 2.5" in back.meta["command"] and back.meta["config"]["stop_freq"] == 2.5
    for name in ("phases_grf.png", "phases_height.png"):
        assert (out.parent / name).stat().st_size > 1000
    from cassie_dash.dash.trials import phases_for

    capsys.readouterr()
    phases_for(policies["run"], out)
    assert "another policy" not in capsys.readouterr().err
    phases_for(policies["stand"], out)  # phases of one policy, run with another: flagged
    assert "was measured on another policy" in capsys.readouterr().err
    assert main([*argv, "--stop-freq", "None"]) == 0  # the schedule's clock, said and replayable
    back = GaitPhases.load(out)
    assert "--stop-freq None" in back.meta["command"] and back.meta["config"]["stop_freq"] is None


def test_video_overlay_and_missing_ffmpeg(monkeypatch) -> None:
    import builtins

    from cassie_dash.analysis import video

    frame = np.zeros((48, 64, 3), dtype=np.uint8)
    drawn = video.overlay(frame, ["time 1.00 s", "speed 2.00 m/s"], 10)
    assert drawn.shape == frame.shape and drawn.any()
    real_import = builtins.__import__

    def no_imageio(name, *a, **k):
        if name == "imageio_ffmpeg":
            raise ImportError(name)
        return real_import(name, *a, **k)

    monkeypatch.setattr(video.shutil, "which", lambda _: None)
    monkeypatch.setattr(builtins, "__import__", no_imageio)
    with pytest.raises(RuntimeError, match="--video needs ffmpeg"):
        video.ensure_ffmpeg()


def test_dash_video_renders_every_recorded_frame(policies, tmp_path) -> None:
    """`dash --video` end to end in a child process (MUJOCO_GL must be set before MuJoCo loads):
    the MP4 decodes to the number of frames the command reports, at 640x480, showing a scene."""
    import os
    import subprocess
    import sys

    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    if not egl_renders():
        pytest.skip("no headless EGL context on this machine")
    out = tmp_path / "video"
    argv = ["dash", "--run-policy", policies["run"], "--stand-policy", policies["stand"]]
    code = "import sys; from cassie_dash.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run(
        [sys.executable, "-c", code, *argv, *SHORT, "--video", "--out", str(out)],
        env=os.environ | {"MUJOCO_GL": "egl"}, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    said = [ln for ln in proc.stdout.splitlines() if ln.startswith("video: ")]
    frames = int(said[0].split()[1])
    # Decoded with imageio-ffmpeg: mediapy 1.2.7's reader passes -vsync, which ffmpeg 9 dropped.
    reader = imageio_ffmpeg.read_frames(str(out / "dash.mp4"))
    meta = next(reader)
    video = np.stack([np.frombuffer(f, np.uint8).reshape(480, 640, 3) for f in reader])
    assert meta["size"] == (640, 480) and meta["fps"] == pytest.approx(20.0)
    assert frames >= 2 and len(video) == frames
    assert video.std() > 10  # a lit scene, not a blank frame
    assert not np.array_equal(video[0], video[-1])  # the robot and the clock move


def test_stop_study_env_overrides_reach_the_env() -> None:
    """A study's `env_overrides` configure its env: randomized robots with the sensor noise off."""
    from cassie_dash.dash.studies import stop_study
    from cassie_dash.tasks.env import NoiseConfig

    cfg = DashConfig(distance=1.0, stand_s=0.1, accel_s=0.1, max_race_s=0.1, decel_s=0.1)
    ph = GaitPhases(start_phase=0.05, apex_phase=(0.8, 0.8))
    noise_off = {"noise": NoiseConfig(enabled=False)}
    rows, _, env = stop_study(
        ZeroPolicy(), ZeroPolicy(), ph, cfg, trials=1, dr=True, nthread=1, env_overrides=noise_off
    )
    assert env.cfg.randomization.enabled and not env.cfg.noise.enabled
    assert [r["trials"] for r in rows] == [1, 1, 1]
    _, _, noisy = stop_study(ZeroPolicy(), ZeroPolicy(), ph, cfg, trials=1, dr=True, nthread=1)
    assert noisy.cfg.noise.enabled


def test_the_shipped_standing_policy_names_the_shipped_runner() -> None:
    """policies/stand records the running policy whose stop states it was tuned on: the
    shipped pair dashes without a warning, another running policy with it gets one."""
    from cassie_dash.dash.trials import stand_tuned_on_other

    root = Path(__file__).resolve().parents[1] / "policies"
    stand = Policy.load(root / "stand")
    assert stand_tuned_on_other(stand, root / "run") is None
    other = root / "campaign" / "scratch" / "w128_s1.pt"
    assert "another policy (policies/run)" in stand_tuned_on_other(stand, other)


def test_best_speed_reads_a_shipped_evaluation(tmp_path) -> None:
    """The highest command held without a fall within 0.2 m/s; a policy.pt finds its folder's
    meta.json; a checkpoint or a policy that holds nothing is refused, not run at 1 m/s."""
    from cassie_dash.commands.dash import best_speed

    rows = [
        {"command": 0.0, "fell_fraction": 0.0, "error": 0.01},
        {"command": 3.0, "fell_fraction": 0.0, "error": 0.1},
        {"command": 4.0, "fell_fraction": 0.0, "error": 0.15},
        {"command": 5.0, "fell_fraction": 0.0, "error": 0.6},
    ]
    (tmp_path / "meta.json").write_text(json.dumps({"eval": {"speeds": rows}}))
    (tmp_path / "policy.pt").write_bytes(b"")
    assert best_speed(str(tmp_path)) == 4.0 == best_speed(str(tmp_path / "policy.pt"))
    (tmp_path / "model_5.pt").write_bytes(b"")
    with pytest.raises(ValueError, match="model_5.pt is a training checkpoint"):
        best_speed(str(tmp_path / "model_5.pt"))
    (tmp_path / "meta.json").write_text(json.dumps({"eval": {"speeds": rows[:1]}}))
    with pytest.raises(ValueError, match="holds no speed > 0 within 0.2 m/s"):
        best_speed(str(tmp_path))


def test_a_dash_flag_is_refused_only_beside_the_study_that_drops_it() -> None:
    """Without a study, `--speed` and `--stop` at any value are the dash's own settings."""
    from dataclasses import replace

    from cassie_dash.commands.dash import DashArgs, _refuse_unused

    args = DashArgs()
    cfg = replace(args.dash, speed=5.0, stop="apex-neg")
    _refuse_unused(args, cfg, ["--speed", "5", "--stop", "apex-neg"])  # a plain dash: no error
    with pytest.raises(ValueError, match="--speed 5 with --study-speed"):
        _refuse_unused(replace(args, study_speed=(3.0,)), cfg, ["--speed", "5"])
