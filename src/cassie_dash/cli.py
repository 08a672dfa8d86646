"""`cassie-dash`: one entry point; each command is a thin function over the layers.

    cassie-dash bench sim|env|train|warp [--quick] [--json]
    cassie-dash train run|stand [--envs N] [--samples S] [--out DIR] [--resume PATH] ...
    cassie-dash eval run|stand|factors [...]
    cassie-dash ship run|stand [--checkpoint C] [--out DIR]
    cassie-dash search | mechanics | dash | phases | poses | curves [...]

Flags are parsed by tyro from each command's dataclass; nested config fields are overridden by
name, e.g. `--task.speed-range 0 3` or `--ppo.learning-rate 1e-4`.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import tyro

from cassie_dash.checks import check_ranges

Command = Callable[[list[str], str], int]
COMMANDS: dict[str, Command] = {}
SUMMARIES: dict[str, str] = {}
"""One line per command for `cassie-dash --help` (`cassie-dash CMD --help` has the rest)."""


def command(name: str, summary: str) -> Callable[[Command], Command]:
    """Register ``fn`` as `cassie-dash NAME` (one or two words)."""

    def deco(fn: Command) -> Command:
        COMMANDS[name], SUMMARIES[name] = fn, summary
        return fn

    return deco


def emit_json(obj: dict) -> None:
    """The last stdout line: one JSON object."""
    print(json.dumps(obj), flush=True)


@contextmanager
def ticking(label: str, total: int) -> Iterator[Callable[[], None]]:
    """A transient progress bar over a benchmark's `total` measurements; yields the callback
    that advances it (benchmarks call it between timed sections)."""
    from rich.progress import Progress

    with Progress(transient=True) as bar:
        task = bar.add_task(label, total=total)
        yield lambda: bar.advance(task)


@dataclass
class BenchSimArgs:
    """Policy steps/s of the batched simulator vs plain mj_step loops (the ceiling)."""

    quick: bool = False
    """Short measurements (< 30 s in all)."""
    json: bool = False
    """Print one JSON object {"results": [...]} as the last line."""


@command("bench sim", "policy steps/s of the batched simulator vs plain mj_step loops")
def bench_sim_cmd(argv: list[str], prog: str) -> int:
    args = tyro.cli(BenchSimArgs, args=argv, prog=prog)
    from cassie_dash.sim.bench import bench_sim

    ns, seconds, repeats = ((1, 16, 64), 0.25, 3) if args.quick else ((1, 16, 64, 256), 1.0, 2)
    with ticking("bench sim", len(ns) * 2 * repeats) as tick:
        rows = bench_sim(ns=ns, threads=(1, 2), seconds=seconds, repeats=repeats, tick=tick)
    _table(rows)
    if args.json:
        emit_json({"results": rows})
    return 0


@dataclass
class BenchEnvArgs:
    """Task steps/s (all task computations) vs the simulator alone, same worlds, same run."""

    quick: bool = False
    """Short measurement."""
    json: bool = False
    """Print one JSON object with `ratio` and `results` as the last line."""
    envs: int = 64
    """Number of worlds."""
    threads: int = 2
    """Simulator threads."""

    def __post_init__(self) -> None:
        check_ranges(
            "bench env", {"envs": (self.envs, 1, 1_000_000), "threads": (self.threads, 1, 1024)}
        )


@command("bench env", "task steps/s vs the simulator alone")
def bench_env_cmd(argv: list[str], prog: str) -> int:
    args = tyro.cli(BenchEnvArgs, args=argv, prog=prog)
    from cassie_dash.tasks.bench import bench_env

    with ticking("bench env", 2 * 2) as tick:
        row = bench_env(args.envs, args.threads, 100 if args.quick else 400, 2, tick)
    _table([row])
    if args.json:
        emit_json({"ratio": row["ratio"], "results": [row]})
    return 0


def _table(rows: list[dict]) -> None:
    from rich.console import Console
    from rich.table import Table

    if not rows:
        return
    from rich.cells import cell_len

    keys = list(dict.fromkeys(k for r in rows for k in r))  # every row's columns, in order
    t = Table()
    for k in keys:
        t.add_column(k)
    cells = [[str(r.get(k, "")) for k in keys] for r in rows]
    for c in cells:
        t.add_row(*c)
    # whole column names and numbers, wider than a narrow terminal or a pipe's 80 columns
    # rather than cut to "mean_spe…" (a table is read and copied for its values)
    need = sum(max(cell_len(k), *(cell_len(c[i]) for c in cells)) + 3 for i, k in enumerate(keys))
    need += 1
    console = Console(stderr=False)
    if need > console.width:
        console = Console(stderr=False, width=need)
    console.print(t)


def _register_more() -> None:
    """Commands that live in their own modules (kept out of this file's imports)."""
    from cassie_dash import commands  # noqa: F401  (registers train/eval/search/... commands)


def main(argv: list[str] | None = None) -> int:
    """Dispatch to a command; a reader that closes the pipe early (`| head`) ends it quietly."""
    try:
        return _dispatch(list(sys.argv[1:] if argv is None else argv))
    except KeyboardInterrupt:  # Ctrl-C: what the command had written atomically stays
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader is gone: point stdout at /dev/null so the interpreter's final flush is silent
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


def _dispatch(argv: list[str]) -> int:
    _register_more()
    for n_words in (2, 1):
        name = " ".join(argv[:n_words])
        if len(argv) >= n_words and name in COMMANDS:
            return COMMANDS[name](argv[n_words:], f"cassie-dash {name}")
    group = sorted(n for n in COMMANDS if argv and n.split()[0] == argv[0] and " " in n)
    rest = argv[1:] if group else argv
    asked = not rest or rest[0] in ("-h", "--help")  # `cassie-dash train`: its subcommands
    stream = sys.stdout if asked else sys.stderr
    if not asked:
        print(f"error: unknown command {' '.join(argv[: 2 if group else 1])!r}", file=stream)
    head = f"{argv[0]} <{'|'.join(n.split()[1] for n in group)}>" if group else "<command>"
    print(f"usage: cassie-dash {head} [flags]   (cassie-dash <command> --help)\n", file=stream)
    names = group or sorted(COMMANDS)
    width = max(map(len, names))
    print("commands:", file=stream)
    for name in names:
        print(f"  {name:<{width}}  {SUMMARIES.get(name, '')}".rstrip(), file=stream)
    return 0 if asked else 2


if __name__ == "__main__":  # `python -m cassie_dash.cli`: dispatch through the imported module,
    from cassie_dash.cli import main as _main  # whose registry the command modules fill

    sys.exit(_main())
