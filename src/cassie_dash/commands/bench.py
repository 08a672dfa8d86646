"""`cassie-dash bench train` (the training loop's samples/s against the task alone) and
`cassie-dash bench warp`: steps/s of the MuJoCo Warp backend (the device check of
docs/GPU.md), simulator alone or the whole running task on it, one JSON line per world count
as it finishes (a cut-off run keeps its rows). `bench sim|env` live in `cli.py`."""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass

import torch
import tyro

from cassie_dash.checks import check_ranges
from cassie_dash.cli import _table, command, emit_json, ticking
from cassie_dash.commands.train import TRAIN_SUBSTEPS, TrainRunArgs, campaign_ppo, training_model
from cassie_dash.tasks import registry
from cassie_dash.tasks.run import RunTaskConfig


@dataclass
class BenchWarpArgs:
    """Policy steps/s of WarpSim (set_targets + step), or of RunTask.step on it (--task)."""

    worlds: tuple[int, ...] = (1024, 4096, 8192)
    """World counts to time."""
    substeps: int = 12
    """Physics steps per policy step (12 = the training physics, `commands.train`)."""
    steps: int = 20
    """Timed policy steps per world count (after two warm-up steps)."""
    device: str = "cuda:0"
    """Warp/torch device."""
    task: bool = False
    """Time the whole running task (rewards, observations, resets) instead of the simulator."""

    def __post_init__(self) -> None:
        if not self.worlds:
            raise ValueError("bench warp.worlds: give at least one world count, e.g. --worlds 1024")
        checks = {"substeps": (self.substeps, 1, 1000), "steps": (self.steps, 1, 10**6)}
        checks |= {f"worlds[{i}]": (n, 1, 10**7) for i, n in enumerate(self.worlds)}
        check_ranges("bench warp", checks)


def _check_warp_device(device: str) -> None:
    """A torch device that exists here (CUDA: a GPU present), before Warp is loaded."""
    import torch

    try:
        dev = torch.device(device)
    except RuntimeError:
        raise ValueError(f"--device {device!r}: not a torch device (cuda:0, cpu, ...)") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"--device {device}: no CUDA device on this machine (try --device cpu)")


@command("bench warp", "policy steps/s of the MuJoCo Warp backend (GPU)")
def bench_warp_cmd(argv: list[str], prog: str) -> int:
    from cassie_dash.commands.common import guarded

    args = tyro.cli(BenchWarpArgs, args=argv, prog=prog)
    return guarded(lambda: _bench_warp(args))


def _bench_warp(args: BenchWarpArgs) -> int:
    _check_warp_device(args.device)
    for n in args.worlds:
        print(json.dumps(_bench_one(n, args.substeps, args.steps, args.device, args.task)))
        sys.stdout.flush()
    return 0


def _bench_one(n: int, substeps: int, steps: int, device: str, task: bool) -> dict:
    import time

    from cassie_dash.model.constants import NEUTRAL, NOMINAL_QPOS
    from cassie_dash.sim.warp import WarpSim

    cfg = training_model()
    t0 = time.perf_counter()
    sim = WarpSim(n, 1, cfg, device=device)
    dev = sim.device
    if task:
        from cassie_dash.tasks.run import RunTask, RunTaskConfig

        env = RunTask(RunTaskConfig(num_envs=n, substeps=substeps, model=cfg), sim=sim)
        gen = torch.Generator(device=dev).manual_seed(0)

        def one(k: int) -> None:
            env.step(0.3 * torch.randn(n, 10, generator=gen, device=dev))

    else:
        sim.reset(
            torch.arange(n, device=dev),
            torch.tensor(NOMINAL_QPOS).expand(n, -1),
            torch.zeros(n, sim.model.nv),
            torch.tensor(NEUTRAL).expand(n, -1),
        )
        base = torch.tensor(NEUTRAL, dtype=torch.float32, device=dev)
        phase = torch.arange(10, device=dev)

        def one(k: int) -> None:
            sim.set_targets((base + 0.15 * torch.sin(0.2 * k + phase)).expand(n, -1))
            sim.step(substeps)

    def sync() -> None:
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)

    for k in range(2):
        one(k)
    sync()
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    for k in range(steps):
        one(k)
    sync()
    dt = time.perf_counter() - t1
    return {
        "worlds": n,
        "substeps": substeps,
        "what": "task" if task else "sim",
        "steps_per_s": round(n * steps / dt, 1),
        "physics_steps_per_s": round(n * steps * substeps / dt),
        "setup_s": round(setup, 1),
        "device": str(dev),
    }


@dataclass
class BenchTrainArgs:
    """Whole-loop samples/s (collection + update) vs the task alone, same run."""

    quick: bool = False
    """Few iterations."""
    json: bool = False
    """Print one JSON object as the last line."""
    envs: int = TrainRunArgs.envs
    """Parallel worlds (default: `train run`'s)."""
    iterations: int | None = None
    """Timed iterations per mode (default: 3 with --quick, else 10)."""
    ab_collect_threads: bool = False
    """Also time iterations alternating 1 torch thread in collection (the default) against
    the update's count, side by side (`collect_1_thread_speedup`)."""

    def __post_init__(self) -> None:
        checks = {"envs": (self.envs, 1, 1_000_000)}
        if self.iterations is not None:
            checks["iterations"] = (self.iterations, 1, 100_000)
        check_ranges("bench train", checks)


@command("bench train", "training samples/s (collection + update) vs the task alone")
def bench_train_cmd(argv: list[str], prog: str) -> int:
    args = tyro.cli(BenchTrainArgs, args=argv, prog=prog)
    from cassie_dash.learn.bench import bench_ticks, bench_train

    def make_env():
        cfg = RunTaskConfig(num_envs=args.envs, substeps=TRAIN_SUBSTEPS, model=training_model())
        return registry.make("run", cfg)

    iterations = args.iterations or (3 if args.quick else 10)
    with ticking("bench train", bench_ticks(iterations, 1, args.ab_collect_threads)) as tick:
        row = bench_train(
            make_env,
            campaign_ppo(),
            iterations=iterations,
            ab_collect_threads=args.ab_collect_threads,
            tick=tick,
        )
    flat = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}
    _table([flat])
    if args.json:
        emit_json(flat)
    sys.stdout.flush()
    return 0
