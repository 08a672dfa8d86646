"""Mirror loss of the recurrent actor on a constructed padded mini-batch."""

from __future__ import annotations

import pytest
import torch
from rsl_rl.models import RNNModel
from rsl_rl.utils import split_and_pad_trajectories
from tensordict import TensorDict

from cassie_dash.learn.mirror_ppo import RecurrentMirror, mirror_loss

T, N, OBS, ACT, H = 12, 6, 4, 2, 8
OBS_SIGN = torch.tensor([1.0, -1.0, 1.0, -1.0])  # [x, y, vx, vy] -> [x, -y, vx, -vy]
ACT_SIGN = torch.tensor([1.0, -1.0])


def mirror_obs(group: str, obs: torch.Tensor) -> torch.Tensor:
    return obs * OBS_SIGN


def mirror_actions(actions: torch.Tensor) -> torch.Tensor:
    return actions * ACT_SIGN


def make_actor(seed: int) -> RNNModel:
    torch.manual_seed(seed)
    obs = TensorDict({"policy": torch.zeros(N, OBS)}, batch_size=[N])
    return RNNModel(
        obs,
        {"actor": ["policy"]},
        "actor",
        ACT,
        hidden_dims=[16],
        obs_normalization=False,
        distribution_cfg={"class_name": "rsl_rl.modules:GaussianDistribution", "init_std": 0.5},
        rnn_hidden_dim=H,
    )


def make_symmetric(actor: RNNModel) -> RNNModel:
    """Memory sees only mirror-invariant inputs (x, vx); the mirror-odd action (ay) is 0."""
    with torch.no_grad():
        actor.rnn.rnn.weight_ih_l0[:, 1::2] = 0.0
        actor.mlp[-1].weight[1] = 0.0
        actor.mlp[-1].bias[1] = 0.0
    return actor


def make_batch(seed: int) -> tuple[TensorDict, torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
    """Padded trajectories with random episode ends and random stored initial states."""
    g = torch.Generator().manual_seed(seed)
    obs = TensorDict({"policy": torch.randn(T, N, OBS, generator=g)}, batch_size=[T, N])
    dones = (torch.rand(T, N, 1, generator=g) < 0.2).to(torch.uint8)
    padded, masks = split_and_pad_trajectories(obs, dones)
    n_traj = masks.shape[1]
    hidden = (torch.randn(1, n_traj, H, generator=g), torch.randn(1, n_traj, H, generator=g))
    return padded, masks, hidden


@pytest.mark.parametrize("hidden", ["stored", "zeros"])
def test_mirror_loss_zero_for_symmetric_positive_otherwise(hidden: str) -> None:
    obs, masks, state = make_batch(0)
    assert masks.shape[1] > N  # several trajectories per world

    sym = make_symmetric(make_actor(1))
    loss = mirror_loss(sym, obs, masks, state, mirror_obs, mirror_actions, hidden=hidden)
    assert loss.item() == pytest.approx(0.0, abs=1e-12)

    asym = make_actor(1)
    loss = mirror_loss(asym, obs, masks, state, mirror_obs, mirror_actions, hidden=hidden)
    assert loss.item() > 1e-4
    asym.zero_grad()
    loss.backward()
    grads = {n: p.grad for n, p in asym.named_parameters() if n.startswith(("rnn", "mlp"))}
    assert all(g is not None and torch.isfinite(g).all() for g in grads.values())
    assert grads["rnn.rnn.weight_ih_l0"].abs().sum() > 0
    assert grads["mlp.0.weight"].abs().sum() > 0


def test_hook_reuses_ppo_mean_and_matches_function() -> None:
    """The PPO-update hook (mean from the PPO forward) equals the stand-alone loss."""
    obs, masks, state = make_batch(2)
    actor = make_actor(4)
    actor(obs, masks=masks, hidden_state=state, stochastic_output=True)  # as in PPO.update

    class Batch:
        observations, hidden_states = obs, (state, None)

    Batch.masks = masks
    hook = RecurrentMirror(mirror_obs, mirror_actions, coef=1.0, hidden="stored")
    via_hook = hook.compute_loss(actor, Batch, 0)  # type: ignore[arg-type]
    direct = mirror_loss(actor, obs, masks, state, mirror_obs, mirror_actions)
    torch.testing.assert_close(via_hook, direct)
    assert via_hook.requires_grad
    # the mean is the PPO forward's, not recomputed from the batch: after a PPO forward on
    # other observations the hook pairs that mean with the batch's mirrored actions
    other = TensorDict({"policy": 2.0 * obs["policy"]}, batch_size=obs.batch_size)
    actor(other, masks=masks, hidden_state=state, stochastic_output=True)
    ppo_mean = actor.output_mean.detach().clone()
    flipped = TensorDict({"policy": obs["policy"] * OBS_SIGN}, batch_size=obs.batch_size)
    want = (ppo_mean - actor(flipped, masks=masks, hidden_state=state) * ACT_SIGN).square().mean()
    torch.testing.assert_close(hook.compute_loss(actor, Batch, 0), want)
    assert not torch.allclose(want, direct)


class EquivariantStub:
    """An 'actor' whose actions are the observation's (x, y), or (x, x): the first is mirror
    equivariant under [x, y, ...] -> [x, -y, ...] and (ax, ay) -> (ax, -ay), the second not."""

    obs_groups = ["policy"]

    def __init__(self, equivariant: bool) -> None:
        self.equivariant = equivariant

    def __call__(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        x = obs["policy"]
        return x[..., :2] if self.equivariant else x[..., [0, 0]]


def test_mirror_loss_by_hand_on_a_stub_actor() -> None:
    """Oracle: 0 for an equivariant map, and (x - (-x))^2 / 2 = 2 x^2 averaged for (x, x),
    whose second action is mirror-even but mirrored as odd (each mirror matters: the one of
    the observations, the one of the actions)."""
    obs, masks, state = make_batch(3)
    args = (masks, state, mirror_obs, mirror_actions)
    assert mirror_loss(EquivariantStub(True), obs, *args).item() == pytest.approx(0.0, abs=1e-12)
    x = obs["policy"][..., 0]
    want = (2.0 * x.square()).mean().item()
    assert mirror_loss(EquivariantStub(False), obs, *args).item() == pytest.approx(want, rel=1e-6)
