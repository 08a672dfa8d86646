#!/usr/bin/env bash
# Judge a running-policy candidate against issue #9's bars in one go (~2 min on 2 cores):
# the judged eval (0-5 m/s), randomized survival at 3 and 4 m/s (20 episodes), and the four
# gait-offset corners at 3 m/s. clockX: fraction of (step, foot) pairs whose contact (> 30 N)
# matches the clock's stance (~0.5 for a gait that ignores the clock). Usage: tools/judge.sh POLICY
set -euo pipefail
P=${1:?policy folder or checkpoint}
CD=${CASSIE_DASH:-.venv/bin/cassie-dash}
row() { python3 -c "import json,sys; d=json.loads(sys.stdin.readlines()[-1]); print(' '.join('%g:%.3f/fell%.2f/clock%.2f' % (s['command'], s['mean_speed'], s['fell_fraction'], s['clock_agreement']) for s in d['speeds']))"; }
echo "judged: $($CD eval run --policy "$P" --speeds 0,1,2,3,4,5 --seconds 13 --json 2>/dev/null | row)"
echo "dr20:   $($CD eval run --policy "$P" --speeds 3,4 --seconds 13 --dr --episodes 20 --json 2>/dev/null | row)"
for r in -0.2 0.2; do for f in -0.625 0.625; do
  echo "corner r$r f$f: $($CD eval run --policy "$P" --speeds 3 --seconds 13 --ratio-delta $r --freq-delta $f --json 2>/dev/null | row)"
done; done
