"""`cassie-dash phases` and `cassie-dash poses`: what the dash's transitions are measured on
(the start and apex phases kept with the running policy, the standing task's pose library).

Bad input prints one `error: ...` line on stderr and exits 2.
"""

from __future__ import annotations

import shlex
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from cassie_dash.cli import command, emit_json
from cassie_dash.commands.common import check_threads, guarded, load_run_policy, parse
from cassie_dash.io import check_out

SHIPPED_POLICY = "policies/run"


def check_shipped_out(args, default_out: str, why: str = "") -> None:
    """Refuse to overwrite a shipped file (`default_out`, the `--out` default) with what was
    measured on another policy (or, `why`, on other settings): the shipped dash, tests and
    docs read it, and it cannot always be regenerated bit for bit on another CPU."""
    if Path(args.out).resolve() != Path(default_out).resolve():
        return
    if Path(args.policy).resolve() != Path(SHIPPED_POLICY).resolve():
        why = f"--policy {args.policy} is not {SHIPPED_POLICY}"
    if why:
        raise ValueError(
            f"--out {args.out} is the shipped policy's; {why}: give --out a path of its own"
        )


# --- phases ---------------------------------------------------------------------------------------
@dataclass
class PhasesArgs:
    """Measure the running policy's start phase (GRF crossing) and apex phases stepping in place;
    writes the JSON (kept with the policy) and two figures beside it."""

    policy: str = SHIPPED_POLICY
    """Running policy: a folder (policy.pt + meta.json) or a checkpoint .pt."""
    steps: int = 1200
    """Policy steps per world."""
    settle: int = 80
    """First steps per world left out of the statistics."""
    worlds: int = 4
    """Parallel worlds."""
    out: str = "policies/run/phases.json"
    """Output JSON; figures <stem>_grf.png and <stem>_height.png go beside it."""
    seed: int = 0
    """Seed of the start perturbations."""
    threads: int = 2
    """Simulator threads."""
    stop_freq: float | None = 2.5
    """Clock frequency of the dash's stepping in place before the stop [Hz]; the apex phases
    are measured at it (2.5: the shipped phases' stop clock, docs/RESULTS.md session 18;
    `--stop-freq None`: the schedule's 0 m/s frequency)."""
    json: bool = False
    """Print the phases as one JSON object as the last line."""


@command("phases", "measure a running policy's start and foot-apex phases")
def phases_cmd(argv: list[str], prog: str) -> int:
    return guarded(lambda: _phases(parse(PhasesArgs, argv, prog)))


