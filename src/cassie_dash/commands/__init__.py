"""CLI commands beyond the benchmarks; importing this package registers them."""

from cassie_dash.commands import evaluate, train  # noqa: F401
