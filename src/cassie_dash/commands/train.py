"""`cassie-dash train run|stand` (`bench train` times their loop: `commands/bench.py`)."""

from __future__ import annotations

import json
import sys
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal, TypeVar

import tyro

from cassie_dash.checks import check_ranges
from cassie_dash.cli import command
from cassie_dash.commands.common import BAD_INPUT, flag_value
from cassie_dash.commands.train_checks import preflight, refused
from cassie_dash.learn.config import PPOConfig, TrainConfig, config_from_dict, config_to_dict
from cassie_dash.model.mjcf import ModelConfig
from cassie_dash.tasks import registry
from cassie_dash.tasks.run import RunTaskConfig
from cassie_dash.tasks.stand import StandTaskConfig


def campaign_ppo() -> PPOConfig:
    """PPO settings of the running campaign (see docs/TRAINING.md for why)."""
    return PPOConfig(
        init_std=0.25,
        schedule="fixed",  # adaptive KL 0.02 kept the lr at its 1e-5 floor much of the time
        learning_rate=2e-4,
        std_range=(0.15, 1.0),  # learned std collapsed to 0.08 while still standing (run 1b)
        desired_kl=0.02,
        gamma=0.95,  # the lab's horizon (0.5 s at 40 Hz): a fall far ahead weighs less
        critic_rnn_hidden_dim=0,  # privileged MLP critic: ~10 % cheaper update, same inputs
        mirror_coef=0.5,
        save_interval=25,
    )


TRAIN_SUBSTEPS = 12
"""Physics steps per 40 Hz policy step in training (docs/TRAINING.md, "Physics step")."""


def training_model() -> ModelConfig:
    """Physics for training: 12 steps of 25/12 ms (480 Hz) per 40 Hz policy step, a quarter of
    the cost of the 2 kHz evaluation physics; the evaluation at 2 kHz is the check."""
    return ModelConfig(timestep=0.025 / TRAIN_SUBSTEPS)


@dataclass
class _TrainArgs:
    """Options every training command shares."""

    envs: int = 256
    """Parallel worlds (overrides task.num_envs); 256 amortize the per-step Python and the PPO
    update better than 128 (+13 % samples/s on 2 cores, docs/TRAINING.md)."""
    samples: int = 20_000_000
    """Sample budget (policy steps summed over worlds), counted across resumes."""
    out: str = "runs/train"
    """Run folder: checkpoints, latest.pt, metrics.csv, tb/."""
    resume: str | None = None
    """Checkpoint to resume from (model, optimizer, normalizer, counters, RNG, curriculum). The
    settings it was trained with (task, PPO, worlds, seed, samples) become the other flags'
    defaults: a flag changes only what it names."""
    seed: int = 0
    """Seed of the task and of the learner."""
    threads: int = 2
    """Simulator threads and torch threads."""
    collect_threads: int = 1
    """Torch threads while collecting rollouts (0: --threads); 1 keeps idle OpenMP workers off
    the simulator's cores (BENCHMARKS.md)."""
    overwrite: bool = False
    """Allow a fresh run into an existing run folder."""
    backend: Literal["cpu", "warp"] = "cpu"
    """Simulator: `cpu` (mujoco.batch threads) or `warp` (MuJoCo Warp, `pip install -e .[gpu]`)."""
    device: str = "cpu"
    """Torch device of the learner, and of the Warp simulator (e.g. cuda:0)."""
    max_seconds: float | None = None
    """Wall-clock budget [s]: save a checkpoint and stop when it is used (e.g. a GPU lease)."""
    progress: bool = True
    """Show the progress bar."""
    log_interval: int = 1
    """Iterations between TensorBoard writes (metrics.csv gets every iteration)."""
    random_episode_starts: bool = False
    """At a fresh start, seeded random episode clocks, so that time-outs do not all fall due
    in one iteration (rsl_rl's init_at_random_ep_len); refused with --resume."""
    check_for_nan: bool = True
    """Stop with an error if the task hands the learner a NaN observation or reward (a check
    that the task's own guard held: a diverging world is flagged, reset and its NaN zeroed), or
    an update leaves a loss or weight non-finite (nothing is saved from it)."""
    ppo: PPOConfig = field(default_factory=campaign_ppo)
    """PPO config, e.g. --ppo.learning-rate 1e-4."""

    def __post_init__(self) -> None:
        """Reject bad values at parse time, before a run folder is touched."""
        checks = {"envs": (self.envs, 1, 1_000_000), "threads": (self.threads, 1, 1024)}
        checks["collect_threads"] = (self.collect_threads, 0, 1024)
        checks["samples"] = (self.samples, 1, 10**13)
        checks["log_interval"] = (self.log_interval, 1, 10**9)
        if self.max_seconds is not None:
            checks["max_seconds"] = (self.max_seconds, 0.0, 1e9)
        check_ranges("train", checks, open_low=("max_seconds",))