def _phases(args: PhasesArgs) -> int:
    from cassie_dash.dash.figures import plot_phase_grf, plot_phase_height
    from cassie_dash.dash.phases import GaitPhases, PhaseConfig, measure_phases
    from cassie_dash.learn.interface import policy_record

    check_threads(args.threads)
    cfg = PhaseConfig(
        steps=args.steps, settle_steps=args.settle, worlds=args.worlds, seed=args.seed,
        nthread=args.threads, stop_freq=args.stop_freq,
    )  # fmt: skip
    check_out(args.out, "file")
    check_shipped_out(args, PhasesArgs.out)
    policy = load_run_policy(args.policy)
    est, tr = measure_phases(policy, cfg, progress=True)
    regen = (
        f"cassie-dash phases --policy {shlex.quote(args.policy)} --steps {args.steps} "
        f"--settle {args.settle} --worlds {args.worlds} --seed {args.seed} "
        f"--stop-freq {args.stop_freq} --out {shlex.quote(args.out)}"
    )
    meta = est.meta | {
        "policy": policy_record(args.policy),
        "command": regen,
    }
    ph = GaitPhases(**{**asdict(est), "meta": meta})
    out = Path(args.out)
    v, apex_tr = tr.valid, tr.stop or tr
    phase, grf = tr.phase[v], tr.grf[v]
    va = apex_tr.valid
    apex_phase, z = apex_tr.phase[va], apex_tr.foot_z[va]
    foot_phase = np.stack([apex_phase, np.remainder(apex_phase + 0.5, 1.0)], axis=-1)
    grf_png = out.with_name(f"{out.stem}_grf.png")
    height_png = out.with_name(f"{out.stem}_height.png")
    plot_phase_grf(phase, grf, (ph.crossing_left, ph.crossing_right), grf_png)
    plot_phase_height(foot_phase, z, ph.apex_phase, height_png)
    ph.save(out)  # last: the JSON the dash reads never stands beside an older run's figures
    if est.meta["fell_worlds"]:
        print(
            f"warning: {est.meta['fell_worlds']} world(s) of {args.worlds} per rollout fell "
            "while stepping in place"
        )
    print(
        f"start phase {ph.start_phase:.3f} (crossings L {ph.crossing_left:.3f} / "
        f"R {ph.crossing_right:.3f}, n = {ph.n_crossings})  apex L {ph.apex_phase[0]:.3f} "
        f"R {ph.apex_phase[1]:.3f} ({ph.swing_source}, swings {ph.n_swings}, lock "
        f"{ph.apex_lock[0]:.2f} / {ph.apex_lock[1]:.2f}"
        + (f", at the stop clock {ph.stop_freq} Hz" if ph.stop_freq is not None else "")
        + ")\n"
        f"wrote {out}, {grf_png}, {height_png}"
    )
    if args.json:
        emit_json({"path": str(out), **asdict(ph)})
    return 0


# --- poses ----------------------------------------------------------------------------------------
@dataclass
class PosesArgs:
    """Record the pose library of the running policy (stepping in place, slow walking) for the
    standing task's resets."""

    policy: str = SHIPPED_POLICY
    """Running policy: a folder (policy.pt + meta.json) or a checkpoint .pt."""
    out: str = "policies/poses.npz"
    """Output .npz (qpos, qvel, phase, command, ratio, freq)."""
    steps: int = 400
    """Policy steps per world."""
    every: int = 8
    """Keep every n-th step after the settle."""
    repeats: int = 2
    """Worlds per speed command (with --dr, each a different robot)."""
    seed: int = 0
    """Seed of the start perturbations."""
    threads: int = 2
    """Simulator threads."""
    stop_freq: float | None = 2.5
    """Clock frequency of the commands <= 0 [Hz]: the phases' stop clock, where the dash hands
    over to the standing policy (2.5: the shipped one; `--stop-freq None`: the schedule's)."""
    dr: bool = False
    """Randomized robots (dynamics randomization and sensor noise) in the rollouts."""
    json: bool = False
    """Print {"path", "poses", "bytes"} as the last line."""


@command("poses", "record a running policy's stop states for the standing task")
def poses_cmd(argv: list[str], prog: str) -> int:
    return guarded(lambda: _poses(parse(PosesArgs, argv, prog)))


def _poses(args: PosesArgs) -> int:
    from cassie_dash.dash.poses import PoseConfig, collect_poses, save_poses
    from cassie_dash.learn.interface import policy_record

    check_out(args.out, "file")
    check_shipped_out(
        args, PosesArgs.out, "--dr (the shipped library is nominal)" if args.dr else ""
    )
    check_threads(args.threads)
    cfg = PoseConfig(
        steps=args.steps, every=args.every, repeats=args.repeats, seed=args.seed,
        nthread=args.threads, stop_freq=args.stop_freq, dr=args.dr,
    )  # fmt: skip
    lib = collect_poses(load_run_policy(args.policy), cfg, progress=True)
    save_poses(lib, args.out, policy=policy_record(args.policy), cfg=cfg)
    k, size = int(lib["qpos"].shape[0]), Path(args.out).stat().st_size
    cmds = sorted({round(float(c), 3) for c in lib["command"]})
    print(f"wrote {args.out}: {k} poses, {size / 1024:.0f} KiB, commands {cmds}")
    if args.json:
        emit_json({"path": args.out, "poses": k, "bytes": size})
    return 0
