"""From-scratch learning curves side by side at matched sample counts.

Usage: python tools/compare_scratch.py [--by-iteration] [NAME=METRICS.csv ...] (default: run
2's start, the campaign curve, against the from-scratch runs at 256 and 128 worlds, and
128's second seed).
Prints, per sample mark, each run's mean episode length, speed error, forward speed and
curriculum top speed (means of the rows within +-0.2M samples of the mark; '-' where a run has
none). --by-iteration: the same per PPO update (rows within +-25 iterations of the mark), to
tell "fewer samples per update" from "learns less per update".
"""

import csv
import sys

DEFAULT = {
    "run2": "policies/campaign/metrics.csv",
    "s35w256": "policies/campaign/scratch/w256_metrics.csv",
    "s35w128": "policies/campaign/scratch/w128_metrics.csv",
    "s37w128s1": "policies/campaign/scratch/w128_s1_metrics.csv",
}
KEYS = ("mean_episode_length", "speed_error", "forward_speed", "speed_max")
MARKS = (0.5e6, 1e6, 2e6, 3e6, 3.5e6, 4e6, 4.5e6, 5e6, 5.5e6, 6e6, 7e6, 8e6, 10e6, 12e6, 14e6)
ITER_MARKS = (250, 500, 750, 1000, 1250, 1500, 1750, 2000, 2500, 3000, 3500, 4000, 4500)


def load(path: str) -> list[dict[str, float]]:
    with open(path) as f:
        return [{k: float(v) for k, v in r.items() if v} for r in csv.DictReader(f)]


def at(rows: list[dict[str, float]], s: float, key: str, col: str = "samples") -> str:
    w = 2e5 if col == "samples" else 25
    sel = [r[key] for r in rows if abs(r[col] - s) <= w and key in r]
    return f"{sum(sel) / len(sel):.3f}" if sel else "-"


def main(paths: dict[str, str], by_iteration: bool = False) -> None:
    runs = {name: load(p) for name, p in paths.items()}
    col, marks = ("iteration", ITER_MARKS) if by_iteration else ("samples", MARKS)
    print(f"{col} | " + " | ".join(f"{k} ({'/'.join(runs)})" for k in KEYS))
    for s in marks:
        cells = ("/".join(at(r, s, k, col) for r in runs.values()) for k in KEYS)
        print((f"{s:.0f}" if by_iteration else f"{s / 1e6:.1f}M") + " | " + " | ".join(cells))


if __name__ == "__main__":
    args = sys.argv[1:]
    by_it = "--by-iteration" in args
    args = [a for a in args if a != "--by-iteration"]
    main(dict(a.split("=", 1) for a in args) if args else DEFAULT, by_it)
