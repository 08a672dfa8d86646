#!/usr/bin/env bash
# Checkpoint selection on a held-out seed: randomization on, seed 1, 8 episodes per speed at
# 0-5 m/s (the judged evaluations are deterministic or seed 0). Prints speed:mean/fell per speed.
# Usage: tools/select_checkpoints.sh RUN_DIR ITERATION...
set -euo pipefail
dir=$1
shift
for it in "$@"; do
  f=$dir/model_$(printf %06d "$it").pt
  [ -f "$f" ] || { echo "missing $f"; continue; }
  out=$dir/select_$it.json
  .venv/bin/cassie-dash eval run --policy "$f" --speeds 0,1,2,3,4,5 --seconds 13 --episodes 8 \
    --dr --seed 1 --json 2>/dev/null | tail -1 > "$out"
  python3 - "$out" "$it" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
cells = []
for r in d["speeds"]:
    v = r["mean_speed"] if r["mean_speed"] is not None else float("nan")
    cells.append(f"{r['command']:.0f}:{v:.2f}/{r['fell_fraction']:.2f}")
print(sys.argv[2], " ".join(cells))
PY
done
