"""`cassie-dash ship run|stand`: turn a training checkpoint into a shipped policy folder.

Writes `policy.pt` (actor + normalizer), `policy.onnx`, `meta.json` (samples, wall-clock,
config, git commit, evaluation table), a copy of the run's `metrics.csv`, and the full
training checkpoint `checkpoint.pt` so the next session can `--resume` from it.
"""

from __future__ import annotations

import json
import shutil
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import tyro

from cassie_dash.cli import _table, command
from cassie_dash.io import atomic_write, atomic_write_text, check_out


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
    """Episode length of the evaluation stored in meta.json [s]: 0 skips it, else in (3, 3600]
    (the mean speed is taken after 3 s)."""
    speeds: str = "0,1,2,3,4,5"
    """Speeds of the stored evaluation [m/s]."""


@command("ship run", "export a running checkpoint to policies/run with its evaluation")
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
    library: str = "policies/poses.npz"
    """Pose library of the evaluation's starts (as `eval stand --library`)."""
    phases: str = "policies/run/phases.json"
    """The running policy's phases, for the apex starts (as `eval stand --phases`; none:
    random starts only)."""


@command("ship stand", "export a standing checkpoint to policies/stand with its evaluation")
def ship_stand_cmd(argv: list[str], prog: str) -> int:
    return _ship(tyro.cli(ShipStandArgs, args=argv, prog=prog))


SHIPPED_FILES = {"policy.pt", "policy.onnx", "meta.json", "metrics.csv", "checkpoint.pt"}
"""What a ship writes into the folder (other files, e.g. phases.json, are left alone)."""


def _eval_stand(out: Path, args: ShipStandArgs) -> dict:
    """The standing evaluation, as `cassie-dash eval stand --json` computes it."""
    from cassie_dash.commands.evaluate import EvalStandArgs, stand_eval

    ev = EvalStandArgs(policy=str(out), library=args.library, phases=args.phases)
    return stand_eval(replace(ev, trials=args.trials))


def _speeds(args: ShipArgs) -> list[float]:
    """--speeds as numbers in [0, 6] m/s (ValueError naming the bad item)."""
    out = []
    for item in args.speeds.split(","):
        try:
            v = float(item)
        except ValueError:
            raise ValueError(f"--speeds {args.speeds!r}: {item!r} is not a number") from None
        if not 0.0 <= v <= 6.0:  # also NaN
            raise ValueError(f"--speeds {args.speeds!r}: {item} outside the allowed [0, 6] m/s")
        out.append(v)
    return out


def _check(args: ShipArgs | ShipStandArgs, task: str) -> None:
    """Every refusal before anything is written (ValueError / FileNotFoundError)."""
    from cassie_dash.learn.checkpoint import load_checkpoint

    ckpt = Path(args.checkpoint)
    if ckpt.is_dir():
        raise FileNotFoundError(f"checkpoint {args.checkpoint} is a folder: give its .pt file")
    if not ckpt.is_file():
        raise FileNotFoundError(f"checkpoint {args.checkpoint} not found")
    check_out(args.out, "dir")
    config = json.loads(load_checkpoint(ckpt)["config_json"])
    trained = config.get("train", {}).get("task", task)
    if trained != task:
        raise ValueError(f"checkpoint {args.checkpoint}: trained on task {trained!r}; use "
                         f"`ship {trained}`")  # fmt: skip
    if isinstance(args, ShipStandArgs):
        if not 0 <= args.trials <= 10_000:
            raise ValueError(f"--trials {args.trials}: allowed range [0, 10000] (0 skips it)")
        given = [f for f in ("library", "phases") if getattr(args, f) != getattr(ShipStandArgs, f)]
        if args.trials == 0 and given:
            raise ValueError(f"--{given[0]} with --trials 0: the evaluation it is for is skipped")
        needs = [args.library] + ([] if args.phases.lower() == "none" else [args.phases])
        for f in needs if args.trials > 0 else []:
            if not Path(f).is_file():
                raise FileNotFoundError(
                    f"{f} not found: the standing evaluation needs it (--library / --phases, "
                    "--phases none for random starts only, or --trials 0 to skip it)"
                )
    else:
        if not (args.eval_seconds == 0 or 3.0 < args.eval_seconds <= 3600):  # also NaN
            raise ValueError(
                f"--eval-seconds {args.eval_seconds}: 0 (skip) or in (3, 3600] s (the mean is "
                "taken after 3 s)"
            )
        _speeds(args)
        if args.eval_seconds == 0 and args.speeds != ShipArgs.speeds:
            raise ValueError("--speeds with --eval-seconds 0: the evaluation it is for is skipped")


