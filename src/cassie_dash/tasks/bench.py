"""Task benchmark: full task steps/s vs the simulator alone on the same worlds, same run.

Task = `RunTask.step` (clip, targets, physics, clock, state, reward, terminations, resets,
observations with noise, randomization at reset). Simulator-only = `CpuSim.set_targets` +
`CpuSim.step` on the same worlds with the same actions. The ratio is what the task costs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import torch

from cassie_dash.tasks.run import RunTask, RunTaskConfig


def bench_env(
    n: int = 64,
    threads: int = 2,
    steps: int = 200,
    repeats: int = 2,
    tick: Callable[[], None] | None = None,
) -> dict:
    """{n, threads, task_steps_per_s, sim_steps_per_s, ratio} (best of `repeats`, alternating);
    `tick` is called after each timed block (2 x repeats calls), outside the timing."""
    tick = tick or (lambda: None)
    cfg = replace(RunTaskConfig(), num_envs=n, nthread=threads)
    env = RunTask(cfg)
    g = torch.Generator().manual_seed(0)
    actions = [0.3 * torch.randn((n, 10), generator=g) for _ in range(steps)]
    best_task = best_sim = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        best_task = max(best_task, n * steps / (time.perf_counter() - t0))
        tick()
        env.reset()
        t0 = time.perf_counter()
        for a in actions:
            env.sim.set_targets(env.neutral + a)
            env.sim.step(cfg.substeps)
        best_sim = max(best_sim, n * steps / (time.perf_counter() - t0))
        tick()
        env.reset()
    return {
        "n": n,
        "threads": threads,
        "task_steps_per_s": round(best_task, 1),
        "sim_steps_per_s": round(best_sim, 1),
        "ratio": round(best_task / best_sim, 3),
    }
