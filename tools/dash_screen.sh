#!/usr/bin/env bash
# Dash screening of a running-policy checkpoint (~2.5 min at nice 19): 10 dashes each at 4 and
# 5 m/s with the shipped standing policy and phases; prints the mean race time, the cruising
# speed and the start's cost (dash/splits.py). Usage: tools/dash_screen.sh POLICY [OUT]
set -euo pipefail
P=${1:?running policy folder or checkpoint}
OUT=${2:-runs/dash_screen}
CD="nice -n 19 ${CASSIE_DASH:-.venv/bin/cassie-dash}"
for v in 4 5; do
  $CD dash --run-policy "$P" --phases policies/run/phases.json --speed $v --trials 10 \
    --out "$OUT/$(basename "$P" .pt)_$v" --json 2>/dev/null | tail -1 | python3 -c "
import json, sys
d = json.loads(sys.stdin.read())
f = lambda k: -1 if d[k] is None else d[k]
print('$P $v m/s: time %.3f (finished %d, stood %d / 10) cruise %.3f start %.3f' % (
    f('finish_time_s'), d['n_finished'], d['n_success'], f('cruise_speed'), f('start_loss_s')))"
done