@dataclass
class TrainRunArgs(_TrainArgs):
    """Train the running policy (PPO + LSTM, mirror loss)."""

    envs: int = 128
    """Parallel worlds (overrides task.num_envs). From scratch, learning goes by PPO updates
    (runs at 128 and 256 worlds match update for update), so 128 get there on half the samples,
    ~1.75x sooner given 256's +13 % samples/s (docs/TRAINING.md, sessions 35-37); the
    campaign's resumes pass 256."""
    samples: int = 20_000_000
    """Sample budget (policy steps summed over worlds), counted across resumes."""
    out: str = "runs/train-run"
    """Run folder: checkpoints, latest.pt, metrics.csv, tb/."""
    task: RunTaskConfig = field(
        default_factory=lambda: RunTaskConfig(substeps=TRAIN_SUBSTEPS, model=training_model())
    )
    """Task config; any field can be overridden, e.g. --task.speed-range 0 3."""


@dataclass
class TrainStandArgs(_TrainArgs):
    """Train the standing policy."""

    samples: int = 5_000_000
    """Sample budget."""
    out: str = "runs/train-stand"
    """Run folder."""
    task: StandTaskConfig = field(
        default_factory=lambda: StandTaskConfig(
            substeps=TRAIN_SUBSTEPS, model=training_model(), pose_library="policies/poses.npz"
        )
    )
    """Task config; any field can be overridden, e.g. --task.height 0.95."""


def _train(name: str, args: TrainRunArgs | TrainStandArgs) -> int:
    from cassie_dash.learn.runner import Runner

    stop = preflight(args)
    if stop:
        return _refuse(stop)
    try:  # --seed reaches the task's generator here (its range is the task config's)
        task_cfg = replace(args.task, num_envs=args.envs, nthread=args.threads, seed=args.seed)
    except ValueError as e:
        return _refuse(str(e))
    lib = getattr(task_cfg, "pose_library", None)
    if lib and not Path(lib).exists():  # the default one (a given one is checked by `refused`)
        print(f"pose library {lib} missing: nominal starts only (--task.pose-library sets one)")
        task_cfg = replace(task_cfg, pose_library=None)
    extra = {}
    if getattr(task_cfg, "pose_library", None):
        from cassie_dash.tasks.stand import pose_library_source

        source = pose_library_source(task_cfg.pose_library)  # whose stop states it catches
        extra["pose_library_policy"] = (source or {}).get("policy")
    sim = None
    try:  # a config the task refuses (a pose library that is not one, ...): one error line
        if args.backend == "warp":
            from cassie_dash.sim.warp import WarpSim

            sim = WarpSim(args.envs, 1, task_cfg.model, device=args.device)
        env = registry.make(name, task_cfg, sim=sim)
    except (ValueError, FileNotFoundError) as e:
        return _refuse(str(e))
    ppo = replace(args.ppo, seed=args.seed)
    train = TrainConfig(
        task=name,
        num_envs=args.envs,
        samples=args.samples,
        out_dir=args.out,
        resume=args.resume,
        overwrite=args.overwrite,
        num_threads=args.threads,
        collect_threads=args.collect_threads,
        device=args.device,
        progress=args.progress,
        log_interval=args.log_interval,
        init_at_random_ep_len=args.random_episode_starts,
        check_for_nan=args.check_for_nan,
        extra=extra,
    )
    runner = Runner(env, ppo, train, obs_layout=env.obs_layout())
    timer = None
    budget_used = threading.Event()
    if args.max_seconds is not None:  # stops like Ctrl-C: drops the rollout, saves the last update

        def stop() -> None:
            budget_used.set()
            runner.request_stop(reason=f"time budget of {args.max_seconds} s used")

        timer = threading.Timer(args.max_seconds, stop)
        timer.daemon = True
        timer.start()
    out = runner.learn()
    if timer is not None:
        timer.cancel()
    print(
        f"iteration {out['iteration']}  samples {out['samples']}  "
        f"wall {out['wall_s']:.0f} s  checkpoint {out['checkpoint']}"
    )
    if out.get("interrupted") and budget_used.is_set():
        return 0  # the runner said so: "time budget of S s used: saved PATH, exiting"
    if out.get("interrupted"):
        import signal

        sig = out.get("signal") or "SIGINT"
        return 128 + int(getattr(signal, sig) if isinstance(sig, str) else sig)
    return 0


A = TypeVar("A", TrainRunArgs, TrainStandArgs)


