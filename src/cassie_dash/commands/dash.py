"""`cassie-dash dash`: the 100 m dash, its trials and its studies (`commands/phases.py`
measures what its transitions use).

Bad input (a speed outside (0, 5], an unknown stop strategy, a missing policy or phases file)
prints one `error: ...` line on stderr and exits 2.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import tyro

from cassie_dash.cli import _table, command, emit_json
from cassie_dash.commands.common import check_threads, flag_given, guarded, parse
from cassie_dash.dash.controller import EVENTS, STOP_STRATEGIES, DashConfig
from cassie_dash.io import check_out


# --- dash -----------------------------------------------------------------------------------------
@dataclass
class DashArgs:
    """Run the 100 m dash: stand, start, accelerate, run, finish, slow down, stop and stand.
    Writes trials.csv, splits.csv, speed.png, summary.json (with --video dash.mp4, with --dr
    robots.csv) into --out; a study writes trials.csv, splits.csv and its own tables instead
    (--study-stop: stop_study.csv, stop_pairs.csv; --study-speed: speed_study.csv/png)."""

    dash: Annotated[DashConfig, tyro.conf.OmitArgPrefixes] = field(default_factory=DashConfig)
    """Speed, stop strategy, schedule and stage timing (flags without a prefix)."""
    trials: int | None = None
    """Trials as batched worlds (default 1; with --study-stop, per strategy, default 25)."""
    dr: bool = False
    """Dynamics randomization and sensor noise (else the deterministic evaluation task); the
    trials also write robots.csv, each trial's robot beside its result."""
    video: bool = False
    """Render trial 0 to dash.mp4 (headless: MUJOCO_GL=egl; needs ffmpeg)."""
    out: str = "runs/dash"
    """Output folder."""
    json: bool = False
    """Last stdout line: one JSON object (time_s, avg_speed: means over successful trials;
    success: bool for one trial, else the successful fraction; trials); for a study
    {"study": its rows, ...}."""
    study_stop: bool = False
    """Compare the stop strategies (immediate, apex, apex-neg), paired trials (the same start
    and, with --dr, the same robot for every strategy); stop_study.csv."""
    study_speed: tuple[float, ...] | None = None
    """Race time vs speed command: --trials dashes (default 10) at each of these speeds, paired
    starts (with --dr also paired robots), one batch; speed_study.csv and speed_study.png
    (with the paper's dashes)."""
    run_policy: str = "policies/run"
    """Running policy folder (with phases.json) or checkpoint .pt."""
    stand_policy: str = "policies/stand"
    """Standing policy folder or checkpoint .pt."""
    phases: str | None = None
    """Phases JSON (default: phases.json in/beside the running policy)."""
    seed: int = 0
    """Seed of the start perturbations (and of randomization with --dr)."""
    threads: int = 2
    """Simulator threads."""
    best_speed: bool = False
    """Run at the highest speed the running policy holds per its meta.json evaluation (no
    falls, |error| <= 0.2 m/s), instead of --speed."""


def best_speed(policy: str, max_error: float = 0.2) -> float:
    """Highest evaluated command without falls and within `max_error` (the meta.json eval of
    a shipped policy: its folder, or the policy.pt in it)."""
    p = Path(policy)
    folder = p.parent if p.is_file() and p.name == "policy.pt" else p
    meta_path = folder / "meta.json"
    if p.suffix == ".pt" and folder == p:
        raise ValueError(
            f"--best-speed: {policy} is a training checkpoint, with no shipped evaluation to "
            "read the speed from; give --speed (or ship it: cassie-dash ship run)"
        )
    if not meta_path.exists():
        raise FileNotFoundError(f"{meta_path} not found (needed by --best-speed)")
    rows = json.loads(meta_path.read_text()).get("eval", {}).get("speeds", [])
    held = [
        r["command"]
        for r in rows
        if r["command"] > 0 and r.get("fell_fraction") == 0.0
        and r.get("error") is not None and r["error"] <= max_error
    ]  # fmt: skip
    if not held:
        raise ValueError(
            f"--best-speed: {meta_path}: the policy holds no speed > 0 within {max_error} m/s "
            "without a fall in its evaluation; give --speed to run it anyway"
        )
    return float(max(held))


@command("dash", "the 100 m dash; --study-stop / --study-speed compare stops and speeds")
def dash_cmd(argv: list[str], prog: str) -> int:
    return guarded(lambda: _dash(parse(DashArgs, argv, prog), argv))


