"""`cassie-dash ship run|stand`: turn a training checkpoint into a shipped policy folder.

Writes `policy.pt` (actor + normalizer), `policy.onnx`, `meta.json` (samples, wall-clock,
config, git commit, evaluation table), a copy of the run's `metrics.csv`, and the full
training checkpoint `checkpoint.pt` so the next session can `--resume` from it.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import tyro

from cassie_dash.cli import _table, command
from cassie_dash.io import atomic_write, atomic_write_text


@dataclass
class ShipBase:
    """What every ship writes: the folder, from a checkpoint."""

    checkpoint: str = "runs/train-run/latest.pt"
    """Training checkpoint to ship."""
    out: str = "policies/run"
    """Policy folder to (re)write."""
    keep_checkpoint: bool = True
    """Also copy the full training checkpoint (for --resume next session)."""


@dataclass
class ShipArgs(ShipBase):
    """Export a checkpoint to a policy folder and record its evaluation in meta.json."""

    eval_seconds: float = 13.0
    """Episode length of the evaluation stored in meta.json [s] (0 skips it)."""
    speeds: str = "0,1,2,3,4,5"
    """Speeds of the stored evaluation [m/s]."""


@command("ship run")
def ship_run_cmd(argv: list[str], prog: str) -> int:
    return _ship(tyro.cli(ShipArgs, args=argv, prog=prog))


@dataclass
class ShipStandArgs(ShipBase):
    """Export a standing checkpoint; meta.json records `cassie-dash eval stand --trials 50`."""

    checkpoint: str = "runs/train-stand/latest.pt"
    """Training checkpoint to ship."""
    out: str = "policies/stand"
    """Policy folder to (re)write."""
    trials: int = 50
    """Trials per start kind of the stored standing evaluation (0 skips it)."""


@command("ship stand")
def ship_stand_cmd(argv: list[str], prog: str) -> int:
    return _ship(tyro.cli(ShipStandArgs, args=argv, prog=prog))


def _eval_stand(out: Path, trials: int) -> dict:
    """The standing evaluation, as `cassie-dash eval stand --json` computes it."""
    from cassie_dash.commands.evaluate import EvalStandArgs, stand_eval

    return stand_eval(EvalStandArgs(policy=str(out), trials=trials))


def _ship(args: ShipArgs | ShipStandArgs) -> int:
    from cassie_dash.analysis.evaluate import as_dicts, evaluate_run
    from cassie_dash.learn.policy import Policy, export_policy

    ckpt = Path(args.checkpoint).resolve()
    if not ckpt.exists():
        print(f"error: checkpoint {args.checkpoint} not found")
        return 2
    out = Path(args.out)
    export_policy(ckpt, out)
    meta_path = out / "meta.json"
    meta = json.loads(meta_path.read_text())
    if isinstance(args, ShipStandArgs) and args.trials > 0:
        res = _eval_stand(out, args.trials)
        _table([res])
        meta["eval"] = {"command": f"cassie-dash eval stand --trials {args.trials}", **res}
    elif isinstance(args, ShipArgs) and args.eval_seconds > 0:
        speeds = [float(s) for s in args.speeds.split(",")]
        rows = as_dicts(
            evaluate_run(Policy.load(out), speeds, seconds=args.eval_seconds, progress=True)
        )
        _table(rows)
        meta["eval"] = {
            "command": f"cassie-dash eval run --speeds {args.speeds} --seconds {args.eval_seconds}",
            "physics_dt": 0.0005,
            "schedule": "hand",
            "speeds": rows,
        }
    atomic_write_text(meta_path, json.dumps(meta, indent=2))
    metrics = ckpt.parent / "metrics.csv"
    if metrics.exists():
        atomic_write(out / "metrics.csv", lambda tmp: shutil.copyfile(metrics, tmp))
    if args.keep_checkpoint:
        atomic_write(out / "checkpoint.pt", lambda tmp: shutil.copyfile(ckpt, tmp))
    print(f"shipped {ckpt.name} -> {out} (samples {meta.get('samples')})")
    return 0
