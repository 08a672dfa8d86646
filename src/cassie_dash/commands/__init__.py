"""CLI commands beyond the benchmarks; importing this package registers them."""

from cassie_dash.commands import (  # noqa: F401
    analysis,
    bench,
    dash,
    evaluate,
    factors,
    phases,
    ship,
    train,
)
