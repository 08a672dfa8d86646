"""Dash trials: batched worlds (one per trial) on the evaluation running task, their CSV, summary
the stop-strategy study (success rates with Wilson 95 % intervals) and the speed study (race
time, cruising speed and the start's cost per speed command).

Physics at 2 kHz (`ModelConfig(timestep=0.0005)`, 50 substeps = 40 Hz policy), no observation
noise or dynamics randomization unless `dr`, no time-outs. Without `dr` the trials differ only by
the running task's start perturbations (hip joints, heading +-0.1 rad) drawn from the seed.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from cassie_dash.dash.config import EVENTS
from cassie_dash.dash.controller import (
    STOP_STRATEGIES,
    DashConfig,
    DashController,
    place_at_start,
)
from cassie_dash.dash.outcome import DashOutcome
from cassie_dash.dash.phases import GaitPhases
from cassie_dash.dash.splits import Splits, dash_splits
from cassie_dash.io import atomic_write_text
from cassie_dash.learn.interface import measured_on_other

RUN_OBS_DIM, STAND_OBS_DIM = 40, 35


def make_dash_env(
    n: int,
    dr: bool = False,
    seed: int = 0,
    nthread: int = 2,
    policies: Sequence[Any] | Mapping[str, Any] = (),
    **overrides: Any,
) -> Any:
    """The evaluation running task for `n` trials, 2 kHz physics, auto-reset off, the PD
    interface the `policies` were trained with; `overrides`: RunTaskConfig fields (e.g. one
    randomization knob held at nominal, for a study)."""
    from cassie_dash.analysis.rollout import eval_config
    from cassie_dash.learn.interface import policy_model
    from cassie_dash.model.mjcf import ModelConfig
    from cassie_dash.tasks.run import RunTask

    fixed = sorted({"model", "substeps"} & set(overrides))
    if fixed:
        raise ValueError(
            f"make_dash_env: {fixed} are the dash's own (2 kHz physics, the policies' PD "
            "interface), not overridable"
        )
    cfg = eval_config(n, dr=dr, seed=seed, nthread=nthread, **overrides)
    model = policy_model(policies, ModelConfig(timestep=0.0005))
    env = RunTask(replace(cfg, substeps=50, model=model))
    env.auto_reset = False
    return env


def _missing(path: str | Path, role: str) -> str | None:
    """What is missing for the `role` policy at `path` (None if it can be loaded)."""
    p = Path(path)
    if p.is_dir():
        gone = [str(p / f) for f in ("policy.pt", "meta.json") if not (p / f).is_file()]
        return f"{role} policy: {' and '.join(gone)} missing" if gone else None
    if p.is_file():
        return None
    return f"{role} policy: {p / 'policy.pt'} missing (no folder or checkpoint file {p})"


def require_policy(path: str | Path, role: str) -> Path:
    """The policy to load for `role` ('run' or 'stand'); a clear error naming what's missing."""
    msg = _missing(path, role)
    if msg:
        raise FileNotFoundError(msg)
    return Path(path)


def load_policies(run_path: str | Path, stand_path: str | Path) -> tuple[Any, Any]:
    """Load the running (40 obs) and standing (35 obs) policies; both are checked first and
    every missing file is named (no substitution)."""
    from cassie_dash.learn.policy import Policy

    gone = [m for m in (_missing(run_path, "run"), _missing(stand_path, "stand")) if m]
    if gone:
        raise FileNotFoundError("; ".join(gone))
    return Policy.load(run_path, obs_dim=RUN_OBS_DIM), Policy.load(
        stand_path, obs_dim=STAND_OBS_DIM
    )


