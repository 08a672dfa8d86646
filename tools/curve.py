"""Learning curve in chunks: mean of training metrics per block of iterations.

Usage: python tools/curve.py METRICS_CSV [CHUNK [FIRST_ITERATION]] [--cols A,B,...]
(default 100 iterations, all, the COLUMNS below; any metrics.csv column can be named).
Empty cells (metrics a run did not log) are skipped; a column the file lacks shows '-'.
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
    "clock_agreement",
    "curriculum_top_fell",
    "samples_per_s",
)


def main(path: str, chunk: int = 100, first: int = 0, columns: tuple[str, ...] = COLUMNS) -> None:
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["iteration"]) >= first]
    print("iterations    samples_M " + " ".join(f"{c[:12]:>12}" for c in columns))
    for i in range(0, len(rows), chunk):
        block = rows[i : i + chunk]
        means = []
        for c in columns:
            vals = [float(r[c]) for r in block if r.get(c) not in (None, "")]
            means.append(f"{sum(vals) / len(vals):12.5g}" if vals else f"{'-':>12}")
        its = f"{block[0]['iteration']}-{block[-1]['iteration']}"
        print(f"{its:13} {float(block[-1]['samples']) / 1e6:9.1f} " + " ".join(means))


if __name__ == "__main__":
    a = sys.argv[1:]
    cols = COLUMNS
    if "--cols" in a:
        k = a.index("--cols")
        if k + 1 >= len(a):
            sys.exit("--cols needs a comma-separated list of columns, e.g. --cols fall_rate")
        cols = tuple(c for c in a[k + 1].split(",") if c)
        del a[k : k + 2]
    if not a:
        sys.exit(__doc__)
    main(a[0], *(int(x) for x in a[1:]), columns=cols)
