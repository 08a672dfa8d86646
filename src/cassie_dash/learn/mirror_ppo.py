"""PPO with a left/right mirror (symmetry) loss that works for recurrent policies.

rsl_rl 5.5.1's ``Symmetry`` extension refuses recurrent models because it augments flat samples.
Here the loss is computed on whole padded trajectories of a recurrent mini-batch:

    L_mirror = mean_{t, world, action} (mu(s) - M_a(mu(M_s(s))))^2

where ``mu`` is the actor's mean action over the sequence, ``M_s`` mirrors every observation of
the sequence and ``M_a`` mirrors the actions. ``L = L_ppo + coef * L_mirror``; gradients flow
through both terms.

Hidden-state choice. The mirror image of a stored LSTM state is unknown, so the mirrored sequence
must start from some other state:

* ``"stored"`` (default): the mirrored sequence starts from the same stored rollout state as the
  original one (exactly what the PPO update uses). Trajectories that begin at an episode boundary
  start from zeros anyway, so they are exact; segments that begin mid-episode (the first segment of
  each world in a rollout) are exact for any policy whose memory is mirror-invariant and an
  approximation otherwise. No extra forward pass: ``mu(s)`` is reused from the PPO loss.
* ``"zeros"``: both the original and the mirrored sequence are re-run from zero states (one extra
  forward). Fair for every equivariant policy, but mid-episode segments are judged from a cold
  start that the policy never sees in a rollout.

The loss plugs into ``PPO.update`` through the same hook the symmetry extension uses
(``self.symmetry.compute_loss``), so the PPO update itself is not re-implemented.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.env import VecEnv
from rsl_rl.models import MLPModel
from rsl_rl.modules import HiddenState
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict

ObsMirror = Callable[[str, torch.Tensor], torch.Tensor]
"""``mirror_obs(group, obs) -> obs``; acts on the last dimension, any leading shape."""
ActionMirror = Callable[[torch.Tensor], torch.Tensor]
"""``mirror_actions(actions) -> actions``; acts on the last dimension, any leading shape."""


def mirror_obs_dict(obs: TensorDict, groups: Sequence[str], mirror_obs: ObsMirror) -> TensorDict:
    """Mirror the given observation groups of a (possibly time-major) TensorDict."""
    return TensorDict(
        {g: mirror_obs(g, obs[g]) for g in groups}, batch_size=obs.batch_size, device=obs.device
    )


def _zeros_like_state(state: HiddenState) -> HiddenState:
    if state is None:
        return None
    if isinstance(state, tuple):
        return tuple(torch.zeros_like(s) for s in state)  # type: ignore[return-value]
    return torch.zeros_like(state)


def mirror_loss(
    actor: MLPModel,
    obs: TensorDict,
    masks: torch.Tensor,
    hidden_state: HiddenState,
    mirror_obs: ObsMirror,
    mirror_actions: ActionMirror,
    hidden: str = "stored",
    mean: torch.Tensor | None = None,
) -> torch.Tensor:
    """Mirror loss of a recurrent actor on padded trajectories.

    Args:
        actor: rsl_rl ``RNNModel`` (its ``obs_groups`` are mirrored).
        obs: Padded trajectories ``[T, num_traj]`` as yielded by the recurrent mini-batch generator.
        masks: Valid-step masks ``[T, num_traj]``.
        hidden_state: Actor state at each trajectory start (``(h, c)``, ``[layers, num_traj, H]``).
        mirror_obs: Observation mirror.
        mirror_actions: Action mirror.
        hidden: ``"stored"`` or ``"zeros"`` (see module docstring).
        mean: ``mu(s)`` already computed from ``hidden_state`` (reused in ``"stored"`` mode).

    Returns:
        Scalar loss (mean over time steps, worlds and actions).
    """
    if hidden == "zeros":
        hidden_state = _zeros_like_state(hidden_state)
        mean = None
    elif hidden != "stored":
        raise ValueError(f"hidden must be 'stored' or 'zeros', got {hidden!r}")
    if mean is None:
        mean = actor(obs, masks=masks, hidden_state=hidden_state)
    mirrored = mirror_obs_dict(obs, actor.obs_groups, mirror_obs)
    mirrored_mean = actor(mirrored, masks=masks, hidden_state=hidden_state)
    return (mean - mirror_actions(mirrored_mean)).square().mean()


class RecurrentMirror:
    """Stands in for rsl_rl's ``Symmetry`` extension inside ``PPO.update``."""

    use_data_augmentation: bool = False
    use_mirror_loss: bool = True

    def __init__(
        self, mirror_obs: ObsMirror, mirror_actions: ActionMirror, coef: float, hidden: str
    ) -> None:
        """Store the mirror functions and weight."""
        self.mirror_obs = mirror_obs
        self.mirror_actions = mirror_actions
        self.mirror_loss_coeff = coef
        self.hidden = hidden

    def augment_batch(self, batch: RolloutStorage.Batch, original_batch_size: int) -> None:
        """No data augmentation (only the loss)."""

    def compute_loss(
        self, actor: MLPModel, batch: RolloutStorage.Batch, original_batch_size: int
    ) -> torch.Tensor:
        """Mirror loss on a recurrent mini-batch, reusing the actor's mean from the PPO loss."""
        if batch.masks is None:
            raise ValueError("RecurrentMirror needs recurrent (padded) mini-batches")
        return mirror_loss(
            actor,
            batch.observations,  # type: ignore[arg-type]
            batch.masks,
            batch.hidden_states[0],
            self.mirror_obs,
            self.mirror_actions,
            hidden=self.hidden,
            mean=actor.output_mean if self.hidden == "stored" else None,
        )


