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
    """The running policy at `path` (a standing one is refused by name)."""
    from cassie_dash.dash.trials import load_role

    return load_role(path, "run")


def flag_given(argv: list[str], *flags: str) -> bool:
    """Whether any of ``flags`` is on the command line, as ``--flag V`` or ``--flag=V``, with
    its words joined by ``-`` or ``_`` (tyro takes both): a flag given with its default value
    is still given, which comparing the parsed value with the default cannot tell."""
    want = {f.lstrip("-").replace("_", "-") for f in flags}
    for a in argv:
        if a == "--":
            break
        if a.startswith("--") and a[2:].split("=", 1)[0].replace("_", "-") in want:
            return True
    return False


def flag_value(argv: list[str], flag: str) -> str | None:
    """The value of ``flag`` in ``argv`` (``--flag V`` or ``--flag=V``; the last one wins)."""
    value = None
    for i, a in enumerate(argv):
        if a == flag and i + 1 < len(argv):
            value = argv[i + 1]
        elif a.startswith(flag + "="):
            value = a.split("=", 1)[1]
    return value