def _dash(args: DashArgs, argv: list[str] = ()) -> int:
    from cassie_dash.dash import trials as T
    from cassie_dash.dash.trials import MAX_WORLDS
    from cassie_dash.gait.schedule import past_its_range, resolve
    from cassie_dash.learn.interface import warn_other_policy

    check_out(args.out, "dir")
    check_threads(args.threads)
    cfg = args.dash
    study = "--study-stop" if args.study_stop else "--study-speed" if args.study_speed else None
    if study and args.video:
        raise ValueError(f"--video with {study}: a study renders nothing; run one dash for a video")
    if args.study_speed and args.best_speed:
        raise ValueError("--best-speed with --study-speed: the study sets its speeds; choose one")
    if args.best_speed:
        if flag_given(argv, "--speed") or cfg.speed != DashConfig().speed:
            raise ValueError(f"--best-speed with --speed {cfg.speed}: choose one")
        cfg = replace(cfg, speed=best_speed(args.run_policy))
        print(f"best speed held by {args.run_policy}: {cfg.speed} m/s")
    past = past_its_range(resolve(cfg.schedule), args.study_speed or (cfg.speed,))
    if past:  # (a bad schedule failed there, before any simulation)
        print(f"warning: {past}", file=sys.stderr)
    warn_other_policy(cfg.schedule, args.run_policy)
    if args.study_stop and args.study_speed:
        raise ValueError("--study-stop and --study-speed: choose one study per run")
    if args.study_speed is not None and not args.study_speed:
        raise ValueError("--study-speed: give at least one speed command, e.g. --study-speed 4 5")
    for v in args.study_speed or ():
        replace(cfg, speed=v)  # a bad speed fails before any simulation
    _refuse_unused(args, cfg, argv)
    default_n = 25 if args.study_stop else 10 if args.study_speed else 1
    n = args.trials if args.trials is not None else default_n
    groups = len(STOP_STRATEGIES) if args.study_stop else len(args.study_speed or (1,))
    if not 1 <= n <= MAX_WORLDS // groups:
        each = " per strategy" if args.study_stop else " per speed" if args.study_speed else ""
        raise ValueError(
            f"trials={n}: allowed range [1, {MAX_WORLDS // groups}]{each} (one batch of at "
            f"most {MAX_WORLDS} worlds)"
        )
    if args.video:
        from cassie_dash.analysis.video import check_video

        check_video()
    run_p, stand_p = T.load_policies(args.run_policy, args.stand_policy)
    if args.dr:
        from cassie_dash.learn.interface import say_randomization
        from cassie_dash.sim.randomize import RandomizationConfig

        say_randomization(run_p, RandomizationConfig())
    phases = T.phases_for(args.run_policy, args.phases)
    out = Path(args.out)
    common = dict(dr=args.dr, seed=args.seed, nthread=args.threads, progress=True)
    if args.study_speed or args.study_stop:
        return _study(args, cfg, run_p, stand_p, phases, n, common)
    outcome, env = T.run_trials(
        run_p, stand_p, phases, cfg, trials=n, record_world=0 if args.video else None, **common
    )
    written = T.write_trials_csv(outcome, out / "trials.csv")
    summary = T.summarize(outcome) | {"speed": cfg.speed, "stop": cfg.stop}
    summary |= {"schedule": cfg.schedule, "dr": args.dr}
    T.atomic_write_text(out / "summary.json", _json_text(summary))
    _speed_figure(outcome, env.policy_dt, out / "speed.png")
    _print_trials(outcome, summary)
    written += [out / "speed.png", out / "summary.json"]
    if args.dr:
        T.write_robots_csv(env, outcome, out / "robots.csv")
        written.append(out / "robots.csv")
    if args.video:
        from cassie_dash.dash.video import render_outcome

        frames = render_outcome(outcome, env, out / "dash.mp4")
        print(f"video: {frames} frames")
        written.append(out / "dash.mp4")
    _drop_stale(out, written)
    print("wrote " + ", ".join(str(p) for p in written))
    if args.json:
        emit_json(summary)
    return 0


def _refuse_unused(args: DashArgs, cfg: DashConfig, argv: list[str] = ()) -> None:
    """A flag the study would drop without a word is an error instead (given at its default
    value too: `--speed 4` is dropped as `--speed 3` would be)."""
    speeds = args.study_speed or ()
    if len(set(speeds)) != len(speeds):
        given = " ".join(f"{v:g}" for v in speeds)
        raise ValueError(f"--study-speed {given}: a speed given twice; give each once")
    if speeds and (flag_given(argv, "--speed") or cfg.speed != DashConfig().speed):
        raise ValueError(f"--speed {cfg.speed:g} with --study-speed: the study sets its speeds")
    if args.study_stop and (flag_given(argv, "--stop") or cfg.stop != DashConfig().stop):
        raise ValueError(f"--stop {cfg.stop} with --study-stop: the study runs every strategy")


