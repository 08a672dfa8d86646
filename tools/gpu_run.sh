#!/usr/bin/env bash
# One device call: install the carried wheels, benchmark MuJoCo Warp, train until LIMIT seconds
# are nearly used, and leave checkpoint.pt, metrics.csv and logs in $OUT.
#   bash tools/gpu_run.sh [ENVS=4096] [LIMIT=540]      (run with timeout_s=600)
# The warp-lang wheel arrives in parts (.whl/p0, p1 in earlier calls, copied to /tmp/wp; p2 now).
set -uo pipefail
export PYTHONUNBUFFERED=1
ENVS=${1:-4096}
LIMIT=${2:-540}
mkdir -p "$OUT"
PY=${PY:-python3}
DEVICE=${DEVICE:-cuda:0}
RESUME=${RESUME:-policies/run/checkpoint.pt}
RUN=${RUN:-/tmp/run}  # the training run folder (emptied first)
if [ -z "${SKIP_INSTALL:-}" ]; then
  mkdir -p /tmp/wp && cp .whl/p*/warp.part* /tmp/wp/ 2>/dev/null
  cat /tmp/wp/warp.part0? > /tmp/warp_lang-1.19.0-py3-none-manylinux_2_28_x86_64.whl
  $PY -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site \
    /tmp/warp_lang-1.19.0-py3-none-manylinux_2_28_x86_64.whl .whl/small/*.whl || exit 1
  export PYTHONPATH=/tmp/site:$PWD/src
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee "$OUT/device.txt"
fi
if [ -f .wpcache/warp-cache.tgz ]; then  # kernels compiled by an earlier session
  mkdir -p ~/.cache/warp && tar xzf .wpcache/warp-cache.tgz -C ~/.cache/warp
fi
# 1. check + speed: sim alone, then the task, at ENVS worlds (first one compiles the kernels)
timeout 240 $PY -m cassie_dash bench warp --worlds "$ENVS" --steps 10 --device "$DEVICE" \
  2>&1 | grep -v '^Module ' | tee "$OUT/bench.log"
timeout 120 $PY -m cassie_dash bench warp --worlds "$ENVS" --steps 10 --device "$DEVICE" --task \
  2>&1 | grep -v '^Module ' | tee -a "$OUT/bench.log"
# 2. train with what is left (60 s kept for the final save and the copies)
LEFT=$((LIMIT - SECONDS - 60))
if [ "$LEFT" -gt 30 ]; then
  rm -rf "$RUN"
  ARGS=(train run --envs "$ENVS" --max-seconds "$LEFT" --out "$RUN" --overwrite
        --backend warp --device "$DEVICE" --no-progress --samples 1000000000000)
  [ -f "$RESUME" ] && ARGS+=(--resume "$RESUME")
  timeout $((LEFT + 50)) $PY -m cassie_dash "${ARGS[@]}" 2>&1 | grep -v '^Module ' \
    > "$OUT/train.log"
  tail -2 "$OUT/train.log"
  cp -L "$RUN/latest.pt" "$OUT/checkpoint.pt" && cp "$RUN/metrics.csv" "$OUT/"
fi
# 3. the kernel cache, for the next session to carry as .wpcache/ (comes back if <= 16 MiB)
tar czf "$OUT/warp-cache.tgz" -C ~/.cache/warp . && ls -la "$OUT"
