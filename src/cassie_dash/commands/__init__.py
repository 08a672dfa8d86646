"""CLI commands beyond the benchmarks; importing this package registers them."""

from cassie_dash.commands import analysis, bench_warp, dash, evaluate, ship, train  # noqa: F401
