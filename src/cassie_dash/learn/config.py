"""Typed configs for PPO training and their mapping onto rsl_rl 5.5.1's config dicts.

Defaults are tuned for an LSTM policy trained on ~64 worlds x 24-step rollouts on a 2-core CPU:
small networks, 4 mini-batches of 16 worlds each, 5 epochs, adaptive learning rate.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

from cassie_dash.checks import check_ranges

MIRROR_PPO_CLASS = "cassie_dash.learn.mirror_ppo:MirrorPPO"
RNN_MODEL_CLASS = "rsl_rl.models:RNNModel"
MLP_MODEL_CLASS = "rsl_rl.models:MLPModel"
GAUSSIAN_CLASS = "rsl_rl.modules:GaussianDistribution"

C = TypeVar("C")


@dataclass
class PPOConfig:
    """PPO + recurrent actor-critic hyper-parameters."""

    # --- observation sets -------------------------------------------------------------------
    actor_obs_groups: tuple[str, ...] = ("policy",)
    """Observation groups (keys of the env's TensorDict) concatenated into the actor input."""
    critic_obs_groups: tuple[str, ...] = ("critic",)
    """Observation groups concatenated into the (privileged) critic input."""

    # --- actor -------------------------------------------------------------------------------
    actor_rnn_hidden_dim: int = 128
    """LSTM hidden size of the actor."""
    actor_rnn_num_layers: int = 1
    """Number of stacked LSTM layers of the actor (1 or 2)."""
    actor_hidden_dims: tuple[int, ...] = (128, 128)
    """MLP head sizes after the actor LSTM."""

    # --- critic ------------------------------------------------------------------------------
    critic_rnn_hidden_dim: int = 128
    """LSTM hidden size of the critic; 0 makes the critic a plain MLP (cheaper update)."""
    critic_rnn_num_layers: int = 1
    """Number of stacked LSTM layers of the critic."""
    critic_hidden_dims: tuple[int, ...] = (128, 128)
    """MLP head sizes of the critic."""

    activation: str = "elu"
    """Activation of the MLP heads (any name rsl_rl's ``resolve_nn_activation`` knows)."""
    obs_normalization: bool = True
    """Running mean/std observation normalization for actor and critic."""

    # --- action distribution -----------------------------------------------------------------
    init_std: float = 0.13
    """Initial action standard deviation (in action units)."""
    std_type: Literal["scalar", "log"] = "scalar"
    """Parameterize the state-independent std directly ("scalar") or as log-std ("log")."""
    learn_std: bool = True
    """Learn the std with the policy; False keeps it fixed at ``init_std``."""
    std_range: tuple[float, float] = (1e-3, 2.0)
    """Clamp range of the std (min, max)."""

    # --- PPO ---------------------------------------------------------------------------------
    learning_rate: float = 3e-4
    """Initial Adam learning rate."""
    schedule: Literal["adaptive", "fixed"] = "adaptive"
    """"adaptive" scales the lr by 1.5 to keep the KL near ``desired_kl``; "fixed" keeps it."""
    desired_kl: float = 0.01
    """KL target of the adaptive schedule."""
    gamma: float = 0.99
    """Discount factor."""
    lam: float = 0.95
    """GAE lambda."""
    clip_param: float = 0.2
    """PPO ratio clip (also used for the clipped value loss)."""
    num_learning_epochs: int = 5
    """Passes over each rollout."""
    num_mini_batches: int = 4
    """Mini-batches per epoch; recurrent batches split by world, so num_envs must divide by it."""
    value_loss_coef: float = 1.0
    """Weight of the value loss."""
    use_clipped_value_loss: bool = True
    """Clip the value update around the rollout values."""
    entropy_coef: float = 0.002
    """Entropy bonus weight (0.0 - 0.005 is sensible with a small init std)."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip for actor and critic."""
    normalize_advantage_per_mini_batch: bool = False
    """Normalize advantages per mini-batch instead of over the whole rollout."""
    optimizer: str = "adam"
    """Optimizer name: adam, adamw, sgd or rmsprop."""
    num_steps_per_env: int = 24
    """Rollout length per world per iteration (BPTT window of the LSTM)."""

    # --- mirror loss -------------------------------------------------------------------------
    mirror_coef: float = 1.0
    """Weight of the left/right mirror loss; 0 disables it (and the env need not mirror)."""
    mirror_hidden: Literal["stored", "zeros"] = "stored"
    """Initial LSTM state for the mirrored sequences (see ``mirror_ppo``)."""

    # --- bookkeeping -------------------------------------------------------------------------
    save_interval: int = 100
    """Iterations between checkpoints (one is always written at the end)."""
    seed: int = 0
    """Seed of torch/numpy/python RNGs (network init, action sampling)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self, num_envs: int | None = None) -> None:
        """Raise ``ValueError`` naming the bad value and its allowed range."""
        checks = {
            "learning_rate": (self.learning_rate, 0.0, 1.0),
            "desired_kl": (self.desired_kl, 0.0, 1.0),
            "gamma": (self.gamma, 0.0, 1.0),
            "clip_param": (self.clip_param, 0.0, 1.0),
            "init_std": (self.init_std, 0.0, 10.0),
            "max_grad_norm": (self.max_grad_norm, 0.0, 1e6),
            "lam": (self.lam, 0.0, 1.0),
            "value_loss_coef": (self.value_loss_coef, 0.0, 100.0),
            "entropy_coef": (self.entropy_coef, 0.0, 1.0),
            "mirror_coef": (self.mirror_coef, 0.0, 100.0),
            "num_learning_epochs": (self.num_learning_epochs, 1, 1000),
            "num_mini_batches": (self.num_mini_batches, 1, 100_000),
            "num_steps_per_env": (self.num_steps_per_env, 1, 100_000),
            "save_interval": (self.save_interval, 1, 10_000_000),
            "actor_rnn_hidden_dim": (self.actor_rnn_hidden_dim, 1, 4096),  # the actor is an LSTM
            "actor_rnn_num_layers": (self.actor_rnn_num_layers, 1, 2),
            "critic_rnn_hidden_dim": (self.critic_rnn_hidden_dim, 0, 4096),
            "critic_rnn_num_layers": (self.critic_rnn_num_layers, 1, 2),
        }
        positive = ("learning_rate", "desired_kl", "gamma", "clip_param", "init_std")
        check_ranges("PPOConfig", checks, open_low=(*positive, "max_grad_norm"))
        for name in ("actor_hidden_dims", "critic_hidden_dims"):
            dims = getattr(self, name)
            if not dims or not all(1 <= d <= 4096 for d in dims):  # rsl_rl's MLP needs one
                raise ValueError(
                    f"PPOConfig.{name}={tuple(dims)}: each layer in [1, 4096], 1 layer or more"
                )
        lo, hi = self.std_range
        if not 0.0 < lo <= hi:
            raise ValueError(f"PPOConfig.std_range=({lo}, {hi}): need 0 < min <= max")
        if self.optimizer not in ("adam", "adamw", "sgd", "rmsprop"):
            raise ValueError(
                f"PPOConfig.optimizer={self.optimizer!r}: allowed adam, adamw, sgd or rmsprop"
            )
        if self.schedule not in ("adaptive", "fixed"):
            raise ValueError(f"schedule must be 'adaptive' or 'fixed', got {self.schedule!r}")
        if self.std_type not in ("scalar", "log"):
            raise ValueError(f"std_type must be 'scalar' or 'log', got {self.std_type!r}")
        if self.mirror_hidden not in ("stored", "zeros"):
            raise ValueError(
                f"mirror_hidden must be 'stored' or 'zeros', got {self.mirror_hidden!r}"
            )
        if num_envs is not None and num_envs % self.num_mini_batches:
            raise ValueError(
                f"num_envs={num_envs} must divide by num_mini_batches={self.num_mini_batches} "
                "(recurrent mini-batches are split by world)"
            )


@dataclass
class TrainConfig:
    """What to train, for how long and where to write it."""

    task: str = "cassie-run"
    """Task name (resolved by the CLI; stored in checkpoints)."""
    num_envs: int = 64
    """Number of parallel worlds."""
    samples: int = 20_000_000
    """Sample budget (env steps summed over worlds); training stops once it is reached."""
    out_dir: str = "runs/train"
    """Run folder: checkpoints, ``latest.pt``, ``metrics.csv`` and TensorBoard events."""
    resume: str | None = None
    """Checkpoint to resume from (continues iterations, samples and metrics.csv)."""
    overwrite: bool = False
    """Allow a fresh run in an ``out_dir`` that already holds one (its curve is dropped)."""
    log_interval: int = 1
    """Iterations between TensorBoard writes (metrics.csv gets every iteration)."""
    progress: bool = True
    """Show a rich progress bar."""
    device: str = "cpu"
    """Torch device of the learner."""
    num_threads: int = 0
    """``torch.set_num_threads`` for the learner; 0 leaves torch's default."""
    collect_threads: int = 1
    """Torch threads while collecting a rollout (0: as the update). Inference of one step is
    small, and idle OpenMP workers spin on the cores the simulator's threads need: 1 thread
    there makes an iteration ~8 % shorter on 2 cores (BENCHMARKS.md); the update keeps
    ``num_threads``. (Evaluation rollouts, with less torch work per step, showed no gain.)"""
    init_at_random_ep_len: bool = False
    """At a fresh start, randomize ``env.episode_length_buf`` (seeded) to desync time-outs."""
    check_for_nan: bool = True
    """Raise if the env returns NaN observations/rewards, or an update leaves a loss or a
    weight non-finite (before anything is saved from it)."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Free-form JSON-able notes stored with the run."""


def _listify(value: Any) -> Any:
    """Tuples -> lists recursively (rsl_rl and JSON both prefer lists)."""
    if isinstance(value, (tuple, list)):
        return [_listify(v) for v in value]
    if isinstance(value, dict):
        return {k: _listify(v) for k, v in value.items()}
    return value


def to_rsl_rl(cfg: PPOConfig) -> dict[str, Any]:
    """Build the train-cfg dict rsl_rl 5.5.1's ``PPO.construct_algorithm`` expects."""
    actor = {
        "class_name": RNN_MODEL_CLASS,
        "hidden_dims": list(cfg.actor_hidden_dims),
        "activation": cfg.activation,
        "obs_normalization": cfg.obs_normalization,
        "distribution_cfg": {
            "class_name": GAUSSIAN_CLASS,
            "init_std": cfg.init_std,
            "std_type": cfg.std_type,
            "learn_std": cfg.learn_std,
            "std_range": list(cfg.std_range),
        },
        "rnn_type": "lstm",
        "rnn_hidden_dim": cfg.actor_rnn_hidden_dim,
        "rnn_num_layers": cfg.actor_rnn_num_layers,
    }
    critic: dict[str, Any] = {
        "class_name": RNN_MODEL_CLASS if cfg.critic_rnn_hidden_dim > 0 else MLP_MODEL_CLASS,
        "hidden_dims": list(cfg.critic_hidden_dims),
        "activation": cfg.activation,
        "obs_normalization": cfg.obs_normalization,
    }
    if cfg.critic_rnn_hidden_dim > 0:
        critic |= {
            "rnn_type": "lstm",
            "rnn_hidden_dim": cfg.critic_rnn_hidden_dim,
            "rnn_num_layers": cfg.critic_rnn_num_layers,
        }
    algorithm = {
        "class_name": MIRROR_PPO_CLASS,
        "num_learning_epochs": cfg.num_learning_epochs,
        "num_mini_batches": cfg.num_mini_batches,
        "clip_param": cfg.clip_param,
        "gamma": cfg.gamma,
        "lam": cfg.lam,
        "value_loss_coef": cfg.value_loss_coef,
        "entropy_coef": cfg.entropy_coef,
        "learning_rate": cfg.learning_rate,
        "max_grad_norm": cfg.max_grad_norm,
        "optimizer": cfg.optimizer,
        "use_clipped_value_loss": cfg.use_clipped_value_loss,
        "schedule": cfg.schedule,
        "desired_kl": cfg.desired_kl,
        "normalize_advantage_per_mini_batch": cfg.normalize_advantage_per_mini_batch,
        "rnd_cfg": None,
        "symmetry_cfg": None,  # rsl_rl's symmetry refuses recurrent models; MirrorPPO replaces it
        "mirror_cfg": {"coef": cfg.mirror_coef, "hidden": cfg.mirror_hidden},
    }
    return {
        "seed": cfg.seed,
        "num_steps_per_env": cfg.num_steps_per_env,
        "save_interval": cfg.save_interval,
        "obs_groups": {
            "actor": list(cfg.actor_obs_groups),
            "critic": list(cfg.critic_obs_groups),
        },
        "actor": actor,
        "critic": critic,
        "algorithm": algorithm,
        "multi_gpu": None,
        "check_for_nan": True,
        "torch_compile_mode": None,
    }


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A dataclass (or dict) as a JSON-safe dict of primitives."""
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        cfg = dataclasses.asdict(cfg)
    elif not isinstance(cfg, dict):
        cfg = dict(vars(cfg)) if hasattr(cfg, "__dict__") else {"repr": repr(cfg)}
    return json.loads(json.dumps(_listify(cfg), default=str))


def config_from_dict(cls: type[C], data: Mapping[str, Any]) -> tuple[C, list[str], list[str]]:
    """Rebuild dataclass ``cls`` (nested dataclasses, dicts of them, tuples) from
    ``config_to_dict`` output, e.g. the config a checkpoint was trained with.

    Returns the config, the dotted names of the fields ``data`` does not record (they take
    today's defaults) and of the keys ``cls`` no longer has (dropped).
    """
    missing: list[str] = []
    unknown: list[str] = []
    return _build(cls, data, "", missing, unknown), missing, unknown


def _build(tp: Any, value: Any, name: str, missing: list[str], unknown: list[str]) -> Any:
    if dataclasses.is_dataclass(tp) and isinstance(value, Mapping):
        hints = typing.get_type_hints(tp)
        fields = {f.name: f for f in dataclasses.fields(tp) if f.init}
        unknown += [name + k for k in value if k not in fields]
        missing += [name + k for k in fields if k not in value]
        kwargs = {
            k: _build(hints[k], v, f"{name}{k}.", missing, unknown)
            for k, v in value.items()
            if k in fields
        }
        return tp(**kwargs)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (types.UnionType, typing.Union):  # X | None
        if value is None:
            return None
        tp = next(a for a in args if a is not type(None))
        return _build(tp, value, name, missing, unknown)
    if origin is dict and isinstance(value, Mapping):
        return {k: _build(args[1], v, f"{name}{k}.", missing, unknown) for k, v in value.items()}
    if origin is tuple and isinstance(value, (list, tuple)):
        return tuple(value)
    return value
