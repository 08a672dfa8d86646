"""Dash studies, each one batch of paired trials (`dash.trials`): the stop-strategy study
(success rates with Wilson 95 % intervals, McNemar's exact test per pair of strategies) and the
speed study (race time, cruising speed and the start's cost per speed command).

Paired: trial i of every group starts from the same pose on the same robot, so the groups differ
only in what the study varies.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch

from cassie_dash.analysis.stats import mcnemar_p, wilson
from cassie_dash.dash.controller import STOP_STRATEGIES, DashConfig, place_at_start
from cassie_dash.dash.outcome import DashOutcome
from cassie_dash.dash.phases import GaitPhases
from cassie_dash.dash.trials import mean_of, run_trials, splits_of
from cassie_dash.io import atomic_write_text, csv_text


def stop_pairs(out: DashOutcome, trials: int) -> list[dict[str, Any]]:
    """Paired comparison of the stop strategies (a `stop_study` batch): per pair of strategies,
    the trials (one start, one robot) that both, only a, only b or neither finished standing,
    and McNemar's exact p of a's against b's successes."""
    groups = torch.arange(len(STOP_STRATEGIES)).repeat_interleave(trials)
    if not torch.equal(out.strategy.cpu(), groups):
        raise ValueError(f"stop_pairs: not a stop_study batch of {trials} trials per strategy")
    ok = out.success.view(len(STOP_STRATEGIES), trials)
    rows = []
    for i, a in enumerate(STOP_STRATEGIES):
        for j in range(i + 1, len(STOP_STRATEGIES)):
            sa, sb = ok[i], ok[j]
            a_only, b_only = int((sa & ~sb).sum()), int((sb & ~sa).sum())
            rows.append(
                {
                    "a": a,
                    "b": STOP_STRATEGIES[j],
                    "both": int((sa & sb).sum()),
                    "a_only": a_only,
                    "b_only": b_only,
                    "neither": int((~sa & ~sb).sum()),
                    "p_mcnemar": mcnemar_p(a_only, b_only),
                }
            )
    return rows


def stop_study(
    run_policy: Any,
    stand_policy: Any,
    phases: GaitPhases,
    cfg: DashConfig | None = None,
    trials: int = 25,
    dr: bool = False,
    seed: int = 0,
    nthread: int = 2,
    progress: bool = False,
    env_overrides: dict[str, Any] | None = None,
) -> tuple[list[dict[str, Any]], DashOutcome, Any]:
    """`trials` dashes per stop strategy, all strategies in one batch; rows, outcome and env.
    Paired: trial i of every strategy starts from the same pose on the same robot (with `dr`:
    the same draw; sensor noise differs), so the strategies differ only at the stop."""
    names = [s for s in STOP_STRATEGIES for _ in range(trials)]
    out, env = run_trials(
        run_policy, stand_policy, phases, cfg, trials=len(names), dr=dr, seed=seed,
        nthread=nthread, strategies=names, place_start=_paired_start(trials, len(STOP_STRATEGIES)),
        progress=progress, env_overrides=env_overrides,
    )  # fmt: skip
    rows = []
    for code, name in enumerate(STOP_STRATEGIES):
        sel = out.strategy == code
        finished = sel & torch.isfinite(out.finish_time)
        k, n = int(out.success[sel].sum()), int(sel.sum())
        lo, hi = wilson(k, n)
        stop_fail = finished & ~out.success
        rows.append(
            {
                "stop": name,
                "trials": n,
                "finished": int(finished.sum()),
                "success": k,
                "rate": k / n,
                "ci_low": lo,
                "ci_high": hi,
                "failed_after_finish": int(stop_fail.sum()),
            }
        )
    return rows, out, env


def write_study_csv(rows: list[dict[str, Any]], path: str | Path) -> None:
    """stop_study.csv: stop, trials, finished, success, rate, ci_low, ci_high and
    failed_after_finish (reached the line, then failed); or stop_pairs.csv (`stop_pairs`)."""
    atomic_write_text(path, csv_text(rows))


def _paired_start(trials: int, groups: int) -> Callable[[Any, float], None]:
    """Start placement for `groups` x `trials` worlds: world k starts from trial k % trials's
    pose on its robot (`place_at_start`), so every group sees the same starts and robots."""
    source = torch.arange(groups * trials) % trials
    return lambda env, x0: place_at_start(env, x0, source)


def speed_study(
    run_policy: Any,
    stand_policy: Any,
    phases: GaitPhases,
    speeds: Sequence[float],
    cfg: DashConfig | None = None,
    trials: int = 10,
    dr: bool = False,
    seed: int = 0,
    nthread: int = 2,
    progress: bool = False,
    env_overrides: dict[str, Any] | None = None,
) -> tuple[list[dict[str, Any]], DashOutcome, Any]:
    """`trials` dashes per target speed, all speeds in one batch, paired starts and robots as in
    `stop_study`; rows, outcome and env. Per speed: successes, mean race time of the successful
    trials, and over the trials that reached the line the race time, cruising speed and the
    start's cost."""
    if not speeds:
        raise ValueError("speeds: give at least one target speed")
    per_world = [float(v) for v in speeds for _ in range(trials)]
    out, env = run_trials(
        run_policy, stand_policy, phases, cfg, trials=len(per_world), dr=dr, seed=seed,
        nthread=nthread, place_start=_paired_start(trials, len(speeds)), progress=progress,
        speeds=per_world, env_overrides=env_overrides,
    )  # fmt: skip
    sp = splits_of(out)
    target = torch.tensor(per_world)
    rows = []
    for v in speeds:
        sel = target == float(v)
        ok, reached = sel & out.success, sel & torch.isfinite(out.finish_time)
        rows.append(
            {
                "speed": float(v),
                "trials": int(sel.sum()),
                "finished": int(reached.sum()),
                "success": int(ok.sum()),
                "time_s": mean_of(out.finish_time[ok]),
                "finish_time_s": mean_of(out.finish_time[reached]),
                "cruise_speed": mean_of(sp.cruise_speed[reached]) if sp else None,
                "start_loss_s": mean_of(sp.start_loss[reached]) if sp else None,
            }
        )
    return rows, out, env


def write_speed_study_csv(rows: list[dict[str, Any]], path: str | Path) -> None:
    """speed_study.csv: speed, trials, finished, success, time_s (successful trials),
    finish_time_s, cruise_speed, start_loss_s (trials that reached the line; empty if none)."""
    atomic_write_text(path, csv_text([{k: "" if v is None else v for k, v in r.items()}
                                       for r in rows]))  # fmt: skip