def resume_defaults(cls: type[A], name: str, path: str) -> tuple[A, list[str], int]:
    """The flags' defaults for resuming ``path``: the task, PPO settings, worlds, seed and sample
    budget it was trained with, so that a resume continues that run and a flag changes only what
    it names (the campaign's resume line needed two dozen flags to say "as before"). Threads,
    backend, device and the run folder stay this machine's. Returns the defaults, notes on
    what the checkpoint does not record or no longer applies, and the samples it holds."""
    from cassie_dash.learn.checkpoint import load_checkpoint

    data = load_checkpoint(path)
    config = json.loads(data["config_json"])
    trained = config.get("train", {}).get("task", name)
    if trained != name:
        raise ValueError(f"--resume {path}: trained on task {trained!r}; use `train {trained}`")
    base = cls()
    task, missing, unknown = config_from_dict(type(base.task), config.get("env", {}))
    ppo, missing_ppo, unknown_ppo = config_from_dict(PPOConfig, config.get("ppo", {}))
    # --envs / --threads / --seed carry these (see `train_checks.refused`)
    task = replace(
        task, num_envs=base.task.num_envs, nthread=base.task.nthread, seed=base.task.seed
    )
    lib, default_lib = getattr(task, "pose_library", None), getattr(base.task, "pose_library", None)
    notes = []
    if lib and not Path(lib).exists() and default_lib and Path(default_lib).exists():
        task = replace(task, pose_library=default_lib)  # type: ignore[call-arg]
        notes.append(f"task.pose_library: {lib} is not here, today's default {default_lib}")
    train = config.get("train", {})
    defaults = replace(
        base,
        task=task,
        ppo=replace(ppo, seed=base.ppo.seed),
        envs=int(train.get("num_envs", task.num_envs)),
        seed=int(ppo.seed),
        samples=int(train.get("samples", base.samples)),
    )
    now = _flat({"task": config_to_dict(task), "ppo": config_to_dict(ppo)})
    recorded = [f"task.{k}" for k in missing] + [f"ppo.{k}" for k in missing_ppo]
    notes += [f"{k}: not recorded, today's default {now.get(k, '')}" for k in recorded]
    dropped = [f"task.{k}" for k in unknown] + [f"ppo.{k}" for k in unknown_ppo]
    notes += [f"{k}: no longer a setting, dropped" for k in dropped]
    return defaults, notes, int(data["samples"])


def _refuse(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return BAD_INPUT


def _flat(cfg: object, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for k, v in (config_to_dict(cfg) if not isinstance(cfg, dict) else cfg).items():
        out |= _flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k: v}
    return out


def _parse(cls: type[A], name: str, argv: list[str], prog: str) -> A:
    """Parse the flags; with --resume their defaults are the checkpoint's settings, and what
    the flags change from them is printed (ValueError: refused)."""
    path = flag_value(argv, "--resume")
    fresh = path is None or path == "None"
    defaults, notes, done = (None, [], 0) if fresh else resume_defaults(cls, name, path)
    args = tyro.cli(cls, args=argv, prog=prog, default=defaults)
    if why := refused(args, argv):
        raise ValueError(why)
    if fresh:
        return args
    keep = ("task.", "ppo.", "envs", "seed", "samples")
    old, new = _flat(defaults), _flat(args)
    moot = {"ppo.init_std": "the action std goes on from the checkpoint's actor"}
    if new.get("ppo.schedule") == "adaptive":
        moot["ppo.learning_rate"] = "the adaptive schedule goes on from the checkpoint's rate"
    changed = [
        f"{k}: {old[k]} -> {new[k]}" + (f" (no effect on a resume: {moot[k]})" if k in moot else "")
        for k in new
        if k.startswith(keep) and old.get(k) != new[k]
    ]
    # the defaults' own notes (a setting not recorded, dropped or substituted) come before
    # the flags' changes from them
    lines = [f"resuming {path} into {args.out} with the settings it was trained with", *notes]
    if changed:
        lines += ["changed by flags:", *(f"  {c}" for c in changed)]
    if args.samples <= done:
        lines.append(
            f"its {done} samples reach the budget of {args.samples}: nothing to train; a larger "
            "--samples goes on"
        )
    print("\n".join(lines))
    return args


def _command(cls: type[A], name: str, argv: list[str], prog: str) -> int:
    try:
        args = _parse(cls, name, argv, prog)
    except (ValueError, FileNotFoundError) as e:  # a flag refused, a checkpoint unreadable
        return _refuse(str(e))
    return _train(name, args)


@command("train run", "train the running policy (PPO + LSTM, mirror loss; resumable)")
def train_run_cmd(argv: list[str], prog: str) -> int:
    return _command(TrainRunArgs, "run", argv, prog)


@command("train stand", "train the standing policy (resumable)")
def train_stand_cmd(argv: list[str], prog: str) -> int:
    return _command(TrainStandArgs, "stand", argv, prog)
