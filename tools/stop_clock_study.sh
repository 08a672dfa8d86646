#!/bin/bash
# Stop studies of a running/standing pair on several stop clocks (docs/RESULTS.md, the dash
# section, session 30): for each clock F the phases are measured on it (`none`: the schedule's
# own 0 m/s clock), then `dash --study-stop --trials 25` runs at 4 and 5 m/s with them.
# Usage: tools/stop_clock_study.sh OUT [RUN_POLICY [STAND_POLICY [CLOCKS...]]]
#   defaults: policies/run policies/stand, clocks "none 1.6 2.5". ~6 min per study on 2 cores.
# Writes OUT/phases_F.json, OUT/study_F_V/ and one line per study to OUT/summary.txt:
#   F V immediate/apex/apex-neg successes of 25.
set -euo pipefail
OUT=${1:?usage: tools/stop_clock_study.sh OUT [RUN_POLICY [STAND_POLICY [CLOCKS...]]]}
RUN=${2:-policies/run}
STAND=${3:-policies/stand}
shift $(( $# < 3 ? $# : 3 ))
CLOCKS=${*:-none 1.6 2.5}
B=${CASSIE_DASH:-.venv/bin/cassie-dash}
mkdir -p "$OUT"
for F in $CLOCKS; do
  P=$OUT/phases_$F.json
  if [ "$F" = none ]; then flag=(--stop-freq None); else flag=(--stop-freq "$F"); fi
  $B phases --policy "$RUN" "${flag[@]}" --out "$P" --json > "$OUT/phases_$F.log" 2>&1
  for V in 4 5; do
    $B dash --run-policy "$RUN" --stand-policy "$STAND" --phases "$P" --speed $V --study-stop \
      --trials 25 --out "$OUT/study_${F}_$V" --json > "$OUT/study_${F}_$V.log" 2>&1
    tail -1 "$OUT/study_${F}_$V.log" | python3 -c "import json, sys
d = json.load(sys.stdin)
print('$F', '$V', ' / '.join(str(r['success']) for r in d['study']))" | tee -a "$OUT/summary.txt"
  done
done
