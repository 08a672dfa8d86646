"""Training runner around rsl_rl 5.5.1's PPO (own loop over ``act / process_env_step / update``).

Adds what ``OnPolicyRunner`` lacks for long CPU runs: a sample budget with a rich progress bar,
``metrics.csv`` + TensorBoard, atomic pickle-free checkpoints (``latest.pt``), exact resume
(iterations, samples, wall-clock, RNG states, metrics appended) and SIGINT/SIGTERM handling.

The env's worlds are not checkpointed: a resumed run starts from fresh env state and zero LSTM
states. Its random stream is (an env whose ``gen`` is a ``torch.Generator``: commands, resets,
noise, randomization), so a resume draws on where the run was, not the seed's first draws
again; and its progress (``task_state()``: the speed curriculum).
"""

from __future__ import annotations

import contextlib
import copy
import datetime
import io
import json
import math
import signal
import warnings
from pathlib import Path
from time import perf_counter
from typing import Any

import torch
from rich.progress import BarColumn, Progress, TextColumn
from rsl_rl.env import VecEnv
from rsl_rl.utils import check_nan
from tensordict import TensorDict

from cassie_dash.io import atomic_write_text
from cassie_dash.learn.checkpoint import (
    CHECKPOINT_FORMAT,
    LATEST,
    atomic_save,
    checkpoint_name,
    load_checkpoint,
    rng_state,
    set_rng_state,
    update_latest,
)
from cassie_dash.learn.config import PPOConfig, TrainConfig, config_to_dict, to_rsl_rl
from cassie_dash.learn.metrics import (
    EXTRA_KEYS,
    FALL_RATE_KEY,
    SPEED_ERROR_KEY,
    EpisodeStats,
    MetricsLogger,
    tb_tag,
)
from cassie_dash.learn.mirror_ppo import MirrorPPO
from cassie_dash.learn.policy import ObsLayout, git_commit, normalize_layout
from cassie_dash.learn.process import seed_everything, stop_on_signals