def _study(
    args: DashArgs, cfg: DashConfig, run_p: Any, stand_p: Any, phases: Any, n: int, common: dict
) -> int:
    """--study-speed or --study-stop: the study's table and CSV (the stop study also its paired
    comparison, stop_pairs.csv), trials.csv, splits.csv and with --dr robots.csv (the studies
    pair robots: trial i of every group drives robot i)."""
    from cassie_dash.dash import studies as S
    from cassie_dash.dash import trials as T

    out = Path(args.out)
    if args.study_speed:
        from cassie_dash.dash.figures import plot_speed_study

        speeds = list(args.study_speed)
        rows, outcome, env = S.speed_study(run_p, stand_p, phases, speeds, cfg, trials=n, **common)
        S.write_speed_study_csv(rows, out / "speed_study.csv")
        plot_speed_study(rows, out / "speed_study.png", cfg.distance)
        written = [out / "speed_study.csv", out / "speed_study.png"]
        meta = {"trials_per_speed": n, "stop": cfg.stop}
    else:
        rows, outcome, env = S.stop_study(run_p, stand_p, phases, cfg, trials=n, **common)
        pairs = S.stop_pairs(outcome, n)
        S.write_study_csv(rows, out / "stop_study.csv")
        S.write_study_csv(pairs, out / "stop_pairs.csv")
        written = [out / "stop_study.csv", out / "stop_pairs.csv"]
        meta = {"trials_per_strategy": n, "speed": cfg.speed, "pairs": pairs}
    written += T.write_trials_csv(outcome, out / "trials.csv")
    if args.dr:
        T.write_robots_csv(env, outcome, out / "robots.csv", robots=n)
        written.append(out / "robots.csv")
    for table, fmt in ((rows, ".3f"), (meta.get("pairs", []), ".3g")):
        _table([{k: ("" if v is None else format(v, fmt) if isinstance(v, float) else v)
                 for k, v in r.items()} for r in table])  # fmt: skip
    _drop_stale(out, written)
    print("wrote " + ", ".join(str(p) for p in written))
    if args.json:
        emit_json({"study": rows} | meta)
    return 0


OUTPUTS = (
    "trials.csv", "splits.csv", "summary.json", "speed.png", "robots.csv", "dash.mp4",
    "stop_study.csv", "stop_pairs.csv", "speed_study.csv", "speed_study.png",
)  # fmt: skip
"""Every file a dash or study writes into --out."""


def _drop_stale(out: Path, written: list[Path]) -> None:
    """Remove what an earlier run left in --out that this one did not write (a robots.csv
    from a --dr run beside a nominal run's trials.csv would read as this run's); after the
    run, so a failed run loses nothing."""
    keep = {Path(p).name for p in written}
    for name in OUTPUTS:
        if name not in keep and (out / name).is_file():
            (out / name).unlink()
            print(f"removed stale {out / name} (not written by this run)")


def _json_text(obj: dict) -> str:
    import json

    return json.dumps(obj, indent=2) + "\n"


def _speed_figure(outcome: Any, dt: float, path: Path) -> None:
    from cassie_dash.dash.figures import plot_speed

    rec = outcome.record
    t0 = float(outcome.times[0, EVENTS.index("accelerate")])
    t0 = t0 if np.isfinite(t0) else 0.0
    time = rec.time.numpy() - t0
    speed = rec.speed.numpy()
    switches = [
        (float(outcome.times[0, EVENTS.index("accelerate")]) - t0, "running policy"),
        (float(outcome.times[0, EVENTS.index("switch")]) - t0, "standing policy"),
    ]
    others = speed[:, 1:] if speed.shape[1] > 1 else None
    plot_speed(
        time, speed[:, 0], rec.cmd[:, 0].numpy(), switches, float(outcome.finish_time[0]), path,
        others=others,
    )  # fmt: skip


def _print_trials(outcome: Any, summary: dict) -> None:
    rows = outcome.rows()
    if len(rows) <= 30:
        keep = ("trial", "time_s", "avg_speed", "success", "stop", "fell_stage", "fail_reason")
        _table([{k: (f"{r[k]:.2f}" if isinstance(r[k], float) else r[k]) for k in keep}
                for r in rows])  # fmt: skip
    ok = outcome.success
    line = f"success {int(ok.sum())}/{int(ok.numel())}"
    if bool(ok.any()):
        t, v = float(outcome.finish_time[ok].mean()), float(outcome.avg_speed[ok].mean())
        line += f"  time {t:.2f} s  avg speed {v:.2f} m/s"
    if summary.get("start_loss_s") is not None:
        cruise, loss = summary["cruise_speed"], summary["start_loss_s"]
        line += f"  (cruising {cruise:.2f} m/s, the start cost {loss:.2f} s; splits.csv)"
    print(line)
