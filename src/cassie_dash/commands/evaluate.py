"""`cassie-dash eval run` and `eval stand`."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING

import tyro

from cassie_dash.cli import _table, command, emit_json
from cassie_dash.sim.randomize import RandomizationConfig

if TYPE_CHECKING:
    from cassie_dash.analysis.evaluate import Evaluation


@dataclass
class EvalRunArgs:
    """Evaluate a running policy per commanded speed (deterministic actions; nominal robots
    unless --dr draws randomized robots and sensor noise)."""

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
    randomization: RandomizationConfig = RandomizationConfig()
    """The ranges drawn with `--dr`: by default today's training defaults, the same for every
    policy so that results compare (where the policy's own training drew others, e.g. a load
    mixture, the command says so); narrow one to see what it does to survival, e.g. `--dr
    --randomization.spring 1.1 1.2`. Its on/off switch is `--dr` (`--randomization.no-enabled`
    is refused)."""
    schedule: str = "hand"
    """Gait schedule: hand, optimized (cubic fit), table (per-speed top-5 means) or a JSON file."""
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
    out: str | None = None
    """Folder to write eval.csv (the table), gait.png (each speed's first episode: the clock's
    stance windows against the measured foot contact, titled with that episode's speed and
    clock agreement) and, with --video, the videos into."""
    gait_window: float = 2.0
    """Seconds at the end of each rollout that gait.png shows."""
    video: bool = False
    """Render each speed's first episode to OUT/speed_<i>_<v>ms.mp4 (needs --out, ffmpeg and
    MUJOCO_GL=egl without a display): time, speed and command, gait, each foot's clock phase
    (stance/swing) and load (on/off), and x on every frame."""


def _checked_speeds(args: EvalRunArgs) -> list[float]:
    """The speed list; ValueError on a bad list, gait offset or randomization switch."""
    try:
        speeds = [float(s) for s in args.speeds.split(",")]
    except ValueError:
        raise ValueError(
            f"--speeds {args.speeds!r}: expected comma-separated numbers, e.g. 0,1,2"
        ) from None
    for flag, v, lim in (
        ("--ratio-delta", args.ratio_delta, 0.9),
        ("--freq-delta", args.freq_delta, 2.5),
    ):
        if not -lim <= v <= lim:  # also NaN
            raise ValueError(
                f"{flag} {v}: allowed range [-{lim}, {lim}] (the schedule's whole range)"
            )
    if not args.randomization.enabled:
        raise ValueError(
            "--randomization.no-enabled: randomization is switched by --dr (on) or its absence "
            "(off); --randomization.FIELD LO HI only sets the ranges"
        )
    if not args.dr and args.randomization != RandomizationConfig():
        raise ValueError(
            "--randomization.FIELD LO HI sets a range drawn with --dr, and --dr is off: add --dr "
            "(without it the evaluation runs the nominal robot)"
        )
    if not 0 < args.gait_window <= 60:  # also NaN
        raise ValueError(f"--gait-window {args.gait_window}: allowed range (0, 60] s")
    if args.out is None and args.gait_window != EvalRunArgs.gait_window:
        raise ValueError("--gait-window sets gait.png, which only --out DIR writes: add --out")
    if args.video and args.out is None:
        raise ValueError("--video needs --out DIR (where the videos go)")
    if args.out is not None:
        from cassie_dash.io import check_out

        check_out(args.out, "dir")
    if args.video:
        from cassie_dash.analysis.video import check_video

        check_video()
    return speeds


def _write_outputs(args: EvalRunArgs, ev: Evaluation, table: list[dict]) -> None:
    """eval.csv, gait.png and, with --video, one MP4 per speed (its first episode) in --out."""
    from pathlib import Path

    from cassie_dash.analysis.evaluate import clock_stance, first_episodes, loaded
    from cassie_dash.analysis.figures import gait_figure
    from cassie_dash.analysis.video import render
    from cassie_dash.io import atomic_write_text, csv_text

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "eval.csv", csv_text(table))
    print(f"table: {out / 'eval.csv'}")
    tr, worlds = ev.trace, first_episodes(len(table), args.episodes)
    n = min(tr.steps, max(1, round(args.gait_window / tr.dt)))  # the last seconds of each run

    def title(r: dict, w: int) -> str:  # the drawn world's own numbers (episode 0)
        ran, agree = float(ev.world_speed[w]), float(ev.world_agreement[w])
        fell = " (fell)" if bool(tr.fell[w]) else ""
        gait = f"ratio {float(ev.ratio[w]):.2f}, {float(ev.freq[w]):.2f} Hz"
        return f"{r['command']:g} m/s: ran {ran:.2f} m/s, {gait}, clock agreement {agree:.2f}{fell}"

    titles = [title(r, w) for r, w in zip(table, worlds, strict=True)]
    stance, load = clock_stance(tr, ev.ratio), loaded(tr)
    up = tr.alive[-n:, worlds, None]  # nothing drawn after a fall
    gait_figure(
        out / "gait.png", (tr.steps - n + 1) * tr.dt, tr.dt,
        (stance[-n:, worlds] & up).numpy(), (load[-n:, worlds] & up).numpy(), titles,
    )  # fmt: skip
    print(f"gait diagram: {out / 'gait.png'}")
    videos = [out / f"speed_{k}_{r['command']:g}ms.mp4" for k, r in enumerate(table)]
    for old in sorted(set(out.glob("speed_*ms.mp4")) - set(videos if args.video else [])):
        old.unlink()  # an earlier run's: it would read as this one's
        print(f"removed stale {old} (not written by this run)")
    if not args.video:
        return
    for k, w in enumerate(worlds):
        qpos = tr.qpos[:, k].numpy().astype("float64")
        path = videos[k]
        text = _frame_text(ev, w, qpos, stance[:, w], load[:, w])
        frames = render(ev.env.sim.model_of(w), qpos, text, path, tr.dt, progress=True)
        print(f"video: {path} ({frames} frames)")


def _frame_text(ev: Evaluation, w: int, qpos, stance, load):
    """The overlay of world w's video frame t: time, speed and command, gait, the clock's
    phase of each foot against its load, x."""
    tr = ev.trace
    vx, cmd, alive = tr.base_vel[:, w, 0], tr.speed_cmd[:, w], tr.alive[:, w]
    gait = f"gait  ratio {float(ev.ratio[w]):.2f}, {float(ev.freq[w]):.2f} Hz"

    def feet(t: int) -> str:
        return "  ".join(
            f"{side} {'stance' if stance[t, f] else 'swing'}/{'on' if load[t, f] else 'off'}"
            for f, side in enumerate("LR")
        )

    def text(t: int) -> list[str]:
        return [
            f"time  {(t + 1) * tr.dt:6.2f} s",
            f"speed {vx[t]:5.2f} m/s (command {cmd[t]:.2f})",
            gait,
            f"clock/load  {feet(t)}",
            f"x     {qpos[t, 0]:6.1f} m" + ("" if alive[t] else "   fell"),
        ]

    return text


@command("eval run", "evaluate a running policy per commanded speed")
def eval_run_cmd(argv: list[str], prog: str) -> int:
    args = tyro.cli(EvalRunArgs, args=argv, prog=prog)
    from cassie_dash.analysis.evaluate import as_dicts, first_episodes, run_evaluation
    from cassie_dash.commands.common import load_run_policy
    from cassie_dash.gait.schedule import past_its_range, resolve
    from cassie_dash.learn.interface import say_randomization, warn_other_policy

    try:
        speeds = _checked_speeds(args)
        policy = load_run_policy(args.policy)
        warn_other_policy(args.schedule, args.policy)
        schedule = resolve(args.schedule)
        past = past_its_range(schedule, speeds)
        if past:
            print(f"warning: {past}", file=sys.stderr)
        if args.dr:
            say_randomization(policy, args.randomization)
        ev = run_evaluation(
            policy,
            speeds,
            seconds=args.seconds,
            settle_s=args.settle,
            ramp_s=args.ramp,
            episodes=args.episodes,
            dr=args.dr,
            randomization=args.randomization,
            schedule=schedule,
            ratio_delta=args.ratio_delta,
            freq_delta=args.freq_delta,
            physics_dt=args.physics_dt,
            seed=args.seed,
            progress=True,
            record_qpos=first_episodes(len(speeds), args.episodes) if args.video else (),
        )
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    table = as_dicts(ev.rows)
    _table(table)
    if args.out is not None:
        _write_outputs(args, ev, table)
    if args.json:
        emit_json({"policy": args.policy, "schedule": args.schedule, "speeds": table})
    return 0


@dataclass
class EvalStandArgs:
    """Standing success from pose-library states at a foot-apex phase and at random phases."""

    policy: str = "policies/stand"
    """Standing policy folder or checkpoint."""
    library: str = "policies/poses.npz"
    """Pose library of the running policy's states."""
    phases: str = "policies/run/phases.json"
    """Start/apex phases of the running policy (`cassie-dash phases`), for the apex starts;
    `--phases none`: random starts only (success_apex is then null)."""
    trials: int = 50
    """Trials per start kind."""
    nominal_seconds: float = 30.0
    """How long the nominal pose is held from standing still [s]; `nominal_held_s` is the time
    up to a fall (all of it without one)."""
    dr: bool = False
    """Dynamics randomization and sensor noise on."""
    seed: int = 0
    """Seed of the start-state draw, and of the randomized robots and noise with `--dr`."""
    json: bool = False
    """Print one JSON object as the last line."""


