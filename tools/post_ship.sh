#!/usr/bin/env bash
# Regenerate everything that depends on the shipped running policy, after `cassie-dash ship run`:
# phases (stored with the policy), the pose library, the stand eval, the judged and randomized
# evals, the dash at 4 and 5 m/s, both stop studies, the video, the search and the mechanics.
# The phases and the pose library are written in place (policies/run/phases.json,
# policies/poses.npz: they belong to the newly shipped policy; `git checkout` them to evaluate
# a candidate without shipping it); every other output under OUT (default runs/post), each
# step's last stdout line (JSON) in OUT/<step>.json. About 9 min on 2 idle cores (sessions
# 27-28). Copy into docs/ and policies/ by hand what is shipped (policies/campaign/README.md,
# "Screen, judge, ship").
# STOP_FREQ (default 2.5 Hz; "none" for the schedule's clock): the dash's stop clock, passed to
# `phases` and `poses` (docs/RESULTS.md, session 18).
# Usage: [STOP_FREQ=F] tools/post_ship.sh [OUT]
set -euo pipefail
OUT=${1:-runs/post}
CD=${CASSIE_DASH:-.venv/bin/cassie-dash}
mkdir -p "$OUT"
STOP_FREQ=${STOP_FREQ:-2.5}
STOP=(--stop-freq "$STOP_FREQ")
if [ "$STOP_FREQ" = none ]; then STOP=(--stop-freq None); fi
step() {  # step NAME ARGS...: run a command, keep its log and its last line
  local name=$1
  shift
  echo "== $name: $*"
  "$CD" "$@" > "$OUT/$name.log" 2>&1
  tail -1 "$OUT/$name.log" > "$OUT/$name.json"
  cut -c1-300 "$OUT/$name.json"
}
step phases phases --policy policies/run "${STOP[@]}" --out policies/run/phases.json --json
step poses poses --policy policies/run "${STOP[@]}" --out policies/poses.npz --json
step stand eval stand --json
step judged eval run --speeds 0,1,2,3,4,5 --seconds 13 --json
step dr20 eval run --speeds 3,4 --seconds 13 --dr --episodes 20 --json
step dr100 eval run --speeds 4 --seconds 13 --dr --episodes 100 --json
step dash4 dash --speed 4 --out "$OUT/dash4" --json
step dash5 dash --speed 5 --out "$OUT/dash5" --json
step study4 dash --speed 4 --study-stop --trials 25 --out "$OUT/study4" --json
step study5 dash --speed 5 --study-stop --trials 25 --out "$OUT/study5" --json
step search search --policy policies/run --out "$OUT/search" --json
step dash5_table dash --speed 5 --schedule "$OUT/search/table.json" --out "$OUT/dash5_table" --json
step dash5_opt dash --speed 5 --schedule "$OUT/search/schedule.json" --out "$OUT/dash5_opt" --json
step mechanics mechanics --policy policies/run --schedule "$OUT/search/schedule.json" \
  --top5 "$OUT/search/top5.csv" --out "$OUT/mechanics" --json
MUJOCO_GL=egl step video dash --speed 4 --video --out "$OUT/video" --json
