#!/usr/bin/env bash
# Screen a campaign checkpoint between judgings (~3.5 min on 2 cores, at nice 19 beside
# training): nominal 4 and 5 m/s, randomized 5 m/s, and a heavy Cassie at 5 m/s (every body
# x1.15-1.25, the draws that limit the randomized run; docs/RESULTS.md). EPISODES worlds each
# for the randomized two (default 40: 20 leaves +-2 falls of noise). Usage:
# tools/screen.sh POLICY [EPISODES]
set -euo pipefail
P=${1:?policy folder or checkpoint}
N=${2:-40}
CD="nice -n 19 ${CASSIE_DASH:-.venv/bin/cassie-dash}"
row() { python3 -c "import json,sys; d=json.loads(sys.stdin.readlines()[-1]); print(' '.join('%g:%.3f/fell%.2f' % (s['command'], s['mean_speed'], s['fell_fraction']) for s in d['speeds']))"; }
a=$($CD eval run --policy "$P" --speeds 4,5 --seconds 13 --json 2>/dev/null | row)
b=$($CD eval run --policy "$P" --speeds 5 --seconds 13 --dr --episodes "$N" --json 2>/dev/null | row)
c=$($CD eval run --policy "$P" --speeds 5 --seconds 13 --dr --episodes "$N" \
  --randomization.mass 1.15 1.25 --json 2>/dev/null | row)
echo "$P nominal[$a] dr[$b] heavy[$c]"