@command("eval stand", "evaluate a standing policy from its pose library")
def eval_stand_cmd(argv: list[str], prog: str) -> int:
    args = tyro.cli(EvalStandArgs, args=argv, prog=prog)
    try:
        out = stand_eval(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    _table([out])
    if args.json:
        emit_json(out)
    return 0


def stand_eval(args: EvalStandArgs) -> dict:
    """success_apex / success_random over `trials` library starts each, and the nominal hold."""
    from pathlib import Path

    import torch

    from cassie_dash.analysis.stand_eval import (
        StandCriteria,
        left_clock_apexes,
        run_stand_trials,
        select_starts,
    )
    from cassie_dash.dash.phases import GaitPhases
    from cassie_dash.dash.trials import load_role
    from cassie_dash.model.constants import NOMINAL_QPOS
    from cassie_dash.tasks.stand import load_pose_library

    random_only = args.phases.lower() == "none"
    for p in (args.policy, args.library) + (() if random_only else (args.phases,)):
        if not Path(p).exists():
            hint = " (--phases none: random starts only)" if p == args.phases else ""
            raise FileNotFoundError(f"{p} not found{hint}")
    if not 1 <= args.trials <= 10_000:
        raise ValueError(f"--trials {args.trials}: allowed range [1, 10000]")
    if not 0 < args.nominal_seconds <= 3600:  # also NaN
        raise ValueError(f"--nominal-seconds {args.nominal_seconds}: allowed range (0, 3600] s")
    policy = load_role(args.policy, "stand")
    lib = load_pose_library(args.library)
    apex = None
    if not random_only:
        if "phase" not in lib:
            raise ValueError(
                f"{args.library} records no clock phase per state, so no apex starts can be "
                "drawn (--phases none: random starts only)"
            )
        apex = left_clock_apexes(GaitPhases.load(args.phases).apex_phase)
    g = torch.Generator().manual_seed(args.seed)
    apex_idx, rand_idx = select_starts(lib, apex, args.trials, g)
    idx = torch.cat([apex_idx, rand_idx])
    crit = StandCriteria()
    res = run_stand_trials(
        policy,
        lib["qpos"][idx],
        lib["qvel"][idx],
        crit.reach_s + crit.hold_s,
        crit,
        args.dr,
        seed=args.seed,
    )
    n = int(apex_idx.numel())
    nom = run_stand_trials(
        policy,
        torch.tensor(NOMINAL_QPOS, dtype=torch.float32)[None],
        torch.zeros(1, 32),
        args.nominal_seconds,
        StandCriteria(reach_s=args.nominal_seconds, hold_s=0.0),
        args.dr,
        seed=args.seed,
    )

    def rate(x: torch.Tensor) -> float | None:
        return float(x.float().mean()) if x.numel() else None

    return {
        "trials": args.trials,
        "success_apex": rate(res["held"][:n]),
        "success_random": rate(res["held"][n:]),
        "fell_apex": rate(res["fell"][:n]),
        "fell_random": rate(res["fell"][n:]),
        "nominal_held_s": round(float(nom["up_s"][0]), 3),  # up to a fall, if any
        "apex_clock_phases": apex,  # the (left) clock phase at each foot's apex, as drawn
    }