def _ship(args: ShipArgs | ShipStandArgs) -> int:
    """Check, export into a staging folder beside --out, evaluate there, then move the files
    into --out: a refused or failed ship leaves the folder as it was."""
    task = "stand" if isinstance(args, ShipStandArgs) else "run"
    try:
        _check(args, task)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    # beside --out (one filesystem for the moves), so that a ship killed before the moves
    # leaves --out as it was, not even created; the next ship clears a stage left behind
    stage = out.parent / f".{out.name}.shipping"
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir(parents=True)
    try:
        _build(args, stage)
    except (ValueError, FileNotFoundError) as e:
        shutil.rmtree(stage, ignore_errors=True)
        print(f"error: {e} ({args.out} is unchanged)", file=sys.stderr)
        return 2
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    out.mkdir(parents=True, exist_ok=True)
    try:
        written = sorted(f for f in stage.iterdir() if f.is_file())
        for f in written:
            f.replace(out / f.name)  # each file swaps whole
        _set_aside(out, SHIPPED_FILES - {f.name for f in written}, Path(args.checkpoint))
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    meta = json.loads((out / "meta.json").read_text())
    print(f"shipped {Path(args.checkpoint).name} -> {out} (samples {meta.get('samples')})")
    return 0


def _set_aside(out: Path, names: set[str], ckpt: Path) -> None:
    """Rename the previous ship's files this ship did not rewrite to NAME.previous (kept, but
    not taken for this policy's); the checkpoint being shipped stays where it is."""
    for name in sorted(names):
        f = out / name
        if f.exists() and f.resolve() != ckpt.resolve():
            f.replace(out / f"{name}.previous")
            print(f"{f} was the previous ship's: renamed to {name}.previous")


def _build(args: ShipArgs | ShipStandArgs, stage: Path) -> None:
    from cassie_dash.analysis.evaluate import as_dicts, evaluate_run
    from cassie_dash.learn.policy import Policy, export_policy

    ckpt = Path(args.checkpoint).resolve()
    export_policy(ckpt, stage)
    meta_path = stage / "meta.json"
    meta = json.loads(meta_path.read_text())
    if isinstance(args, ShipStandArgs):
        if args.trials > 0:
            res = _eval_stand(stage, args)
            _table([res])
            command = f"cassie-dash eval stand --trials {args.trials}"
            command += f" --library {args.library} --phases {args.phases}"
            meta["eval"] = {"command": command, **res}
    elif args.eval_seconds > 0:
        speeds = _speeds(args)
        rows = as_dicts(
            evaluate_run(Policy.load(stage), speeds, seconds=args.eval_seconds, progress=True)
        )
        _table(rows)
        meta["eval"] = {
            "command": f"cassie-dash eval run --speeds {args.speeds} --seconds {args.eval_seconds}",
            "physics_dt": 0.0005,
            "schedule": "hand",
            "speeds": rows,
        }
    atomic_write_text(meta_path, json.dumps(meta, indent=2))
    metrics = _curve_of(ckpt, int(meta.get("iteration", -1)))
    if metrics is not None:
        atomic_write(stage / "metrics.csv", lambda tmp: shutil.copyfile(metrics, tmp))
    if args.keep_checkpoint:
        atomic_write(stage / "checkpoint.pt", lambda tmp: shutil.copyfile(ckpt, tmp))


def _curve_of(ckpt: Path, iteration: int) -> Path | None:
    """The learning curve beside a checkpoint: `<stem>_metrics.csv` (a kept checkpoint's, as in
    policies/campaign/) or the run folder's `metrics.csv`, if its last row reaches the
    checkpoint's iteration (another run's curve is not this policy's: skipped, said)."""
    for f in (ckpt.with_name(f"{ckpt.stem}_metrics.csv"), ckpt.parent / "metrics.csv"):
        if not f.is_file():
            continue
        lines = f.read_text().strip().splitlines()
        try:
            last = int(float(lines[-1].split(",")[0])) if len(lines) > 1 else -1
        except ValueError:
            last = -1
        if last >= iteration:
            return f
        print(f"note: {f} ends at iteration {last}, before the checkpoint's {iteration}: "
              "not this policy's curve, not copied")  # fmt: skip
    return None
