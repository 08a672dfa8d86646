"""Batched measurement rollouts shared by the gait search and the mechanics study.

`FixedStartRun` gives every world the same start (nominal stand, at rest, phase 0);
`map_chunks` runs chunks of worlds here or as Ray tasks with one progress bar; `concat` puts
the chunk results back in grid order.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from rich.progress import Progress

from cassie_dash.analysis.chunk_cache import ChunkCache
from cassie_dash.analysis.rollout import ActorPolicy, eval_config
from cassie_dash.model.mjcf import ModelConfig
from cassie_dash.tasks.env import POLICY_DT
from cassie_dash.tasks.run import RunTask


def substeps_for(physics_dt: float, hold: int = 1) -> int:
    """Physics steps per env step so that `hold` env steps make one 40 Hz policy step."""
    n = POLICY_DT / physics_dt / hold if physics_dt > 0 and hold >= 1 else 0.0
    if abs(n - round(n)) > 1e-6 or round(n) < 1:  # also for NaN
        near = f" (the nearest: {POLICY_DT / hold / round(n)!r})" if round(n) >= 1 else ""
        raise ValueError(
            f"physics_dt={physics_dt} s with {hold} records per policy step: "
            f"{POLICY_DT} s must be a whole multiple of physics_dt * {hold}{near}"
        )
    return round(n)


class FixedStartRun(RunTask):
    """The running task with one start for all worlds: nominal stand, at rest, phase 0."""

    def _start_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        n = int(ids.numel())
        return self.nominal_qpos.expand(n, -1).clone(), torch.zeros(n, self.sim.model.nv)

    def _reset_task(self, ids: torch.Tensor) -> None:
        super()._reset_task(ids)
        self.phase[ids] = 0.0
        self._update_swing()


def measurement_env(
    n: int, physics_dt: float, nthread: int, hold: int = 1, policy: Any = None
) -> FixedStartRun:
    """A deterministic fixed-start env of n worlds recording `hold` times per policy step, with
    the PD interface `policy` was trained with."""
    sub = substeps_for(physics_dt, hold)
    policies = [policy] if policy is not None else []
    model = ModelConfig(physics_dt)
    return FixedStartRun(
        eval_config(n, nthread=nthread, substeps=sub, model=model, policies=policies)
    )


def ramp_fn(speed: torch.Tensor, ramp: torch.Tensor, on_step: Callable[[], None] | None = None):
    """speed_fn(t) for `rollout`: each world's command ramps to its speed over its `ramp` steps."""

    def fn(t: int) -> torch.Tensor:
        if on_step is not None:
            on_step()
        return speed * ((t + 1) / ramp.clamp(min=1)).clamp(max=1.0)

    return fn


def chunks_by_settle(settle: np.ndarray, max_worlds: int) -> list[np.ndarray]:
    """Indices in settle order, cut into chunks of <= max_worlds (short rollouts together)."""
    if max_worlds < 1:
        raise ValueError(f"max_worlds={max_worlds}: need >= 1")
    order = np.argsort(settle, kind="stable")
    return [order[i : i + max_worlds] for i in range(0, len(order), max_worlds)]


def map_chunks(
    fn: Callable[..., dict[str, np.ndarray]],
    policy: ActorPolicy,
    jobs: list[dict[str, Any]],
    steps: list[int],
    label: str,
    progress: bool = True,
    ray_address: str | None = None,
    cache: ChunkCache | None = None,
) -> list[dict[str, np.ndarray]]:
    """fn(policy, **job) for every job, in turn here or as Ray tasks, with a progress bar over
    world-steps (`steps[i]` per world of job i); results in job order. With a `cache`, jobs it
    holds are taken from it and every finished job is saved to it as it ends (a resume)."""
    sizes = [len(j["speed"]) for j in jobs]
    outs: list = [None] * len(jobs)
    if cache is not None:
        for i, job in enumerate(jobs):
            outs[i] = cache.load(i, job)
    todo = [i for i in range(len(jobs)) if outs[i] is None]
    held = [i for i in range(len(jobs)) if outs[i] is not None]
    if held and progress:
        print(f"{label}: resuming, {len(held)} of {len(jobs)} chunks from {cache.folder}")
    with Progress(disable=not progress) as bar:
        total = sum(n * s for n, s in zip(sizes, steps, strict=True))
        finished = sum(sizes[i] * steps[i] for i in held)
        worlds = sum(sizes[i] for i in held)
        task = bar.add_task(f"{label}: {worlds}/{sum(sizes)} rollouts", total=total)
        bar.update(task, completed=finished)
        local = (
            (i, fn(policy, **jobs[i], on_step=lambda n=sizes[i]: bar.advance(task, n)))
            for i in todo
        )
        if ray_address and todo:
            ray_jobs = [jobs[i] for i in todo]
            results = ((todo[k], r) for k, r in _ray_results(fn, policy, ray_jobs, ray_address))
        else:
            results = local
        for i, res in results:
            outs[i] = res
            if cache is not None:
                cache.save(i, jobs[i], res)
            finished, worlds = finished + sizes[i] * steps[i], worlds + sizes[i]
            desc = f"{label}: {worlds}/{sum(sizes)} rollouts"
            bar.update(task, completed=finished, description=desc)
    return outs


def _ray_results(fn, policy, jobs: list[dict[str, Any]], address: str):
    """Yield (job index, result) as Ray tasks finish ('local' starts a local instance)."""
    try:
        import ray
    except ImportError as e:
        raise ImportError("--ray-address needs Ray: pip install 'cassie_dash[ray]'") from e
    if not ray.is_initialized():
        ray.init(address=None if address == "local" else address, log_to_driver=False)
    remote = ray.remote(num_cpus=jobs[0]["cfg"].threads)(fn)
    pref = ray.put(policy)
    pending = {remote.remote(pref, **job): i for i, job in enumerate(jobs)}
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        yield pending.pop(ready[0]), ray.get(ready[0])


def concat(parts: list[dict[str, np.ndarray]], idx: list[np.ndarray], m: int) -> dict:
    """Reassemble per-chunk columns into grid order."""
    out = {}
    for k in parts[0]:
        first = np.asarray(parts[0][k])
        col = np.empty((m, *first.shape[1:]), dtype=first.dtype)
        for p, ix in zip(parts, idx, strict=True):
            col[ix] = p[k]
        out[k] = col
    return out
