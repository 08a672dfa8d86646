"""Test-wide settings: one torch thread (tensors here are small, and the simulator already
uses the cores; more threads only oversubscribe a 2-core machine)."""

from __future__ import annotations

import torch

torch.set_num_threads(1)
