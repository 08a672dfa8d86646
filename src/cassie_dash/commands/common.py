"""What the dash layer's commands share: bad input -> one `error: ...` line and exit 2; the
--threads check; loading the running policy."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import tyro

BAD_INPUT = 2


def guarded(fn: Callable[[], int]) -> int:
    """Run a command body; bad input -> message on stderr, exit 2."""
    try:
        return fn()
    except (ValueError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr, flush=True)
        return BAD_INPUT


def parse(cls: type, argv: list[str], prog: str) -> Any:
    """tyro parse; tyro reports a config's own ValueError (e.g. a bad speed) and exits 2."""
    return tyro.cli(cls, args=argv, prog=prog)


def check_threads(threads: int) -> None:
    """The flag's own name in the message, not the task config field it lands in."""
    if not 1 <= threads <= 1024:
        raise ValueError(f"--threads {threads}: allowed range [1, 1024]")


def load_run_policy(path: str) -> Any:
    from cassie_dash.dash.trials import RUN_OBS_DIM, require_policy
    from cassie_dash.learn.policy import Policy

    return Policy.load(require_policy(path, "run"), obs_dim=RUN_OBS_DIM)
