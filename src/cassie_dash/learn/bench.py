"""Training-loop throughput: whole loop vs env-only rates, and where the time goes."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import replace
from statistics import median
from time import perf_counter
from typing import Any

import torch
from rsl_rl.env import VecEnv

from cassie_dash.learn.config import PPOConfig, TrainConfig
from cassie_dash.learn.runner import Runner


def bench_train(
    make_env: Callable[[], VecEnv],
    cfg: PPOConfig | None = None,
    iterations: int = 5,
    warmup: int = 1,
    seed: int = 0,
    ab_collect_threads: bool = False,
    tick: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Measure one env three ways in the same process.

    1. ``train``: full PPO iterations (rollout with sampling + storage, then update).
    2. ``env_policy``: the same number of steps with deterministic actor inference only.
    3. ``env_random``: the same number of steps with random Gaussian actions (std ``init_std``).

    Args:
        make_env: Builds the env (called once).
        cfg: PPO config (defaults to ``PPOConfig()``).
        iterations: Timed iterations per mode (each ``num_steps_per_env`` steps).
        warmup: Untimed training iterations first.
        seed: Seed of the random-action generator.
        ab_collect_threads: Also time iterations alternating between one torch thread while
            collecting (``TrainConfig.collect_threads=1``) and the update's count (0), on the
            same runner and worlds, so both see the same host.
        tick: Called after each iteration's worth of steps of every mode (`bench_ticks`
            calls), between timed sections.

    Returns:
        Flat dict: samples/s per mode, per-iteration seconds of env step / policy inference /
        update, and the setup (worlds, steps, threads).
    """
    cfg = cfg or PPOConfig()
    tick = tick or (lambda: None)
    env = make_env()
    with tempfile.TemporaryDirectory() as tmp:
        runner = Runner(env, cfg, TrainConfig(num_envs=env.num_envs, out_dir=tmp, progress=False))
    n, steps = env.num_envs, cfg.num_steps_per_env
    update_threads = torch.get_num_threads()
    per_iter = n * steps
    runner.alg.train_mode()
    for _ in range(warmup):
        runner.train_iteration()
        tick()

    totals = {"collect_s": 0.0, "env_s": 0.0, "policy_s": 0.0, "update_s": 0.0}
    t0 = perf_counter()
    for _ in range(iterations):
        timing = runner.train_iteration()
        assert timing is not None
        for k in totals:
            totals[k] += timing[k]
        tick()  # (a few microseconds inside the timed loop of seconds-long iterations)
    train_s = perf_counter() - t0

    ab = _ab_collect_threads(runner, iterations, tick) if ab_collect_threads else {}

    # env + deterministic inference, no storage/update (threads as in collection)
    if runner.train_cfg.collect_threads > 0:
        torch.set_num_threads(runner.train_cfg.collect_threads)
    actor = runner.alg.get_policy()
    actor.reset()
    obs = env.get_observations().to(runner.device)
    inf_env_s = inf_pol_s = 0.0
    with torch.inference_mode():
        for k in range(iterations * steps):
            tp = perf_counter()
            actions = actor(obs)
            te = perf_counter()
            obs, _, dones, _ = env.step(actions.to(env.device))
            tn = perf_counter()
            obs, dones = obs.to(runner.device), dones.to(runner.device)
            actor.reset(dones)
            inf_pol_s += te - tp + perf_counter() - tn
            inf_env_s += tn - te
            if k % steps == steps - 1:
                tick()

    # env + random actions
    gen = torch.Generator(device=env.device).manual_seed(seed)
    rnd_env_s = 0.0
    with torch.inference_mode():
        for k in range(iterations * steps):
            actions = cfg.init_std * torch.randn(
                n, env.num_actions, generator=gen, device=env.device
            )
            te = perf_counter()
            env.step(actions)
            rnd_env_s += perf_counter() - te
            if k % steps == steps - 1:
                tick()
    torch.set_num_threads(update_threads)  # the caller's count again, as train_iteration does

    samples = iterations * per_iter
    return {
        "num_envs": n,
        "num_steps_per_env": steps,
        "iterations": iterations,
        "torch_threads": update_threads,
        "collect_threads": runner.train_cfg.collect_threads,
        "train_samples_per_s": samples / train_s,
        "env_policy_samples_per_s": samples / (inf_env_s + inf_pol_s),
        "env_random_samples_per_s": samples / rnd_env_s,
        "train_iteration_s": train_s / iterations,
        "train_env_step_s": totals["env_s"] / iterations,
        "train_policy_s": totals["policy_s"] / iterations,
        "train_update_s": totals["update_s"] / iterations,
        "train_other_s": (train_s - sum(totals[k] for k in ("collect_s", "update_s"))) / iterations,
        "inference_env_step_s": inf_env_s / iterations,
        "inference_policy_s": inf_pol_s / iterations,
        "random_env_step_s": rnd_env_s / iterations,
        **ab,
    }


def bench_ticks(iterations: int, warmup: int = 1, ab_collect_threads: bool = False) -> int:
    """How many times `bench_train` calls its `tick`."""
    return warmup + 3 * iterations + (2 * iterations if ab_collect_threads else 0)


def _ab_collect_threads(
    runner: Runner, iterations: int, tick: Callable[[], None]
) -> dict[str, float]:
    """Median iteration time with 1 torch thread in collection vs the update's count,
    alternating iteration by iteration."""
    times: dict[int, list[float]] = {1: [], 0: []}
    base = runner.train_cfg
    for i in range(2 * iterations):
        k = 1 if i % 2 == 0 else 0
        runner.train_cfg = replace(base, collect_threads=k)
        t = perf_counter()
        runner.train_iteration()
        times[k].append(perf_counter() - t)
        tick()
    runner.train_cfg = base
    one, same = median(times[1]), median(times[0])
    return {
        "collect_1_thread_iteration_s": one,
        "collect_update_threads_iteration_s": same,
        "collect_1_thread_speedup": same / one,
    }