def phases_for(run_path: str | Path, phases_path: str | Path | None = None) -> GaitPhases:
    """The phases JSON of a running policy (default: phases.json in its folder / beside it);
    warns on stderr if it was measured on a different policy file."""
    import sys

    p = Path(run_path)
    path = Path(phases_path) if phases_path else (p if p.is_dir() else p.parent) / "phases.json"
    ph = GaitPhases.load(path)
    warning = measured_on_other(ph.meta.get("policy"), run_path, str(path))
    if warning:
        print(warning, file=sys.stderr)
    return ph


def run_trials(
    run_policy: Any,
    stand_policy: Any,
    phases: GaitPhases,
    cfg: DashConfig | None = None,
    trials: int = 1,
    dr: bool = False,
    seed: int = 0,
    nthread: int = 2,
    strategies: Sequence[str] | None = None,
    record_world: int | None = None,
    place_start: Callable[[Any, float], None] = place_at_start,
    progress: bool = False,
    speeds: Sequence[float] | None = None,
    env_overrides: dict[str, Any] | None = None,
) -> tuple[DashOutcome, Any]:
    """Run `trials` dashes as batched worlds; returns the outcome and the env (for rendering).
    `strategies` / `speeds`: per-world stop strategy / target speed (default: the config's);
    `env_overrides`: RunTaskConfig fields for `make_dash_env` (e.g. the sensor noise off)."""
    if not 1 <= trials <= 10_000:
        raise ValueError(f"trials={trials}: allowed range [1, 10000]")
    cfg = cfg or DashConfig()
    policies = {"running policy": run_policy, "standing policy": stand_policy}
    overrides = env_overrides or {}
    env = make_dash_env(trials, dr=dr, seed=seed, nthread=nthread, policies=policies, **overrides)
    ctrl = DashController(
        env, run_policy, stand_policy, phases, cfg, strategies=strategies,
        place_start=place_start, record_world=record_world, speeds=speeds,
    )  # fmt: skip
    return ctrl.run(progress=progress), env


def _mean(x: torch.Tensor) -> float | None:
    return float(x.mean()) if x.numel() else None


def splits_of(out: DashOutcome) -> Splits | None:
    """The trials' split times, cruising speeds and start losses (None without a record)."""
    if out.record is None:
        return None
    start = out.times[:, EVENTS.index("accelerate")]
    return dash_splits(out.record, start, out.distance)


def summarize(out: DashOutcome) -> dict[str, Any]:
    """The --json summary. time_s / avg_speed: means over successful trials (None if none);
    finish_time_s, cruise_speed, start_loss_s: means over trials that reached the line (even if
    they fell later; dash.splits); success: bool for one trial, else the fraction of successful
    trials."""
    n = int(out.success.numel())
    ok = out.success
    reached = torch.isfinite(out.finish_time)
    sp = splits_of(out)
    return {
        "time_s": _mean(out.finish_time[ok]),
        "avg_speed": _mean(out.avg_speed[ok]),
        "success": bool(ok[0]) if n == 1 else float(ok.float().mean()),
        "trials": n,
        "n_success": int(ok.sum()),
        "finish_time_s": _mean(out.finish_time[reached]),
        "n_finished": int(reached.sum()),
        "cruise_speed": _mean(sp.cruise_speed[reached]) if sp else None,
        "start_loss_s": _mean(sp.start_loss[reached]) if sp else None,
    }


