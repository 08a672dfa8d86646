"""`cassie-dash eval factors`: which randomized factor makes a running policy fall.

Bad input prints one `error: ...` line on stderr and exits 2.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Literal

from cassie_dash.cli import _table, command, emit_json
from cassie_dash.commands.common import guarded, load_run_policy, parse
from cassie_dash.sim.randomize import RandomizationConfig


@dataclass
class EvalFactorsArgs:
    """Fall rates of a running policy with each randomized factor drawn alone and with all but
    one (paired worlds: the same robots but for the varied factor; McNemar's p per variant
    against its reference)."""

    policy: str = "policies/run"
    """Policy folder, policy.pt or training checkpoint."""
    speeds: str = "4"
    """Comma-separated speed commands [m/s]."""
    mode: Literal["both", "alone", "without"] = "both"
    """`alone`: each factor drawn, the others nominal (against `noise only`); `without`: all
    drawn but one (against `all`); `both`."""
    episodes: int = 32
    """Randomized worlds per speed and variant."""
    seconds: float = 10.0
    """Episode length [s]."""
    settle: float = 3.0
    """Settling time excluded from the mean speed [s]."""
    ramp: float = 2.0
    """Time to ramp the command from 0 to the target [s]."""
    randomization: RandomizationConfig = RandomizationConfig()
    """The ranges of `all` (today's training defaults unless set); each variant takes a
    factor's range from here or sets it nominal."""
    schedule: str = "hand"
    """Gait schedule: hand, optimized (cubic fit), table or a JSON file."""
    physics_dt: float = 0.0005
    """Physics step [s] of the evaluation (2 kHz)."""
    seed: int = 0
    """Seed of the randomized robots and the noise (the same for every variant: paired)."""
    out: str | None = None
    """CSV file to write the table to. With it the study resumes: each finished variant waits
    in `.NAME.chunks` beside the file until the table is written, and a rerun of the same
    study (policy weights, speeds, ranges, seed, ...) evaluates only the variants missing."""
    json: bool = False
    """Print one JSON object {"rows": [...]} as the last line."""


def _speeds(text: str) -> list[float]:
    """The speed list; a speed given twice is refused (the rows pair by speed)."""
    try:
        speeds = [float(s) for s in text.split(",")]
    except ValueError:
        raise ValueError(
            f"--speeds {text!r}: expected comma-separated numbers, e.g. 3.5,4"
        ) from None
    if len(set(speeds)) != len(speeds):
        raise ValueError(f"--speeds {text}: a speed given twice; give each once")
    return speeds


CHUNK_FORMAT = 1
"""Version of the saved variants' layout (`fell`, `world_speed`, `mean_speed`)."""


def _cache(args: EvalFactorsArgs, schedule: object):
    """The study's variant cache beside `--out`, keyed by what its numbers depend on."""
    from pathlib import Path

    import mujoco

    from cassie_dash.analysis.chunk_cache import ChunkCache, study_key
    from cassie_dash.learn.interface import weights_sha256

    out = Path(args.out)
    key = study_key(
        policy=weights_sha256(args.policy), speeds=_speeds(args.speeds), episodes=args.episodes,
        seconds=args.seconds, settle=args.settle, ramp=args.ramp, schedule=repr(schedule),
        physics_dt=args.physics_dt, seed=args.seed, format=CHUNK_FORMAT,
        mujoco=mujoco.__version__,
    )  # fmt: skip
    return ChunkCache(out.parent / f".{out.name}.chunks", key)


@command(
    "eval factors", "which randomized factor makes a running policy fall (alone / all but one)"
)
def eval_factors_cmd(argv: list[str], prog: str) -> int:
    args = parse(EvalFactorsArgs, argv, prog)
    return guarded(lambda: _run(args))


def _run(args: EvalFactorsArgs) -> int:
    from rich.progress import Progress

    from cassie_dash.analysis.factors import drawn_factors, factor_study, variants
    from cassie_dash.gait.schedule import resolve
    from cassie_dash.io import atomic_write_text, check_out, csv_text
    from cassie_dash.learn.interface import say_randomization

    speeds = _speeds(args.speeds)
    if not 1 <= args.episodes <= 10_000:
        raise ValueError(f"--episodes {args.episodes}: allowed range [1, 10000]")
    if not args.randomization.enabled:
        raise ValueError("--randomization.no-enabled: the study always randomizes; set ranges")
    if not drawn_factors(args.randomization):
        raise ValueError("every --randomization range is nominal: nothing to vary")
    if args.out is not None:
        check_out(args.out, "file")
    modes = ("alone", "without") if args.mode == "both" else (args.mode,)
    policy = load_run_policy(args.policy)
    say_randomization(policy, args.randomization)
    n = len(variants(args.randomization, modes))
    schedule = resolve(args.schedule)
    cache = None if args.out is None else _cache(args, schedule)
    if cache is not None and any(cache.folder.glob("chunk*.npz")):
        print(f"resuming: variants saved in {cache.folder} are read back", file=sys.stderr)
    with Progress(transient=True) as bar:
        task = bar.add_task("variants", total=n)

        def step(i: int, label: str) -> None:
            bar.update(task, completed=i, description=label)

        rows = factor_study(
            policy, speeds, args.randomization, modes, episodes=args.episodes, seed=args.seed,
            on_variant=step, cache=cache, seconds=args.seconds, settle_s=args.settle,
            ramp_s=args.ramp, schedule=schedule, physics_dt=args.physics_dt,
        )  # fmt: skip
    _table([{k: v for k, v in r.items() if k != "fell_fraction"} for r in rows])
    if args.out is not None:
        atomic_write_text(args.out, csv_text(rows))
        print(f"table: {args.out}", file=sys.stderr)
    if cache is not None:
        cache.clear()
    if args.json:
        emit_json({"policy": args.policy, "episodes": args.episodes, "rows": rows})
    return 0
