"""Policy inference API and ONNX parity (random weights, non-trivial normalizer)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from cassie_dash.learn.export import OnnxPolicy, export_onnx
from cassie_dash.learn.policy import Policy, PolicyNet

OBS, ACT = 45, 10


def random_policy(layers: int = 1, hidden: int = 128, seed: int = 0) -> Policy:
    torch.manual_seed(seed)
    net = PolicyNet(OBS, ACT, hidden, layers, (128, 64))
    with torch.no_grad():
        net.obs_mean.copy_(torch.randn(OBS))
        net.obs_std.copy_(torch.rand(OBS) * 2 + 0.05)
    return Policy(net, {"obs_dim": OBS})


def test_reset_mask_zeroes_only_finished_worlds() -> None:
    policy = random_policy()
    fresh = random_policy()
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(4, OBS, generator=g)
    for _ in range(5):
        policy.act(obs)
    h_before, c_before = (s.clone() for s in policy.state)  # type: ignore[union-attr]
    mask = torch.tensor([True, False, True, False])
    policy.reset(mask)
    h, c = policy.state  # type: ignore[misc]
    assert torch.all(h[:, mask] == 0) and torch.all(c[:, mask] == 0)
    assert torch.equal(h[:, ~mask], h_before[:, ~mask]) and torch.equal(
        c[:, ~mask], c_before[:, ~mask]
    )
    # a reset world acts like a brand-new policy
    new_obs = torch.randn(4, OBS, generator=g)
    torch.testing.assert_close(policy.act(new_obs)[mask], fresh.act(new_obs)[mask])
    # full reset forgets the batch size
    policy.reset()
    assert policy.state is None
    assert policy.act(torch.zeros(2, OBS)).shape == (2, ACT)
    with pytest.raises(ValueError, match="batch size changed"):
        policy.act(torch.zeros(3, OBS))


def test_act_is_deterministic_and_stateful() -> None:
    a, b = random_policy(), random_policy()
    obs = torch.randn(3, OBS)
    first = a.act(obs)
    torch.testing.assert_close(first, b.act(obs), rtol=0, atol=0)
    assert not torch.allclose(a.act(obs), first)  # memory changes the answer


def test_save_load_roundtrip_is_small(tmp_path: Path) -> None:
    policy = random_policy(layers=2)
    out = policy.save(tmp_path / "pol")
    assert (out / "policy.pt").stat().st_size < 2 * 1024 * 1024
    loaded = Policy.load(out)
    obs = torch.randn(7, OBS)
    for _ in range(3):
        torch.testing.assert_close(loaded.act(obs), policy.act(obs), rtol=0, atol=0)


@pytest.mark.parametrize("layers", [1, 2])
def test_onnx_matches_eager_for_100_steps(tmp_path: Path, layers: int) -> None:
    policy = random_policy(layers=layers, hidden=128 if layers == 1 else 32)
    path = export_onnx(policy, tmp_path / "policy.onnx")
    onnx_policy = OnnxPolicy(path)
    g = torch.Generator().manual_seed(1)
    n = 5
    max_err = 0.0
    for t in range(100):
        obs = torch.randn(n, OBS, generator=g) * 2.0
        eager = policy.act(obs).numpy()
        ort = onnx_policy.act(obs.numpy())
        max_err = max(max_err, float(np.abs(eager - ort).max()))
        np.testing.assert_allclose(ort, eager, rtol=0, atol=1e-5, err_msg=f"step {t}")
        if t % 17 == 16:  # worlds finishing episodes
            mask = (torch.rand(n, generator=g) < 0.5).numpy()
            policy.reset(torch.from_numpy(mask))
            onnx_policy.reset(mask)
    h, c = policy.state  # type: ignore[misc]
    np.testing.assert_allclose(onnx_policy._h, h.numpy(), atol=1e-5)
    np.testing.assert_allclose(onnx_policy._c, c.numpy(), atol=1e-5)
    # batch size is dynamic
    single = OnnxPolicy(path)
    assert single.act(np.zeros((1, OBS), np.float32)).shape == (1, ACT)


def test_action_bound_travels_with_the_policy(tmp_path: Path) -> None:
    """The training clip is part of the policy: eager, reloaded and ONNX all clamp to it, and a
    folder without it in the arch takes it from the training config in meta.json."""
    free = random_policy()
    obs = torch.randn(64, OBS) * 5.0
    raw = free.act(obs)
    clip = float(raw.abs().quantile(0.5))  # half of the raw means lie beyond it
    bounded = random_policy()
    bounded.net.arch["action_clip"] = clip
    got = bounded.act(obs)
    torch.testing.assert_close(got, raw.clamp(-clip, clip), rtol=0, atol=0)
    assert float(got.abs().max()) <= clip < float(raw.abs().max())
    loaded = Policy.load(bounded.save(tmp_path / "pol"))
    assert loaded.net.arch["action_clip"] == clip
    onnx = OnnxPolicy(export_onnx(bounded, tmp_path / "p.onnx")).act(obs.numpy())
    assert float(np.abs(onnx).max()) <= clip + 1e-6
    # an older folder: no bound in the arch, the config's env.action_clip applies
    old = random_policy()
    old.meta["config"] = {"env": {"action_clip": clip}}
    out = old.save(tmp_path / "old")
    blob = torch.load(out / "policy.pt", weights_only=True)
    del blob["arch"]["action_clip"]
    torch.save(blob, out / "policy.pt")
    reloaded = Policy.load(out)
    torch.testing.assert_close(reloaded.act(obs), raw.clamp(-clip, clip), rtol=0, atol=0)


@pytest.mark.parametrize("normalized", [False, True])
def test_an_rsl_rl_actor_exports_and_reloads_with_its_own_actions(
    tmp_path: Path, normalized: bool
) -> None:
    """Oracle: the exported policy (from_rsl_actor), and the folder it saves to, act as the
    rsl-rl actor's mean does, step by step, with or without its observation normalizer."""
    from rsl_rl.models import RNNModel
    from tensordict import TensorDict

    torch.manual_seed(0)
    n, obs_dim = 3, 6
    actor = RNNModel(
        TensorDict({"policy": torch.zeros(n, obs_dim)}, batch_size=[n]), {"actor": ["policy"]},
        "actor", 2, hidden_dims=[16], obs_normalization=normalized, rnn_hidden_dim=8,
        distribution_cfg={"class_name": "rsl_rl.modules:GaussianDistribution", "init_std": 0.5},
    )  # fmt: skip
    g = torch.Generator().manual_seed(1)
    xs = [3.0 * torch.randn(n, obs_dim, generator=g) + 1.0 for _ in range(8)]
    if normalized:  # give the normalizer statistics that are not the identity
        for x in xs:
            actor.update_normalization(TensorDict({"policy": x}, batch_size=[n]))
    actor.eval()
    net = PolicyNet.from_rsl_actor(actor.state_dict(), "elu")
    Policy(net).save(tmp_path / "p")
    policies = [Policy(net), Policy.load(tmp_path / "p")]
    for p in policies:
        p.reset()
    actor.reset()
    with torch.no_grad():
        for x in xs:
            want = actor(TensorDict({"policy": x}, batch_size=[n]))
            for p in policies:
                torch.testing.assert_close(p.act(x), want, atol=1e-5, rtol=1e-5)


def test_a_malformed_policy_file_is_a_value_error_naming_it(tmp_path: Path) -> None:
    """A policy.pt without its arch, weights that do not fit it, a meta.json that is not an
    object or not JSON: one ValueError naming the file, not a KeyError from deep inside."""
    out = random_policy(hidden=16).save(tmp_path / "pol")
    good = torch.load(out / "policy.pt", weights_only=True)
    cases = {
        "no arch": ({k: v for k, v in good.items() if k != "arch"}, None, "KeyError"),
        "misfit": (good | {"arch": good["arch"] | {"rnn_hidden_dim": 8}}, None, "size mismatch"),
        "meta list": (good, "[]", "not a JSON object"),
        "meta junk": (good, "{junk", "not a JSON file"),
    }
    for name, (data, meta, message) in cases.items():
        d = tmp_path / name.replace(" ", "_")
        d.mkdir()
        torch.save(data, d / "policy.pt")
        (d / "meta.json").write_text(meta if meta is not None else (out / "meta.json").read_text())
        with pytest.raises(ValueError, match=message) as err:
            Policy.load(d)
        assert str(d) in str(err.value), name
