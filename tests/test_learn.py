"""Training-loop tests on a tiny mirror-symmetric toy env (no dependency on the real task)."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from cassie_dash.learn.bench import bench_train
from cassie_dash.learn.checkpoint import load_checkpoint
from cassie_dash.learn.config import PPOConfig, TrainConfig, to_rsl_rl
from cassie_dash.learn.export import OnnxPolicy
from cassie_dash.learn.metrics import EpisodeStats
from cassie_dash.learn.policy import Policy, export_policy
from cassie_dash.learn.runner import Runner


@dataclass
class ReachCfg:
    """Toy env config."""

    num_envs: int = 8
    act_dim: int = 2
    obs_dim: int = 4
    max_episode_length: int = 16
    dt: float = 0.1
    seed: int = 0


class ReachEnv(VecEnv):
    """Batched point mass steering towards a random target.

    Observation feature ``i`` is an odd function of coordinate ``i % act_dim`` (error, velocity,
    then sin(k * error)), so mirroring = negating odd coordinates in obs and actions (y -> -y).
    """

    def __init__(self, cfg: ReachCfg | None = None, on_step: Callable[[int], None] | None = None):
        self.cfg = cfg or ReachCfg()
        self.num_envs = self.cfg.num_envs
        self.num_actions = self.cfg.act_dim
        self.max_episode_length = self.cfg.max_episode_length
        self.device = "cpu"
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.gen = torch.Generator().manual_seed(self.cfg.seed)
        self.on_step = on_step
        self.steps = 0
        a = self.cfg.act_dim
        self.pos = torch.zeros(self.num_envs, a)
        self.vel = torch.zeros(self.num_envs, a)
        self.target = torch.zeros(self.num_envs, a)
        coord = torch.arange(self.cfg.obs_dim) % a
        self.obs_sign = torch.where(coord % 2 == 1, -1.0, 1.0)
        self.act_sign = torch.where(torch.arange(a) % 2 == 1, -1.0, 1.0)
        self._reset(torch.ones(self.num_envs, dtype=torch.bool))

    def _reset(self, mask: torch.Tensor) -> None:
        n = int(mask.sum())
        self.pos[mask] = 0.0
        self.vel[mask] = 0.0
        self.target[mask] = torch.rand(n, self.num_actions, generator=self.gen) * 2 - 1
        self.episode_length_buf[mask] = 0

    def _policy_obs(self) -> torch.Tensor:
        err = self.pos - self.target
        feats = [err, self.vel]
        k = 1
        while sum(f.shape[1] for f in feats) < self.cfg.obs_dim:
            feats.append(torch.sin(k * err))
            k += 1
        return torch.cat(feats, dim=1)[:, : self.cfg.obs_dim]

    def get_observations(self) -> TensorDict:
        policy = self._policy_obs()
        phase = (self.episode_length_buf.float() / self.max_episode_length).unsqueeze(1)
        critic = torch.cat([policy, self.target, phase], dim=1)
        return TensorDict({"policy": policy, "critic": critic}, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        self.steps += 1
        if self.on_step is not None:
            self.on_step(self.steps)
        a = actions.clamp(-1.0, 1.0)
        self.vel = 0.8 * self.vel + self.cfg.dt * 5.0 * a
        self.pos = self.pos + self.cfg.dt * self.vel
        dist = (self.pos - self.target).norm(dim=1)
        reward = 1.0 - dist - 0.01 * a.square().sum(dim=1)
        self.episode_length_buf += 1
        fell = dist > 2.5
        time_out = self.episode_length_buf >= self.max_episode_length
        dones = fell | time_out
        extras = {
            "time_outs": time_out,
            "log": {
                "/metrics/speed_error": self.vel.norm(dim=1).mean(),
                "/metrics/fall_rate": float(fell.float().mean()),
                "/reward/dist": -dist,
            },
        }
        self._reset(dones)
        return self.get_observations(), reward, dones, extras

    def mirror_obs(self, group: str, obs: torch.Tensor) -> torch.Tensor:
        assert group == "policy"
        return obs * self.obs_sign.to(obs.device)

    def mirror_actions(self, actions: torch.Tensor) -> torch.Tensor:
        return actions * self.act_sign.to(actions.device)


def small_ppo(**kw) -> PPOConfig:
    base = dict(
        actor_rnn_hidden_dim=16,
        actor_hidden_dims=(32,),
        critic_rnn_hidden_dim=16,
        critic_hidden_dims=(32,),
        init_std=0.5,
        num_steps_per_env=8,
        num_learning_epochs=2,
        num_mini_batches=2,
        save_interval=2,
        seed=3,
    )
    return PPOConfig(**(base | kw))


def train_cfg(out: Path, samples: int, **kw) -> TrainConfig:
    return TrainConfig(num_envs=8, samples=samples, out_dir=str(out), progress=False, **kw)


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


LAYOUT = [("err", 2), ("vel", 2)]


def test_rsl_rl_config_mapping() -> None:
    d = to_rsl_rl(PPOConfig())
    assert d["actor"]["class_name"] == "rsl_rl.models:RNNModel"
    assert d["actor"]["rnn_type"] == "lstm" and d["actor"]["rnn_hidden_dim"] == 128
    assert d["actor"]["distribution_cfg"]["init_std"] == pytest.approx(0.13)
    assert d["algorithm"]["class_name"].endswith(":MirrorPPO")
    assert d["algorithm"]["symmetry_cfg"] is None
    assert d["obs_groups"] == {"actor": ["policy"], "critic": ["critic"]}
    json.dumps(d)  # stored as JSON in checkpoints
    with pytest.raises(ValueError, match="must divide"):
        PPOConfig(num_mini_batches=3).validate(64)


@pytest.mark.parametrize(
    ("kw", "msg"),
    [
        ({"learning_rate": -1.0}, r"learning_rate=-1.0: allowed range \(0.0, 1.0\]"),
        ({"learning_rate": float("nan")}, "learning_rate=nan"),
        ({"gamma": 1.5}, r"gamma=1.5: allowed range \(0.0, 1.0\]"),
        ({"lam": -0.1}, r"lam=-0.1: allowed range \[0.0, 1.0\]"),
        ({"std_range": (0.5, 0.1)}, r"std_range=\(0.5, 0.1\): need 0 < min <= max"),
        ({"num_learning_epochs": 0}, r"num_learning_epochs=0: allowed range \[1, 1000\]"),
        ({"optimizer": "foo"}, "optimizer='foo'"),
        ({"mirror_coef": -1.0}, "mirror_coef=-1.0"),
        ({"critic_rnn_num_layers": 0}, r"critic_rnn_num_layers=0: allowed range \[1, 2\]"),
        ({"actor_hidden_dims": (128, 0)}, r"actor_hidden_dims=\(128, 0\): each layer in \[1"),
        ({"critic_hidden_dims": ()}, r"critic_hidden_dims=\(\): .*, 1 layer or more"),
    ],
)
def test_ppo_config_rejects_bad_values(kw: dict, msg: str) -> None:
    """A bad PPO setting fails on construction, naming the value and its allowed range."""
    with pytest.raises(ValueError, match=msg):
        PPOConfig(**kw)


def test_train_checkpoint_resume(tmp_path: Path) -> None:
    ppo = small_ppo()
    per_it = 8 * ppo.num_steps_per_env
    env = ReachEnv()
    env.task_state = lambda: {"level": 7}  # the task's progress (RunTask: its curriculum)
    runner = Runner(env, ppo, train_cfg(tmp_path, 3 * per_it), obs_layout=LAYOUT)
    summary = runner.learn()
    assert summary["iteration"] == 3 and summary["samples"] == 3 * per_it
    assert not summary["interrupted"]

    rows = read_csv(tmp_path / "metrics.csv")
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3]
    for r in rows:
        for k in ("loss_value", "loss_surrogate", "loss_entropy", "loss_mirror", "speed_error"):
            assert math.isfinite(float(r[k])), k
        assert float(r["fall_rate"]) >= 0.0
    assert (tmp_path / "model_000002.pt").is_file() and (tmp_path / "model_000003.pt").is_file()
    latest = tmp_path / "latest.pt"
    assert latest.resolve().name == "model_000003.pt"
    assert any((tmp_path / "tb").iterdir())

    ckpt = load_checkpoint(latest)
    assert torch.equal(ckpt["rng"]["torch"], torch.get_rng_state())
    assert torch.equal(ckpt["env_rng"], runner.env.gen.get_state())
    fresh = ReachEnv()
    restored: dict = {}
    fresh.load_task_state = restored.update
    assert not torch.equal(fresh.gen.get_state(), ckpt["env_rng"])
    resumed = Runner(fresh, ppo, train_cfg(tmp_path, 4 * per_it, resume=str(latest)))
    assert restored == {"level": 7}
    # Adam's moments and step counts, and the episode windows the progress line reports
    opt_then, opt_now = ckpt["optimizer_state_dict"]["state"], resumed.alg.optimizer.state_dict()
    assert opt_then and opt_then.keys() == opt_now["state"].keys()
    for i, slot in opt_then.items():
        for name, value in slot.items():
            assert torch.equal(opt_now["state"][i][name], value), (i, name)
    assert resumed.stats.state_dict() == runner.stats.state_dict() == ckpt["episode_stats"]
    assert len(ckpt["episode_stats"]["lengths"]) > 0
    # the env's stream goes on where the run was, not from the seed's first draws again
    assert torch.equal(fresh.gen.get_state(), ckpt["env_rng"])
    assert resumed.iteration == 3 and resumed.samples == 3 * per_it
    assert resumed.wall_s == pytest.approx(summary["wall_s"])
    for key, value in ckpt["actor_state_dict"].items():
        assert torch.equal(resumed.alg.get_policy().state_dict()[key], value), key
        assert torch.equal(runner.alg.get_policy().state_dict()[key], value), key
    for key, value in ckpt["critic_state_dict"].items():
        assert torch.equal(resumed.alg.critic.state_dict()[key], value), key
    assert resumed.alg.learning_rate == pytest.approx(runner.alg.learning_rate)
    assert torch.equal(torch.get_rng_state(), ckpt["rng"]["torch"])

    summary = resumed.learn()
    assert summary["iteration"] == 4
    rows = read_csv(tmp_path / "metrics.csv")
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3, 4]
    assert latest.resolve().name == "model_000004.pt"

    with pytest.raises(FileExistsError):
        Runner(ReachEnv(), ppo, train_cfg(tmp_path, per_it)).learn()


def test_the_mirror_loss_enters_the_ppo_loss_with_its_weight(tmp_path: Path) -> None:
    """rsl-rl adds `mirror_loss_coeff * loss` when `use_mirror_loss`: the hook carries the
    configured weight; weight 0 attaches no hook."""
    for coef in (0.0, 0.5):
        ppo = small_ppo(mirror_coef=coef)
        runner = Runner(ReachEnv(), ppo, train_cfg(tmp_path / str(coef), 64))
        hook = runner.alg.symmetry
        if coef == 0.0:
            assert hook is None
        else:
            assert hook.use_mirror_loss and hook.mirror_loss_coeff == coef


def test_a_resume_rewrites_an_older_metrics_csv_under_todays_header(tmp_path: Path) -> None:
    """A run folder from before a column was added: its rows keep their values, the new
    columns come blank, and rows past the checkpoint's iteration are dropped."""
    from cassie_dash.learn.metrics import CSV_COLUMNS, truncate_csv

    path = tmp_path / "metrics.csv"
    path.write_text("iteration,samples,mean_reward\n1,10,0.5\n2,20,0.75\n3,30,0.8\n")
    truncate_csv(path, 2)
    rows = read_csv(path)
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 2
    assert [(r["iteration"], r["samples"], r["mean_reward"]) for r in rows] == [
        ("1", "10", "0.5"),
        ("2", "20", "0.75"),
    ]
    assert rows[0]["curriculum_score"] == "" and rows[1]["diverged"] == ""


