"""Dash trials: batched worlds (one per trial) on the evaluation running task, their CSV and
summary (the studies that batch them are in `dash.studies`).

Physics at 2 kHz (`ModelConfig(timestep=0.0005)`, 50 substeps = 40 Hz policy), no observation
noise or dynamics randomization unless `dr`, no time-outs. Without `dr` the trials differ only by
the running task's start perturbations (hip joints, heading +-0.1 rad) drawn from the seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from cassie_dash.dash.config import EVENTS
from cassie_dash.dash.controller import (
    DashConfig,
    DashController,
    place_at_start,
)
from cassie_dash.dash.outcome import DashOutcome
from cassie_dash.dash.phases import GaitPhases
from cassie_dash.dash.splits import Splits, dash_splits
from cassie_dash.io import atomic_write_text, csv_text
from cassie_dash.learn.interface import measured_on_other

RUN_OBS_DIM, STAND_OBS_DIM = 40, 35


MAX_WORLDS = 10_000
"""Most worlds (trials) in one batch of dashes."""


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


def load_role(path: str | Path, role: str) -> Any:
    """The running ('run', 40 observations) or standing ('stand', 35) policy at `path`; one of
    the other task is refused by name, not by a shape error deep in a rollout."""
    from cassie_dash.learn.policy import Policy

    dims = {"run": RUN_OBS_DIM, "stand": STAND_OBS_DIM}
    names = {RUN_OBS_DIM: "a running policy", STAND_OBS_DIM: "a standing policy"}
    policy = Policy.load(require_policy(path, role))
    got = int(policy.obs_dim)
    if got != dims[role]:
        what = names.get(got, f"a policy of {got} observations")
        raise ValueError(
            f"{path} is {what} ({got} observations); this needs {names[dims[role]]} "
            f"({dims[role]} observations)"
        )
    return policy


def load_policies(run_path: str | Path, stand_path: str | Path) -> tuple[Any, Any]:
    """Load the running (40 obs) and standing (35 obs) policies; both are checked first and
    every missing file is named (no substitution)."""
    gone = [m for m in (_missing(run_path, "run"), _missing(stand_path, "stand")) if m]
    if gone:
        raise FileNotFoundError("; ".join(gone))
    run, stand = load_role(run_path, "run"), load_role(stand_path, "stand")
    warning = stand_tuned_on_other(stand, run_path)
    if warning:
        import sys

        print(warning, file=sys.stderr)
    return run, stand


def stand_tuned_on_other(stand: Any, run_path: str | Path) -> str | None:
    """A warning if the standing policy was trained on the pose library of another running
    policy than `run_path` (the states it learned to catch at the stop are that policy's, and
    a stop from another policy's stepping may fall); None if the same or not recorded."""
    train = stand.meta.get("config", {}).get("train", {})
    recorded = (train.get("extra") or {}).get("pose_library_policy")
    warning = measured_on_other(recorded, run_path, "the standing policy's pose library")
    if warning is None:
        return None
    return (
        f"{warning}: the stop may fall; tune a standing policy on the stop states of "
        f"{run_path} first (`cassie-dash poses`, `train stand --resume`: README, 'Your own "
        "running policy in the dash')"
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
    if not 1 <= trials <= MAX_WORLDS:
        raise ValueError(f"trials={trials}: allowed range [1, {MAX_WORLDS}]")
    cfg = cfg or DashConfig()
    policies = {"running policy": run_policy, "standing policy": stand_policy}
    overrides = env_overrides or {}
    env = make_dash_env(trials, dr=dr, seed=seed, nthread=nthread, policies=policies, **overrides)
    ctrl = DashController(
        env, run_policy, stand_policy, phases, cfg, strategies=strategies,
        place_start=place_start, record_world=record_world, speeds=speeds,
    )  # fmt: skip
    return ctrl.run(progress=progress), env


def mean_of(x: torch.Tensor) -> float | None:
    return float(x.mean()) if x.numel() else None


def splits_of(out: DashOutcome) -> Splits | None:
    """The trials' split times, cruising speeds and start losses (None without a record)."""
    if out.record is None:
        return None
    start = out.times[:, EVENTS.index("accelerate")]
    end = out.failed_at
    if end is not None:  # a fall's own record is the fallen robot: a mark it reached there
        # counts no more than the finish line does in the controller (a fall is a failure)
        end = torch.where(out.fall[:, 0].isnan(), end, out.fall[:, 0] - 1e-6)
    return dash_splits(out.record, start, out.distance, end)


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
        "time_s": mean_of(out.finish_time[ok]),
        "avg_speed": mean_of(out.avg_speed[ok]),
        "success": bool(ok[0]) if n == 1 else float(ok.float().mean()),
        "trials": n,
        "n_success": int(ok.sum()),
        "finish_time_s": mean_of(out.finish_time[reached]),
        "n_finished": int(reached.sum()),
        "cruise_speed": mean_of(sp.cruise_speed[reached]) if sp else None,
        "start_loss_s": mean_of(sp.start_loss[reached]) if sp else None,
    }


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
        atomic_write_text(Path(path).with_name("splits.csv"), csv_text(split_rows))
        written.append(Path(path).with_name("splits.csv"))
    atomic_write_text(path, csv_text(rows))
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
    atomic_write_text(path, csv_text(robot_rows(env, out, robots)))


def _insert_after(row: dict[str, Any], key: str, extra: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in row.items():
        out[k] = v
        if k == key:
            out |= extra
    return out


def _blank_nan(v: float) -> float | str:
    return "" if math.isnan(v) else v
