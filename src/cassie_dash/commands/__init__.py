"""CLI commands beyond the benchmarks; importing this package registers them."""