class MirrorPPO(PPO):
    """rsl_rl PPO plus the recurrent mirror loss (logged as ``mirror``)."""

    def __init__(self, *args: Any, mirror_cfg: dict | None = None, **kwargs: Any) -> None:
        """Same arguments as ``PPO`` plus ``mirror_cfg = {"coef": float, "hidden": str}``."""
        super().__init__(*args, **kwargs)
        mirror_cfg = dict(mirror_cfg or {})
        self.mirror_coef = float(mirror_cfg.get("coef", 0.0))
        self.mirror_hidden = str(mirror_cfg.get("hidden", "stored"))

    def attach_mirror(self, mirror_obs: ObsMirror, mirror_actions: ActionMirror) -> None:
        """Enable the mirror loss with the env's mirror functions."""
        self.symmetry = RecurrentMirror(  # type: ignore[assignment]
            mirror_obs, mirror_actions, self.mirror_coef, self.mirror_hidden
        )

    @staticmethod
    def construct_algorithm(obs: TensorDict, env: VecEnv, cfg: dict, device: str) -> MirrorPPO:
        """Build models/storage via rsl_rl, then hook the env's mirror functions in."""
        alg = PPO.construct_algorithm(obs, env, cfg, device)
        if not isinstance(alg, MirrorPPO):
            raise TypeError(f"cfg['algorithm']['class_name'] must resolve to MirrorPPO, got {alg}")
        if alg.mirror_coef > 0:
            mirror_obs = getattr(env, "mirror_obs", None)
            mirror_actions = getattr(env, "mirror_actions", None)
            if not (callable(mirror_obs) and callable(mirror_actions)):
                raise ValueError(
                    f"mirror_coef={alg.mirror_coef} needs env.mirror_obs(group, obs) and "
                    "env.mirror_actions(actions); set mirror_coef=0 to train without mirror loss"
                )
            alg.attach_mirror(mirror_obs, mirror_actions)
        return alg

    def update(self) -> dict[str, float]:
        """PPO update; the symmetry slot's loss is reported as ``mirror``."""
        losses = super().update()
        self.project_std()
        if "symmetry" in losses:
            losses["mirror"] = losses.pop("symmetry")
        return losses

    def nonfinite(self, losses: dict[str, float]) -> str | None:
        """What an update left non-finite (a loss, or an actor/critic parameter), else None.

        The env zeroes non-finite actions, observations and rewards before the learner sees
        them, so a policy whose weights went NaN would otherwise train on silently (zero actions)
        and be checkpointed."""
        for name, value in losses.items():
            if not torch.isfinite(torch.as_tensor(value)).all():
                return f"loss {name}={value}"
        for part, module in (("actor", self.get_policy()), ("critic", self.critic)):
            for name, param in module.named_parameters():
                if not bool(torch.isfinite(param).all()):
                    return f"{part} parameter {name}"
        return None

    def project_std(self) -> None:
        """Keep the learned std parameter inside its clamp range after each update.

        rsl_rl clamps the std in the forward pass only: a parameter that steps past the floor
        gets no gradient there and stays frozen for good (the campaign's std sat at 0.149 below
        the 0.15 floor for ~25,000 iterations; docs/TRAINING.md, session 10). On the bound the
        clamp still passes the gradient, so the std can rise again when the loss asks for it."""
        d = getattr(self.get_policy(), "distribution", None)
        if d is None or not hasattr(d, "std_type"):
            return
        with torch.no_grad():
            if d.std_type == "scalar":
                d.std_param.clamp_(*d.std_range)
            else:
                d.log_std_param.clamp_(*d.log_std_range)
