"""Deployment-side policy: a compact LSTM actor with its normalizer, and a stateful batched API.

A policy folder holds ``policy.pt`` (weights-only: architecture + actor/normalizer state, no
optimizer) and ``meta.json`` (observation layout, dims, config, samples, wall-clock, git commit and
an eval-table placeholder). ``Policy.load`` also accepts a training checkpoint directly.
"""

from __future__ import annotations

import datetime
import json
import os
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from rsl_rl.utils import resolve_nn_activation
from torch import nn

from cassie_dash.io import atomic_write_text, read_json
from cassie_dash.learn.checkpoint import CHECKPOINT_FORMAT, atomic_save, load_torch_file

POLICY_FORMAT = "cassie_dash.policy/1"
POLICY_FILE = "policy.pt"
META_FILE = "meta.json"
NORM_EPS = 1e-2  # rsl_rl EmpiricalNormalization default

ObsLayout = Sequence[tuple[str, int]] | Mapping[str, int]
"""Observation layout: ordered (name, dim) pairs, or an ordered name -> dim mapping."""


class PolicyNet(nn.Module):
    """normalize -> LSTM -> MLP head -> mean action, clamped to the training bound; one step
    at a time.

    The bound (``action_clip``, the task's clip of PD-target offsets during training) belongs
    to the policy, not to whichever environment runs it: raw means beyond it never had an
    effect in training, so deployment must clip the same way (ONNX included)."""

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        rnn_hidden_dim: int = 128,
        rnn_num_layers: int = 1,
        hidden_dims: Sequence[int] = (128, 128),
        activation: str = "elu",
        norm_eps: float = NORM_EPS,
        action_clip: float | None = None,
    ) -> None:
        """Build an actor with the same layer layout as rsl_rl's ``RNNModel``; ``action_clip``
        None means unbounded."""
        super().__init__()
        self.arch = {
            "obs_dim": int(obs_dim),
            "action_dim": int(action_dim),
            "rnn_hidden_dim": int(rnn_hidden_dim),
            "rnn_num_layers": int(rnn_num_layers),
            "hidden_dims": [int(d) for d in hidden_dims],
            "activation": str(activation),
            "norm_eps": float(norm_eps),
            "action_clip": None if action_clip is None else float(action_clip),
        }
        self.norm_eps = float(norm_eps)
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_std", torch.ones(obs_dim))
        self.lstm = nn.LSTM(obs_dim, rnn_hidden_dim, rnn_num_layers)
        layers: list[nn.Module] = []
        dims = [rnn_hidden_dim, *hidden_dims]
        for d_in, d_out in zip(dims[:-1], dims[1:], strict=True):
            layers += [nn.Linear(d_in, d_out), resolve_nn_activation(activation)]
        layers.append(nn.Linear(dims[-1], action_dim))
        self.head = nn.Sequential(*layers)

    @property
    def obs_dim(self) -> int:
        """Observation size."""
        return self.arch["obs_dim"]

    @property
    def action_dim(self) -> int:
        """Action size."""
        return self.arch["action_dim"]

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        """Apply the running-statistics normalizer."""
        return (obs - self.obs_mean) / (self.obs_std + self.norm_eps)

    def forward(
        self, obs: torch.Tensor, h: torch.Tensor, c: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One step: ``obs (N, D), h/c (L, N, H) -> actions (N, A), h, c``."""
        out, (h, c) = self.lstm(self.normalize(obs).unsqueeze(0), (h, c))
        return self.bound(self.head(out.squeeze(0))), h, c

    def bound(self, actions: torch.Tensor) -> torch.Tensor:
        """Clamp to ``action_clip`` (if set)."""
        clip = self.arch["action_clip"]
        return actions if clip is None else actions.clamp(-clip, clip)

    def zero_state(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Zero LSTM state for ``n`` worlds."""
        shape = (self.arch["rnn_num_layers"], n, self.arch["rnn_hidden_dim"])
        p = self.obs_mean
        return torch.zeros(shape, device=p.device), torch.zeros(shape, device=p.device)

    @classmethod
    def from_rsl_actor(
        cls,
        state: Mapping[str, torch.Tensor],
        activation: str,
        action_clip: float | None = None,
    ) -> PolicyNet:
        """Build from an rsl_rl ``RNNModel`` (LSTM + Gaussian) actor state dict."""
        if "rnn.rnn.weight_ih_l0" not in state:
            raise ValueError("actor state dict has no LSTM (rnn.rnn.weight_ih_l0)")
        w_ih = state["rnn.rnn.weight_ih_l0"]
        hidden, obs_dim = w_ih.shape[0] // 4, w_ih.shape[1]
        layers = sum(1 for k in state if k.startswith("rnn.rnn.weight_ih_l"))
        mlp = sorted(
            (int(k.split(".")[1]), v)
            for k, v in state.items()
            if k.startswith("mlp.") and "weight" in k
        )
        dims = [w.shape[0] for _, w in mlp]
        net = cls(obs_dim, dims[-1], hidden, layers, dims[:-1], activation, NORM_EPS, action_clip)
        new = {
            f"lstm.{k[len('rnn.rnn.') :]}": v for k, v in state.items() if k.startswith("rnn.rnn.")
        }
        new |= {f"head.{k[len('mlp.') :]}": v for k, v in state.items() if k.startswith("mlp.")}
        if "obs_normalizer._mean" in state:
            new["obs_mean"] = state["obs_normalizer._mean"].reshape(-1)
            new["obs_std"] = state["obs_normalizer._std"].reshape(-1)
        else:  # obs_normalization=False -> identity
            net.norm_eps = net.arch["norm_eps"] = 0.0
            new["obs_mean"] = torch.zeros(obs_dim)
            new["obs_std"] = torch.ones(obs_dim)
        net.load_state_dict(new)
        return net


def normalize_layout(layout: ObsLayout | None, obs_dim: int) -> list[dict[str, Any]]:
    """Layout as ``[{"name", "dim"}]``; checks the dims add up to ``obs_dim``."""
    if layout is None:
        return [{"name": "policy", "dim": obs_dim}]
    items = layout.items() if isinstance(layout, Mapping) else layout
    out = [{"name": str(n), "dim": int(d)} for n, d in items]
    total = sum(x["dim"] for x in out)
    if total != obs_dim:
        raise ValueError(f"observation layout sums to {total} dims but the policy takes {obs_dim}")
    return out


def git_commit(path: str | Path | None = None) -> str | None:
    """HEAD commit of the repository containing ``path`` (suffix "+dirty" if modified)."""
    cwd = Path(path or __file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=5
        )
        if sha.returncode:
            return None
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return sha.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


class Policy:
    """Batched, stateful, deterministic inference: ``act(obs (N, D)) -> actions (N, A)``."""

    def __init__(self, net: PolicyNet, meta: Mapping[str, Any] | None = None) -> None:
        """Wrap a ``PolicyNet``; ``meta`` is the content of ``meta.json``."""
        self.net = net.eval()
        self.meta: dict[str, Any] = dict(meta or {})
        self._state: tuple[torch.Tensor, torch.Tensor] | None = None

    @property
    def obs_dim(self) -> int:
        """Observation size."""
        return self.net.obs_dim

    @property
    def action_dim(self) -> int:
        """Action size."""
        return self.net.action_dim

    @property
    def device(self) -> torch.device:
        """Device of the weights."""
        return self.net.obs_mean.device

    @property
    def state(self) -> tuple[torch.Tensor, torch.Tensor] | None:
        """Current ``(h, c)`` of shape ``(L, N, H)``; None before the first ``act``."""
        return self._state

    def to(self, device: str | torch.device) -> Policy:
        """Move weights and state."""
        self.net.to(device)
        if self._state is not None:
            self._state = (self._state[0].to(device), self._state[1].to(device))
        return self

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Zero the LSTM state of all worlds, or only where ``mask`` (N,) is true."""
        if mask is None or self._state is None:
            self._state = None
            return
        mask = torch.as_tensor(mask, device=self.device).view(-1).bool()
        if mask.shape[0] != self._state[0].shape[1]:
            raise ValueError(
                f"reset mask has {mask.shape[0]} entries, state has {self._state[0].shape[1]}"
            )
        m = mask.view(1, -1, 1)
        self._state = (self._state[0].masked_fill(m, 0.0), self._state[1].masked_fill(m, 0.0))

    @torch.no_grad()
    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """Mean action for a batch of observations; advances the LSTM state."""
        obs = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(f"expected obs of shape (N, {self.obs_dim}), got {tuple(obs.shape)}")
        if self._state is None:
            self._state = self.net.zero_state(obs.shape[0])
        elif (n := self._state[0].shape[1]) != obs.shape[0]:
            raise ValueError(f"batch size changed from {n} to {obs.shape[0]}; call reset() first")
        actions, h, c = self.net(obs, *self._state)
        self._state = (h, c)
        return actions

    # --- persistence ---------------------------------------------------------------------
    def save(self, out_dir: str | Path) -> Path:
        """Write ``policy.pt`` and ``meta.json`` into ``out_dir``."""
        out_dir = Path(out_dir)
        net = self.net
        state = {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}
        atomic_save(
            {"format": POLICY_FORMAT, "arch": dict(net.arch), "state_dict": state},
            out_dir / POLICY_FILE,
        )
        meta = {
            "format": POLICY_FORMAT,
            **self.meta,
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
        }
        meta["arch"] = dict(net.arch)
        atomic_write_text(out_dir / META_FILE, json.dumps(meta, indent=2, default=str) + "\n")
        return out_dir

    @classmethod
    def load(
        cls, path: str | os.PathLike, device: str | torch.device = "cpu", obs_dim: int | None = None
    ) -> Policy:
        """Load a policy folder, a ``policy.pt`` or a training checkpoint.

        Args:
            path: Folder with ``policy.pt`` + ``meta.json``, or a ``.pt`` file.
            device: Where to put the weights.
            obs_dim: If given, the observation size the caller will feed; a mismatch raises.
        """
        path = Path(path)
        if path.is_dir():
            for name in (POLICY_FILE, META_FILE):
                if not (path / name).is_file():
                    raise FileNotFoundError(f"policy folder {path} has no {name}")
            path = path / POLICY_FILE
        data = load_torch_file(path)
        fmt = data.get("format") if isinstance(data, dict) else None
        try:
            net, meta = _build(data, fmt, path)
        except (KeyError, TypeError, AttributeError, RuntimeError, json.JSONDecodeError) as e:
            raise ValueError(
                f"{path}: a {fmt} file that does not load ({type(e).__name__}: {e})"
            ) from None
        check_obs_dim(meta, net.obs_dim, path)
        if obs_dim is not None and obs_dim != net.obs_dim:
            raise ValueError(
                f"policy {path} takes {net.obs_dim} observations, the caller has {obs_dim}"
            )
        return cls(net.to(device), meta)


def _build(data: Any, fmt: str | None, path: Path) -> tuple[PolicyNet, dict[str, Any]]:
    """The network and meta of a loaded policy file or checkpoint (KeyError and the like where
    a file of that format lacks what it must hold)."""
    if fmt == POLICY_FORMAT:
        arch = data["arch"]
        net = PolicyNet(
            arch["obs_dim"],
            arch["action_dim"],
            arch["rnn_hidden_dim"],
            arch["rnn_num_layers"],
            arch["hidden_dims"],
            arch["activation"],
            arch["norm_eps"],
        )
        net.load_state_dict(data["state_dict"])
        meta_path = path.with_name(META_FILE)
        meta = read_json(meta_path, "policy meta") if meta_path.is_file() else {}
        if not isinstance(meta, dict):
            raise ValueError(f"{meta_path}: not a JSON object of the policy's metadata")
        # folders written before the bound was part of the arch: the training config's
        clip = arch.get("action_clip", training_action_clip(meta.get("config", {})))
        net.arch["action_clip"] = None if clip is None else float(clip)
    elif fmt == CHECKPOINT_FORMAT:
        config = json.loads(data["config_json"])
        activation = config.get("ppo", {}).get("activation", "elu")
        clip = training_action_clip(config)
        net = PolicyNet.from_rsl_actor(data["actor_state_dict"], activation, clip)
        meta = meta_from_checkpoint(data, net)
    else:
        raise ValueError(f"{path} is neither a policy nor a training checkpoint (format={fmt!r})")
    return net, meta


def training_action_clip(config: Mapping[str, Any]) -> float | None:
    """The action clip of the task a policy was trained on (``config["env"]``), if recorded."""
    clip = config.get("env", {}).get("action_clip") if isinstance(config, Mapping) else None
    return None if clip is None else float(clip)


def check_obs_dim(meta: Mapping[str, Any], obs_dim: int, path: str | Path) -> None:
    """Refuse a policy whose meta disagrees with its weights."""
    if "obs_dim" in meta and int(meta["obs_dim"]) != obs_dim:
        raise ValueError(
            f"{path}: meta.json says obs_dim={meta['obs_dim']}, weights take {obs_dim}"
        )
    layout = meta.get("obs_layout")
    if layout:
        total = sum(int(x["dim"]) for x in layout)
        if total != obs_dim:
            raise ValueError(
                f"{path}: meta.json obs_layout sums to {total}, weights take {obs_dim}"
            )


def meta_from_checkpoint(data: Mapping[str, Any], net: PolicyNet) -> dict[str, Any]:
    """Metadata carried by a training checkpoint."""
    config = json.loads(data["config_json"])
    return {
        "obs_layout": data.get("obs_layout") or normalize_layout(None, net.obs_dim),
        "obs_dim": net.obs_dim,
        "action_dim": net.action_dim,
        "config": config,
        "iteration": int(data["iteration"]),
        "samples": int(data["samples"]),
        "wall_s": float(data["wall_s"]),
        "git_commit": data.get("git_commit"),
    }


def export_policy(
    checkpoint: str | os.PathLike,
    out_dir: str | os.PathLike,
    obs_layout: ObsLayout | None = None,
    extra_meta: Mapping[str, Any] | None = None,
    onnx: bool = True,
) -> Path:
    """Write a policy folder (``policy.pt``, ``meta.json``, optionally ``policy.onnx``).

    Args:
        checkpoint: Training checkpoint (or ``latest.pt``).
        out_dir: Destination folder.
        obs_layout: Names and dims of the actor observation, in order; must sum to the obs dim.
        extra_meta: Extra JSON-able entries merged into ``meta.json``.
        onnx: Also export ``policy.onnx`` (normalizer folded in).
    """
    policy = Policy.load(checkpoint)
    meta = policy.meta
    if obs_layout is not None:
        meta["obs_layout"] = normalize_layout(obs_layout, policy.obs_dim)
    meta["source_checkpoint"] = str(Path(checkpoint).resolve())
    meta["exported_utc"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    meta["git_commit"] = meta.get("git_commit") or git_commit()
    meta.setdefault("eval", {"status": "not evaluated", "table": []})
    meta |= dict(extra_meta or {})
    out = policy.save(out_dir)
    if onnx:
        from cassie_dash.learn.export import export_onnx

        export_onnx(policy, out / "policy.onnx")
    else:  # an earlier export's ONNX would disagree with the new policy.pt
        (out / "policy.onnx").unlink(missing_ok=True)
    return out