def _csv_text(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def write_trials_csv(out: DashOutcome, path: str | Path) -> list[Path]:
    """trials.csv: trial, time_s, avg_speed, cruise_speed, start_loss_s, success, speed, stop,
    t_<event> ..., fell_stage, t_fall, x_fall (controller time and pelvis x of a fall),
    fail_reason; and beside it splits.csv: trial and the race time at every 10 m mark (`<m>m`,
    the last the finish; empty where not reached). Returns the files written."""
    rows, sp = out.rows(), splits_of(out)
    written = [Path(path)]
    if sp is not None:
        extra = [
            {"cruise_speed": float(sp.cruise_speed[i]), "start_loss_s": float(sp.start_loss[i])}
            for i in range(len(rows))
        ]
        rows = [_insert_after(r, "avg_speed", e) for r, e in zip(rows, extra, strict=True)]
        split_rows = [
            {"trial": i}
            | {f"{m:g}m": _blank_nan(float(sp.times[i, j])) for j, m in enumerate(sp.marks)}
            for i in range(len(rows))
        ]
        atomic_write_text(Path(path).with_name("splits.csv"), _csv_text(split_rows))
        written.append(Path(path).with_name("splits.csv"))
    atomic_write_text(path, _csv_text(rows))
    return written


def robot_rows(env: Any, out: DashOutcome, robots: int | None = None) -> list[dict[str, Any]]:
    """One row per trial: the robot its world drew (multipliers of the nominal model; means over
    joints / motors / springs; `mass`: whole-robot mass) beside its result, so a randomized
    batch shows which robots fall or run slow. `robots`: a paired study's trials per group
    (world i drives robot i % robots, the `robot` column); None: every world its own."""
    p = {k: v.detach().cpu() for k, v in env.params.items()}
    nominal = torch.as_tensor(env.sim.model.body_mass, dtype=torch.float32)
    mass = (p["mass_scale"] * nominal).sum(-1) / nominal.sum()
    cols = {
        "friction": p["friction_scale"],
        "mass": mass,
        "kp": p["kp_scale"].mean(-1),
        "kd": p["kd_scale"].mean(-1),
        "efficiency": p["torque_efficiency"].mean(-1),
        "damping": p["damping_scale"].mean(-1),
        "spring": p["spring_scale"].mean(-1),
        "contact_stiffness": p["contact_stiffness_scale"],
    }
    sp = splits_of(out)
    rows = []
    for i, trial in enumerate(out.rows()):
        row: dict[str, Any] = {"trial": i, "robot": i % robots if robots else i}
        row |= {k: trial[k] for k in ("speed", "stop", "success")}
        row |= {k: float(v[i]) for k, v in cols.items()}
        row["time_s"] = trial["time_s"]
        row["cruise_speed"] = float(sp.cruise_speed[i]) if sp else float("nan")
        row["fell_stage"] = trial["fell_stage"]
        rows.append(row)
    return rows


def write_robots_csv(
    env: Any, out: DashOutcome, path: str | Path, robots: int | None = None
) -> None:
    """robots.csv (randomized trials): trial, robot, speed, stop, success, the robot's
    multipliers, time_s, cruise_speed, fell_stage (`robot_rows`)."""
    atomic_write_text(path, _csv_text(robot_rows(env, out, robots)))


def _insert_after(row: dict[str, Any], key: str, extra: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in row.items():
        out[k] = v
        if k == key:
            out |= extra
    return out


def _blank_nan(v: float) -> float | str:
    return "" if math.isnan(v) else v


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n (95 % by default)."""
    if n <= 0:
        return (float("nan"), float("nan"))
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def mcnemar_p(b: int, c: int) -> float:
    """Exact two-sided McNemar p-value of b vs c discordant pairs (binomial, p = 1/2)."""
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(min(b, c) + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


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
    atomic_write_text(path, _csv_text(rows))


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
                "time_s": _mean(out.finish_time[ok]),
                "finish_time_s": _mean(out.finish_time[reached]),
                "cruise_speed": _mean(sp.cruise_speed[reached]) if sp else None,
                "start_loss_s": _mean(sp.start_loss[reached]) if sp else None,
            }
        )
    return rows, out, env


def write_speed_study_csv(rows: list[dict[str, Any]], path: str | Path) -> None:
    """speed_study.csv: speed, trials, finished, success, time_s (successful trials),
    finish_time_s, cruise_speed, start_loss_s (trials that reached the line; empty if none)."""
    atomic_write_text(path, _csv_text([{k: "" if v is None else v for k, v in r.items()}
                                       for r in rows]))  # fmt: skip