class Runner:
    """PPO training loop with budget, logging, checkpoints and resume."""

    def __init__(
        self,
        env: VecEnv,
        ppo: PPOConfig | None = None,
        train: TrainConfig | None = None,
        obs_layout: ObsLayout | None = None,
    ) -> None:
        """Build the algorithm for ``env``; resumes if ``train.resume`` is set.

        Args:
            env: rsl_rl ``VecEnv`` (with ``mirror_obs``/``mirror_actions`` if ``mirror_coef > 0``).
            ppo: Algorithm config.
            train: Run config.
            obs_layout: Names/dims of the actor observation, stored in checkpoints.
        """
        self.env = env
        self.ppo_cfg = ppo or PPOConfig()
        self.train_cfg = train or TrainConfig(num_envs=env.num_envs)
        self.ppo_cfg.validate(env.num_envs)
        if self.train_cfg.num_envs != env.num_envs:
            raise ValueError(
                f"TrainConfig.num_envs={self.train_cfg.num_envs}, env has {env.num_envs}"
            )
        self.device = self.train_cfg.device
        if self.train_cfg.num_threads > 0:
            torch.set_num_threads(self.train_cfg.num_threads)
        self._update_threads = torch.get_num_threads()
        seed_everything(self.ppo_cfg.seed)

        self.rsl_cfg = to_rsl_rl(self.ppo_cfg)
        self.rsl_cfg["check_for_nan"] = self.train_cfg.check_for_nan
        obs = env.get_observations().to(self.device)
        log = io.StringIO()
        with contextlib.redirect_stdout(log), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.alg = MirrorPPO.construct_algorithm(
                obs, env, copy.deepcopy(self.rsl_cfg), self.device
            )
        self.model_summary = log.getvalue()
        actor, critic = self.alg.get_policy(), self.alg.critic
        self.obs_dims = {"actor": int(actor.obs_dim), "critic": int(critic.obs_dim)}
        self.obs_layout = _resolve_layout(env, obs_layout, actor.obs_dim)
        self.git_commit = git_commit()

        self.iteration = 0
        self.samples = 0
        self.wall_s = 0.0
        self.stats = EpisodeStats(env.num_envs, self.device)
        self.out_dir = Path(self.train_cfg.out_dir)
        self.last_checkpoint: Path | None = None
        self._saved_iteration = -1
        self._resumed = False
        self._obs: TensorDict | None = obs
        self._stop: int | None = None
        self._stop_reason: str | None = None
        self._started = False  # learn() has run: the out dir holds this runner's run
        if self.train_cfg.resume:
            self.resume(self.train_cfg.resume)

    @property
    def samples_per_iteration(self) -> int:
        """Env steps summed over worlds per iteration."""
        return self.env.num_envs * self.ppo_cfg.num_steps_per_env

    # --- one iteration -------------------------------------------------------------------
    def request_stop(self, signum: int = signal.SIGINT, reason: str | None = None) -> None:
        """Ask the loop to save and return at the next env step; `reason` is what the log says
        stopped it (default: the signal's name)."""
        self._stop, self._stop_reason = signum, reason

    def train_iteration(self) -> dict[str, float] | None:
        """Collect one rollout and update; None if a stop request cut the rollout short."""
        alg, env, dev = self.alg, self.env, self.device
        obs = self._obs if self._obs is not None else env.get_observations().to(dev)
        nan_check = self.train_cfg.check_for_nan
        t0 = perf_counter()
        env_s = 0.0
        if self.train_cfg.collect_threads > 0:
            torch.set_num_threads(self.train_cfg.collect_threads)
        with torch.inference_mode():
            for _ in range(self.ppo_cfg.num_steps_per_env):
                actions = alg.act(obs)
                te = perf_counter()
                obs, rewards, dones, extras = env.step(actions.to(env.device))
                env_s += perf_counter() - te
                if nan_check:
                    check_nan(obs, rewards, dones)
                obs, rewards, dones = obs.to(dev), rewards.to(dev), dones.to(dev)
                alg.process_env_step(obs, rewards, dones, extras)
                self.stats.step(rewards, dones, extras)
                if self._stop is not None:  # drop the partial rollout
                    alg.storage.clear()
                    alg.transition.clear()
                    self._obs = obs
                    torch.set_num_threads(self._update_threads)
                    return None
            t1 = perf_counter()
            alg.compute_returns(obs)
        torch.set_num_threads(self._update_threads)
        losses = alg.update()
        if nan_check and (bad := alg.nonfinite(losses)) is not None:
            raise FloatingPointError(
                f"iteration {self.iteration + 1}: the PPO update left {bad} non-finite; nothing "
                f"was saved from it (last checkpoint: {self.last_checkpoint}); resume from there, "
                "e.g. with a lower --ppo.learning-rate"
            )
        t2 = perf_counter()
        self._obs = obs
        self.iteration += 1
        self.samples += self.samples_per_iteration
        out = {
            "collect_s": t1 - t0,
            "env_s": env_s,
            "policy_s": t1 - t0 - env_s,
            "update_s": t2 - t1,
        }
        return out | {f"loss_{k}": float(v) for k, v in losses.items()}

    def action_std(self) -> float:
        """Mean std of the Gaussian action distribution."""
        d = self.alg.get_policy().distribution
        std = d.std_param if d.std_type == "scalar" else d.log_std_param.exp()  # type: ignore[union-attr]
        return float(std.detach().clamp(*d.std_range).mean())  # type: ignore[union-attr]

    # --- training loop -------------------------------------------------------------------
    def learn(self, samples: int | None = None) -> dict[str, Any]:
        """Train until ``samples`` (default ``train.samples``) total samples; returns a summary."""
        budget = int(self.train_cfg.samples if samples is None else samples)
        self._check_out_dir()
        self._started = True
        logger = MetricsLogger(self.out_dir, self.iteration)
        atomic_write_text(self.out_dir / "model.txt", self.model_summary)
        self.alg.train_mode()  # a stop asked for before this call is honoured at once
        if self.train_cfg.init_at_random_ep_len and self.iteration == 0 and not self._resumed:
            self._randomize_episode_lengths()
        wall0, t0, samples0 = self.wall_s, perf_counter(), self.samples
        rate = math.nan
        progress = Progress(
            TextColumn("[bold]train"),
            BarColumn(),
            TextColumn("{task.completed:,.0f}/{task.total:,.0f}"),
            TextColumn("{task.fields[rate]}"),
            TextColumn("{task.fields[info]}"),
            disable=not self.train_cfg.progress,
            transient=False,
        )
        try:
            with stop_on_signals(self.request_stop), progress:
                task = progress.add_task(
                    "train", total=budget, completed=self.samples, rate="", info=""
                )
                while self.samples < budget and self._stop is None:
                    timing = self.train_iteration()
                    self.wall_s = wall0 + perf_counter() - t0
                    if timing is None:
                        break
                    row = self._log(logger, timing)
                    it_rate = self.samples_per_iteration / (
                        timing["collect_s"] + timing["update_s"]
                    )
                    rate = it_rate if math.isnan(rate) else 0.8 * rate + 0.2 * it_rate
                    progress.update(
                        task, completed=self.samples, **_progress_fields(row, rate, budget)
                    )
                    if self.iteration % self.ppo_cfg.save_interval == 0:
                        self.save()
                if self.last_checkpoint is None or self._saved_iteration != self.iteration:
                    self.save()
                if self._stop is not None:
                    name = self._stop_reason or signal.Signals(self._stop).name
                    progress.console.print(f"{name}: saved {self.last_checkpoint}, exiting")
        finally:
            logger.close()
        summary = {
            "iteration": self.iteration,
            "samples": self.samples,
            "wall_s": self.wall_s,
            "samples_per_s": (self.samples - samples0) / max(self.wall_s - wall0, 1e-9),
            "mean_reward": self.stats.mean_return,
            "mean_episode_length": self.stats.mean_length,
            "checkpoint": str(self.last_checkpoint),
            "interrupted": self._stop is not None,
            "signal": signal.Signals(self._stop).name if self._stop is not None else None,
        }
        self._stop = self._stop_reason = None  # the next learn() call starts clean
        return summary

    def _randomize_episode_lengths(self) -> None:
        buf = self.env.episode_length_buf
        gen = torch.Generator(device=buf.device).manual_seed(self.ppo_cfg.seed + 1)
        high = int(torch.as_tensor(self.env.max_episode_length).max())
        buf.copy_(torch.randint(0, high, buf.shape, generator=gen, device=buf.device))

    def _check_out_dir(self) -> None:
        """Refuse to start a fresh run over an existing one unless ``overwrite`` (this runner's
        own run, from an earlier learn() call, goes on)."""
        if self._resumed or self.train_cfg.overwrite or self._started:
            return
        if (self.out_dir / LATEST).exists() or (self.out_dir / "metrics.csv").exists():
            raise FileExistsError(
                f"{self.out_dir} already holds a run; resume it, use another out_dir or overwrite"
            )

    def _log(self, logger: MetricsLogger, timing: dict[str, float]) -> dict[str, Any]:
        env_log = self.stats.pop_log()
        it_s = timing["collect_s"] + timing["update_s"]
        row: dict[str, Any] = {
            "iteration": self.iteration,
            "samples": self.samples,
            "wall_s": self.wall_s,
            "mean_reward": self.stats.mean_return,
            "mean_episode_length": self.stats.mean_length,
            "fall_rate": env_log.get(FALL_RATE_KEY),
            "speed_error": env_log.get(SPEED_ERROR_KEY),
            **{col: env_log.get(key) for col, key in EXTRA_KEYS.items()},
            "learning_rate": float(self.alg.learning_rate),
            "action_std": self.action_std(),
            "samples_per_s": self.samples_per_iteration / it_s,
            **timing,
        }
        logger.write_row(row)
        if self.iteration % max(self.train_cfg.log_interval, 1) == 0:
            scalars = {
                "Train/mean_reward": row["mean_reward"],
                "Train/mean_episode_length": row["mean_episode_length"],
                "Train/samples": float(self.samples),
                "Loss/learning_rate": row["learning_rate"],
                "Policy/mean_std": row["action_std"],
                "Perf/samples_per_s": row["samples_per_s"],
                "Perf/collect_s": timing["collect_s"],
                "Perf/env_s": timing["env_s"],
                "Perf/update_s": timing["update_s"],
            }
            scalars |= {f"Loss/{k[5:]}": v for k, v in timing.items() if k.startswith("loss_")}
            scalars |= {tb_tag(k): v for k, v in env_log.items()}
            logger.write_scalars(self.iteration, scalars)
        return row

    # --- checkpoints ---------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume, as weights-only-loadable objects."""
        config = {
            "ppo": config_to_dict(self.ppo_cfg),
            "train": config_to_dict(self.train_cfg),
            "env": config_to_dict(getattr(self.env, "cfg", {})),
            "rsl_rl": self.rsl_cfg,
        }
        return {
            "format": CHECKPOINT_FORMAT,
            "iteration": self.iteration,
            "samples": self.samples,
            "wall_s": self.wall_s,
            **self.alg.save(),  # actor/critic (incl. obs normalizers) + optimizer state dicts
            "learning_rate": float(self.alg.learning_rate),
            "rng": rng_state(),
            **({"env_rng": gen.get_state()} if (gen := self._env_gen()) is not None else {}),
            "episode_stats": self.stats.state_dict(),
            # task progress that must survive a resume (e.g. the speed curriculum), if any
            "env_state_json": json.dumps(getattr(self.env, "task_state", dict)()),
            "config_json": json.dumps(config, default=str),
            "obs_dims": dict(self.obs_dims),
            "num_actions": int(self.env.num_actions),
            "obs_layout": self.obs_layout,
            "git_commit": self.git_commit,
            "torch_version": str(torch.__version__),
            "saved_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        }

    def _env_gen(self) -> torch.Generator | None:
        """The env's random stream, if it keeps one where the runner can checkpoint it."""
        gen = getattr(self.env, "gen", None)
        return gen if isinstance(gen, torch.Generator) else None

    def save(self, path: str | Path | None = None) -> Path:
        """Atomically write a checkpoint (default ``out_dir/model_<it>.pt``); update latest.pt."""
        path = Path(path) if path is not None else self.out_dir / checkpoint_name(self.iteration)
        atomic_save(self.state_dict(), path)
        update_latest(path)
        self.last_checkpoint, self._saved_iteration = path, self.iteration
        return path

    def resume(self, path: str | Path) -> None:
        """Restore models, optimizer, counters, episode windows and RNG states from ``path``."""
        # onto the CPU whatever the learner's device: the RNG states must be CPU tensors, and
        # load_state_dict moves weights and optimizer state to the parameters' device
        data = load_checkpoint(path)
        alg = self.alg
        try:
            alg.get_policy().load_state_dict(data["actor_state_dict"])
            alg._raw_critic.load_state_dict(data["critic_state_dict"])
            alg.optimizer.load_state_dict(data["optimizer_state_dict"])
        except (RuntimeError, KeyError, ValueError) as e:
            raise ValueError(f"checkpoint {path} does not match this model/config: {e}") from e
        # the adaptive schedule continues from its state; a fixed one uses the configured rate
        if self.ppo_cfg.schedule == "adaptive":
            alg.learning_rate = float(data.get("learning_rate", alg.learning_rate))
        else:
            alg.learning_rate = float(self.ppo_cfg.learning_rate)
        for group in alg.optimizer.param_groups:
            group["lr"] = alg.learning_rate
        self.iteration = int(data["iteration"])
        self.samples = int(data["samples"])
        self.wall_s = float(data["wall_s"])
        self.stats.load_state_dict(data.get("episode_stats", {}))
        if "env_state_json" in data and hasattr(self.env, "load_task_state"):
            self.env.load_task_state(json.loads(data["env_state_json"]))
        if data.get("rng") is not None:
            set_rng_state(data["rng"])
        gen = self._env_gen()
        if gen is not None and data.get("env_rng") is not None:  # older checkpoints: the seed's
            gen.set_state(data["env_rng"])
        self.last_checkpoint, self._saved_iteration = Path(path), self.iteration
        self._resumed = True


def _resolve_layout(env: VecEnv, layout: ObsLayout | None, obs_dim: int) -> list[dict] | None:
    """The given layout, else ``env.obs_layout()`` if the env has one (checked against obs_dim)."""
    if layout is None:
        get = getattr(env, "obs_layout", None)
        layout = get() if callable(get) else get
    if layout is None:
        return None
    try:
        return normalize_layout(layout, obs_dim)
    except ValueError as e:
        warnings.warn(f"ignoring the observation layout: {e}", stacklevel=3)
        return None


def _progress_fields(row: dict[str, Any], rate: float, budget: int) -> dict[str, str]:
    left = max(budget - row["samples"], 0)  # the last iteration overshoots by up to a rollout
    eta = left / rate if rate > 0 else math.nan
    eta_s = str(datetime.timedelta(seconds=int(eta))) if math.isfinite(eta) else "?"
    info = (
        f"it {row['iteration']}  R {_f(row['mean_reward'])}  len {_f(row['mean_episode_length'])}"
    )
    if row.get("speed_error") is not None:
        info += f"  v_err {_f(row['speed_error'], 3)}"
    return {"rate": f"{rate:,.0f} samples/s  ETA {eta_s}", "info": info}


def _f(x: float | None, digits: int = 1) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"