def test_corrupt_checkpoint_is_a_clear_error(tmp_path: Path) -> None:
    ppo = small_ppo()
    runner = Runner(ReachEnv(), ppo, train_cfg(tmp_path / "run", 8 * ppo.num_steps_per_env))
    path = runner.save(tmp_path / "good.pt")
    data = path.read_bytes()
    bad = tmp_path / "truncated.pt"
    bad.write_bytes(data[: len(data) // 2])
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    for p in (bad, junk):
        with pytest.raises(ValueError, match=p.name):
            load_checkpoint(p)
        with pytest.raises(ValueError, match=p.name):
            Runner(ReachEnv(), ppo, train_cfg(tmp_path / "r2", 64, resume=str(p)))
        with pytest.raises(ValueError, match=p.name):
            Policy.load(p)
    torch.save({"format": "cassie_dash.checkpoint/1"}, tmp_path / "partial.pt")
    with pytest.raises(ValueError, match="missing keys"):
        load_checkpoint(tmp_path / "partial.pt")
    other = torch.load(path, weights_only=True) | {"format": "someone_else/7"}
    torch.save(other, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="has format 'someone_else/7', want 'cassie_dash"):
        load_checkpoint(tmp_path / "other.pt")
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(ValueError, match="does not hold a dict"):
        load_checkpoint(tmp_path / "list.pt")


def test_sigterm_saves_and_exits(tmp_path: Path) -> None:
    ppo = small_ppo(save_interval=100)
    steps = ppo.num_steps_per_env

    def kill_mid_rollout(step: int) -> None:
        if step == 2 * steps + 3:  # in the 3rd rollout
            os.kill(os.getpid(), signal.SIGTERM)

    runner = Runner(ReachEnv(on_step=kill_mid_rollout), ppo, train_cfg(tmp_path, 10**9))
    summary = runner.learn()
    assert summary["interrupted"] and summary["signal"] == "SIGTERM"
    assert summary["iteration"] == 2
    assert load_checkpoint(tmp_path / "latest.pt")["iteration"] == 2
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_stop_before_learn_is_honoured_and_cleared(tmp_path: Path) -> None:
    """A stop asked for before learn() (a time budget that ran out during set-up) saves and
    returns at once; the next learn() call trains again."""
    ppo = small_ppo()
    runner = Runner(ReachEnv(), ppo, train_cfg(tmp_path, 10**9))
    runner.request_stop(reason="budget")
    out = runner.learn()
    assert out["interrupted"] and out["iteration"] == 0 and (tmp_path / "latest.pt").exists()
    out = runner.learn(samples=8 * ppo.num_steps_per_env)
    assert not out["interrupted"] and out["iteration"] == 1


def test_model_summary_is_replaced_by_a_rename(tmp_path: Path) -> None:
    """model.txt is written to a temp file and renamed over the old one, not rewritten in place
    (a reader or a crash never sees it half-written): another link to the old file keeps its
    text. No iteration runs (a stop asked for before learn())."""
    out = tmp_path / "run"
    out.mkdir()
    (tmp_path / "old.txt").write_text("old summary")
    os.link(tmp_path / "old.txt", out / "model.txt")
    runner = Runner(ReachEnv(), small_ppo(), train_cfg(out, 10**9))
    runner.request_stop(reason="budget")
    assert runner.learn()["iteration"] == 0
    assert (tmp_path / "old.txt").read_text() == "old summary"
    assert (out / "model.txt").read_text() == runner.model_summary
    assert not list(out.glob(".model.txt.*"))  # no temp file left behind


def test_export_policy_folder(tmp_path: Path) -> None:
    ppo = small_ppo(actor_rnn_hidden_dim=128, actor_hidden_dims=(128, 128))
    runner = Runner(ReachEnv(), ppo, train_cfg(tmp_path / "run", 8 * ppo.num_steps_per_env))
    runner.learn()
    ckpt = tmp_path / "run" / "latest.pt"
    out = export_policy(ckpt, tmp_path / "pol", LAYOUT, {"note": "toy"})
    assert (out / "policy.pt").stat().st_size < 2 * 1024 * 1024
    assert (out / "policy.onnx").is_file()
    assert sorted(p.name for p in out.iterdir()) == ["meta.json", "policy.onnx", "policy.pt"]
    export_policy(ckpt, out, LAYOUT, onnx=False)  # a re-export without ONNX drops the old one
    assert sorted(p.name for p in out.iterdir()) == ["meta.json", "policy.pt"]
    out = export_policy(ckpt, out, LAYOUT, {"note": "toy"})
    meta = json.loads((out / "meta.json").read_text())
    assert meta["obs_layout"] == [{"name": "err", "dim": 2}, {"name": "vel", "dim": 2}]
    assert meta["action_dim"] == 2 and meta["samples"] == runner.samples and meta["note"] == "toy"
    assert "eval" in meta and "git_commit" in meta and meta["config"]["ppo"]["seed"] == 3

    obs = torch.randn(5, 16, 4, generator=torch.Generator().manual_seed(1))
    a, b = Policy.load(out), Policy.load(ckpt)
    for t in range(16):
        torch.testing.assert_close(a.act(obs[:, t]), b.act(obs[:, t]), rtol=0, atol=0)
    # eager Policy == rsl_rl actor in deterministic mode
    actor = runner.alg.get_policy().eval()
    actor.reset()
    c = Policy.load(out)
    with torch.inference_mode():
        for t in range(16):
            ref = actor(TensorDict({"policy": obs[:, t]}, batch_size=[5]))
            torch.testing.assert_close(c.act(obs[:, t]), ref, rtol=1e-5, atol=1e-6)

    # ONNX (normalizer folded) == eager, with the trained normalizer statistics
    onnx_policy, d = OnnxPolicy(out / "policy.onnx"), Policy.load(out)
    for t in range(16):
        np.testing.assert_allclose(onnx_policy.act(obs[:, t].numpy()), d.act(obs[:, t]), atol=1e-5)

    with pytest.raises(ValueError, match="takes 4 observations"):
        Policy.load(out, obs_dim=5)
    with pytest.raises(ValueError, match="sums to 3"):
        export_policy(ckpt, tmp_path / "bad", [("err", 2), ("vel", 1)], onnx=False)
    meta["obs_layout"] = [{"name": "err", "dim": 3}]
    meta["obs_dim"] = 3
    (out / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="obs_dim=3"):
        Policy.load(out)
    with pytest.raises(ValueError, match=r"shape \(N, 4\)"):
        a.act(torch.zeros(5, 3))


def test_bench_train_reports_rates() -> None:
    ppo = small_ppo()
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        out = bench_train(lambda: ReachEnv(), ppo, iterations=1)
        assert torch.get_num_threads() == 2  # the collection's 1 thread does not leak out
    finally:
        torch.set_num_threads(before)
    for key in ("train_samples_per_s", "env_policy_samples_per_s", "env_random_samples_per_s"):
        assert out[key] > 0
    assert out["train_update_s"] > 0 and out["train_env_step_s"] > 0


def test_bench_train_times_collection_threads_side_by_side() -> None:
    from cassie_dash.learn.bench import bench_ticks

    ticks = []
    out = bench_train(
        lambda: ReachEnv(), small_ppo(), iterations=2, ab_collect_threads=True,
        tick=lambda: ticks.append(1),
    )  # fmt: skip
    assert len(ticks) == bench_ticks(2, 1, True) == 1 + 6 + 4  # the bar's total, reached
    assert out["collect_1_thread_iteration_s"] > 0
    assert out["collect_update_threads_iteration_s"] > 0
    assert out["collect_1_thread_speedup"] == pytest.approx(
        out["collect_update_threads_iteration_s"] / out["collect_1_thread_iteration_s"]
    )


@pytest.mark.parametrize(("collect", "want"), [(1, 1), (0, 2)])
def test_collection_runs_on_its_own_torch_threads(tmp_path: Path, collect: int, want: int) -> None:
    """`collect_threads` holds while the rollout is collected; the update gets `num_threads`
    back (and keeps it after the iteration)."""
    env = ReachEnv()
    seen: dict[str, int] = {}
    step = env.step

    def spy(actions):
        seen["collect"] = torch.get_num_threads()
        return step(actions)

    env.step = spy  # type: ignore[method-assign]
    cfg = train_cfg(tmp_path, 10**6, num_threads=2, collect_threads=collect)
    runner = Runner(env, small_ppo(), cfg)
    update = runner.alg.update

    def spy_update(*a, **k):
        seen["update"] = torch.get_num_threads()
        return update(*a, **k)

    runner.alg.update = spy_update  # type: ignore[method-assign]
    before = torch.get_num_threads()
    try:
        runner.train_iteration()
        assert seen == {"collect": want, "update": 2}
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_std_parameter_is_projected_into_its_range(tmp_path: Path) -> None:
    # rsl_rl clamps the std in the forward pass only: a parameter below the floor would get
    # no gradient and stay frozen; the update projects it back onto the bound
    ppo = small_ppo(init_std=0.05, std_range=(0.2, 1.0))
    runner = Runner(ReachEnv(), ppo, train_cfg(tmp_path, ppo.num_steps_per_env * 8))
    d = runner.alg.get_policy().distribution
    assert (d.std_param < 0.2).all()  # built below the floor
    runner.learn()
    assert ((d.std_param >= 0.2 - 1e-7) & (d.std_param <= 1.0)).all()


def test_episode_metrics_weigh_each_episode_once() -> None:
    # per-episode values arrive as vectors of the episodes that ended on a step; one fall on
    # one step and 20 time-outs on the next is 1 fall in 21 episodes, not half
    stats = EpisodeStats(4, "cpu")
    zeros = torch.zeros(4)

    def step(log: dict) -> None:
        stats.step(zeros, zeros, {"log": log})

    step({"/metrics/curriculum_top_fell": torch.ones(1), "/metrics/fall_rate": torch.tensor(0.5)})
    step({"/metrics/curriculum_top_fell": torch.zeros(20), "/metrics/fall_rate": 0.0})
    step({"/metrics/fall_rate": torch.tensor(math.nan), "/metrics/x": torch.tensor([math.inf])})
    log = stats.pop_log()
    assert log["/metrics/curriculum_top_fell"] == pytest.approx(1 / 21)
    assert log["/metrics/fall_rate"] == pytest.approx(0.25)  # per-step values: once a step
    assert "/metrics/x" not in log  # nothing finite logged
    assert stats.pop_log() == {}


def test_an_update_that_leaves_a_weight_non_finite_stops_before_it_is_saved(
    tmp_path: Path,
) -> None:
    # the env zeroes NaN actions, so a NaN policy would otherwise run (and be saved) silently
    ppo = small_ppo()  # saves every 2 iterations
    runner = Runner(ReachEnv(), ppo, train_cfg(tmp_path, 6 * 8 * ppo.num_steps_per_env))
    update, calls = runner.alg.update, []

    def poisoned() -> dict:
        losses = update()
        calls.append(1)
        if len(calls) == 3:
            with torch.no_grad():
                next(runner.alg.critic.parameters()).fill_(math.nan)
        return losses

    runner.alg.update = poisoned
    with pytest.raises(FloatingPointError, match=r"iteration 3: .*critic parameter .*model_000002"):
        runner.learn()
    ckpt = load_checkpoint(tmp_path / "latest.pt")
    assert ckpt["iteration"] == 2
    assert all(torch.isfinite(v).all() for v in ckpt["critic_state_dict"].values())
    assert [int(r["iteration"]) for r in read_csv(tmp_path / "metrics.csv")] == [1, 2]


def test_the_progress_eta_is_never_negative() -> None:
    """The last iteration overshoots the sample budget by up to one rollout: ETA 0, not -1 day."""
    from cassie_dash.learn.runner import _progress_fields

    row = {"iteration": 7, "samples": 20_160, "mean_reward": 1.0, "mean_episode_length": 9.0}
    assert _progress_fields(row, 59.0, 20_000)["rate"] == "59 samples/s  ETA 0:00:00"
    assert _progress_fields(row, 10.0, 20_260)["rate"] == "10 samples/s  ETA 0:00:10"
