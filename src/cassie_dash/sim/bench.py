"""Simulator benchmark: our batched step vs the ceiling, side by side in one run.

Ceiling = plain `mujoco.mj_step(m, d, nstep)` loops over the same worlds, split over the same
number of Python threads (mj_step releases the GIL), from the same start states with the same
PD targets: the same physics work without our batching, sensors-to-torch or bookkeeping.
Ours = `CpuSim.set_targets` + `CpuSim.step(substeps)` (which also reads every world's state
into torch tensors). Steps are policy steps (one policy step = `substeps` physics steps).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import mujoco
import numpy as np
import torch

from cassie_dash.model.constants import NEUTRAL, NOMINAL_QPOS
from cassie_dash.sim.cpu import CpuSim


def _targets(n: int, k: int) -> np.ndarray:
    """Deterministic, gently varying PD targets so the robot moves (not a static hold)."""
    t = k * 0.025
    wave = 0.15 * np.sin(2 * np.pi * 1.5 * t + np.arange(10))
    return np.asarray(NEUTRAL)[None] + wave[None] + np.zeros((n, 1))


def ceiling(model: mujoco.MjModel, n: int, threads: int, steps: int, substeps: int) -> float:
    """Policy steps/s of plain mj_step loops over n worlds on `threads` threads."""
    datas = [mujoco.MjData(model) for _ in range(n)]
    for d in datas:
        d.qpos[:] = NOMINAL_QPOS
        d.ctrl[:] = NEUTRAL
        mujoco.mj_forward(model, d)
    chunks = [datas[i::threads] for i in range(threads)]
    barrier = threading.Barrier(threads + 1)

    def work(chunk: list[mujoco.MjData]) -> None:
        barrier.wait()
        for k in range(steps):
            tgt = _targets(1, k)[0]
            for d in chunk:
                d.ctrl[:] = tgt
                mujoco.mj_step(model, d, nstep=substeps)
        barrier.wait()

    pool = [threading.Thread(target=work, args=(c,)) for c in chunks]
    for p in pool:
        p.start()
    barrier.wait()
    t0 = time.perf_counter()
    barrier.wait()
    dt = time.perf_counter() - t0
    for p in pool:
        p.join()
    return n * steps / dt


def ours(n: int, threads: int, steps: int, substeps: int) -> tuple[float, float]:
    """(policy steps/s, MB allocated per world) of CpuSim (MjData buffer + arena)."""
    sim = CpuSim(n, threads)
    mb = (sim.model.nbuffer + sim.model.narena) / 2**20
    ids = torch.arange(n)
    sim.reset(
        ids,
        torch.tensor(NOMINAL_QPOS).expand(n, -1),
        torch.zeros(n, sim.model.nv),
        torch.tensor(NEUTRAL).expand(n, -1),
    )
    t0 = time.perf_counter()
    for k in range(steps):
        sim.set_targets(torch.from_numpy(_targets(n, k)))
        sim.step(substeps)
    dt = time.perf_counter() - t0
    return n * steps / dt, mb


def bench_sim(
    ns: tuple[int, ...] = (1, 16, 64, 256),
    threads: tuple[int, ...] = (1, 2),
    seconds: float = 1.0,
    substeps: int = 50,
    repeats: int = 2,
    tick: Callable[[], None] | None = None,
) -> list[dict]:
    """Rows of {n, threads, steps_per_s, ceiling_steps_per_s, ratio, mb_per_world}.

    `seconds` of simulated time per measurement; ours and the ceiling alternate `repeats`
    times and the best of each is kept (the machine is shared and noisy). `tick` is called
    after each pair (len(ns) x len(threads) x repeats calls), between timed sections."""
    model = CpuSim(1, 1).model
    steps = max(1, round(seconds / (substeps * model.opt.timestep)))
    rows = []
    for n in ns:
        for th in threads:
            best_o, best_c, mb = 0.0, 0.0, 0.0
            for _ in range(repeats):
                o, mb = ours(n, th, steps, substeps)
                c = ceiling(model, n, th, steps, substeps)
                best_o, best_c = max(best_o, o), max(best_c, c)
                if tick:
                    tick()
            rows.append(
                {
                    "n": n,
                    "threads": th,
                    "steps_per_s": round(best_o, 1),
                    "ceiling_steps_per_s": round(best_c, 1),
                    "ratio": round(best_o / best_c, 3),
                    "mb_per_world": round(mb, 3),
                }
            )
    return rows
