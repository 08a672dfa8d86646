"""ONNX export of the LSTM actor with explicit recurrent state.

Graph: ``obs (N, D), h_in (L, N, H), c_in (L, N, H) -> actions (N, A), h_out, c_out``, batch ``N``
dynamic. The observation normalizer is folded into the first LSTM layer's input weights:
``W' = W / (std + eps)`` and ``b' = b - W' @ mean``.
"""

from __future__ import annotations

import contextlib
import copy
import io
import logging
import os
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch
from torch import nn

from cassie_dash.io import atomic_write
from cassie_dash.learn.policy import Policy, PolicyNet

INPUT_NAMES = ("obs", "h_in", "c_in")
OUTPUT_NAMES = ("actions", "h_out", "c_out")


class _StepGraph(nn.Module):
    """Export wrapper; the normalizer is either folded away or kept as ops."""

    def __init__(self, net: PolicyNet, fold: bool) -> None:
        super().__init__()
        self.fold = fold
        self.net = fold_normalizer(net) if fold else copy.deepcopy(net)
        self.net.eval()

    def forward(
        self, obs: torch.Tensor, h_in: torch.Tensor, c_in: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        x = obs if self.fold else self.net.normalize(obs)
        out, (h, c) = self.net.lstm(x.unsqueeze(0), (h_in, c_in))
        return self.net.bound(self.net.head(out.squeeze(0))), h, c


@torch.no_grad()
def fold_normalizer(net: PolicyNet) -> PolicyNet:
    """Copy of ``net`` whose first LSTM layer absorbs the normalizer (normalizer -> identity)."""
    folded = copy.deepcopy(net).cpu()
    scale = 1.0 / (folded.obs_std.double() + folded.norm_eps)
    w = folded.lstm.weight_ih_l0.double() * scale.unsqueeze(0)
    b = folded.lstm.bias_ih_l0.double() - w @ folded.obs_mean.double()
    folded.lstm.weight_ih_l0.copy_(w.float())
    folded.lstm.bias_ih_l0.copy_(b.float())
    folded.obs_mean.zero_()
    folded.obs_std.fill_(1.0)
    folded.norm_eps = 0.0
    folded.arch["norm_eps"] = 0.0
    return folded


@contextlib.contextmanager
def _quiet_export() -> Iterator[None]:
    """Silence the exporter's progress prints, warnings and "torchvision missing" logs."""
    log = logging.getLogger("torch.onnx")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            yield
    finally:
        log.setLevel(level)


def export_onnx(
    policy: Policy | PolicyNet | str | os.PathLike,
    path: str | os.PathLike,
    fold: bool = True,
    opset: int = 18,
) -> Path:
    """Export a policy to a single-file ONNX model; returns the path."""
    if isinstance(policy, (str, os.PathLike)):
        policy = Policy.load(policy)
    net = copy.deepcopy(policy.net if isinstance(policy, Policy) else policy).cpu()
    graph = _StepGraph(net, fold).eval()
    n = 2
    args = (torch.zeros(n, net.obs_dim), *net.zero_state(n))
    batch = torch.export.Dim("batch", min=1)
    path = Path(path)

    def write(tmp: str) -> None:  # atomically: a failed export leaves no half-written file
        torch.onnx.export(
            graph,
            args,
            tmp,
            input_names=list(INPUT_NAMES),
            output_names=list(OUTPUT_NAMES),
            dynamic_shapes={"obs": {0: batch}, "h_in": {1: batch}, "c_in": {1: batch}},
            opset_version=opset,
            dynamo=True,
            external_data=False,
            verbose=False,
        )

    with _quiet_export():
        atomic_write(path, write)
    return path


class OnnxPolicy:
    """onnxruntime twin of ``Policy``: stateful, batched ``act`` on numpy arrays."""

    def __init__(self, path: str | os.PathLike, num_threads: int = 1) -> None:
        """Open ``path`` with onnxruntime on the CPU."""
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = num_threads
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        shapes = {i.name: i.shape for i in self.session.get_inputs()}
        self.obs_dim = int(shapes["obs"][1])
        self.num_layers, self.hidden_dim = int(shapes["h_in"][0]), int(shapes["h_in"][2])
        self._h: np.ndarray | None = None
        self._c: np.ndarray | None = None

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Zero the state of all worlds, or of those where ``mask`` is true."""
        if mask is None or self._h is None or self._c is None:
            self._h = self._c = None
            return
        mask = np.asarray(mask, dtype=bool).reshape(-1)
        self._h[:, mask] = 0.0
        self._c[:, mask] = 0.0

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Mean action for ``obs (N, D)``; advances the state."""
        obs = np.ascontiguousarray(obs, dtype=np.float32)
        if self._h is None or self._c is None:
            shape = (self.num_layers, obs.shape[0], self.hidden_dim)
            self._h = np.zeros(shape, np.float32)
            self._c = np.zeros(shape, np.float32)
        actions, self._h, self._c = self.session.run(
            list(OUTPUT_NAMES), {"obs": obs, "h_in": self._h, "c_in": self._c}
        )
        return actions
