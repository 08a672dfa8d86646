"""Learning curve in chunks: mean of training metrics per block of iterations.

Usage: python tools/curve.py METRICS_CSV [CHUNK [FIRST_ITERATION]] (default 100 iterations, all).
Empty cells (metrics a run did not log) are skipped.
"""

import csv
import sys

COLUMNS = (
    "mean_reward",
    "mean_episode_length",
    "fall_rate",
    "speed_error",
    "episode_speed_error",
    "action_std",
    "forward_speed",
    "samples_per_s",
)


def main(path: str, chunk: int = 100, first: int = 0) -> None:
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["iteration"]) >= first]
    print("iterations    samples_M " + " ".join(f"{c[:12]:>12}" for c in COLUMNS))
    for i in range(0, len(rows), chunk):
        block = rows[i : i + chunk]
        means = []
        for c in COLUMNS:
            vals = [float(r[c]) for r in block if r.get(c) not in (None, "")]
            means.append(f"{sum(vals) / len(vals):12.5g}" if vals else f"{'-':>12}")
        its = f"{block[0]['iteration']}-{block[-1]['iteration']}"
        print(f"{its:13} {float(block[-1]['samples']) / 1e6:9.1f} " + " ".join(means))


if __name__ == "__main__":
    a = sys.argv[1:]
    main(a[0], *(int(x) for x in a[1:]))
