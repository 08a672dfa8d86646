"""`cassie-dash eval run` (and `eval stand`, see commands/stand.py)."""

from __future__ import annotations

from dataclasses import dataclass

import tyro

from cassie_dash.cli import _table, command, emit_json


@dataclass
class EvalRunArgs:
    """Evaluate a running policy per commanded speed (deterministic; randomization off)."""

    policy: str = "policies/run"
    """Policy folder, policy.pt or training checkpoint."""
    speeds: str = "0,1,2,3,4,5"
    """Comma-separated speed commands [m/s]."""
    seconds: float = 10.0
    """Episode length [s]; the mean speed is taken after `settle` seconds."""
    settle: float = 3.0
    """Settling time excluded from the mean [s] (the command ramps up over `ramp`)."""
    ramp: float = 2.0
    """Time to ramp the command from 0 to the target [s]."""
    episodes: int = 1
    """Worlds per speed."""
    dr: bool = False
    """Dynamics randomization and sensor noise on."""
    schedule: str = "hand"
    """Gait schedule: hand, optimized or a schedule JSON file."""
    ratio_delta: float = 0.0
    """Offset added to the schedule's swing ratio [-] (gait-offset tests)."""
    freq_delta: float = 0.0
    """Offset added to the schedule's stride frequency [Hz]."""
    physics_dt: float = 0.0005
    """Physics step [s] of the evaluation (2 kHz by default, whatever the training used)."""
    seed: int = 0
    """Seed (randomization, noise)."""
    json: bool = False
    """Print one JSON object {"speeds": [...]} as the last line."""


@command("eval run")
def eval_run_cmd(argv: list[str], prog: str) -> int:
    args = tyro.cli(EvalRunArgs, args=argv, prog=prog)
    from cassie_dash.analysis.evaluate import as_dicts, evaluate_run
    from cassie_dash.gait.schedule import resolve
    from cassie_dash.learn.policy import Policy

    try:
        speeds = [float(s) for s in args.speeds.split(",") if s.strip()]
    except ValueError:
        print(f"--speeds {args.speeds!r}: expected comma-separated numbers, e.g. 0,1,2")
        return 2
    try:
        policy = Policy.load(args.policy)
        rows = evaluate_run(
            policy,
            speeds,
            seconds=args.seconds,
            settle_s=args.settle,
            ramp_s=args.ramp,
            episodes=args.episodes,
            dr=args.dr,
            schedule=resolve(args.schedule),
            ratio_delta=args.ratio_delta,
            freq_delta=args.freq_delta,
            physics_dt=args.physics_dt,
            seed=args.seed,
            progress=True,
        )
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}")
        return 2
    table = as_dicts(rows)
    _table(table)
    if args.json:
        emit_json({"policy": args.policy, "schedule": args.schedule, "speeds": table})
    return 0
