#!/usr/bin/env bash
# GPU session for the fleet core (issue 10), one call; results under $OUT:
#   gpu.txt                 the card, cores, warp's devices
#   backend_planning.md     benchmarks/backend_planning.py: the same scenes planned on native and mjx-warp (issue 10 section 3)
#   plan_warp.json / .log   rtc bench plan on mjx-warp: R = 1, 16, 128, 1024 as one fleet, beside one at a time (same GPU)
#   plan_native.json / .log rtc bench plan on native, all host cores: R = 128 (the CPU peer)
# Stages run under one deadline (DEADLINE_S, default 570 s). warp-lang and the MuJoCo wheels travel as for
# benchmarks/gpu_warp.sh (benchmarks/pack_warp.sh: one call a stash folder .stash1, .stash2, … puts warp and the wheels in /root/wst).
set -u
source benchmarks/gpu_env.sh   # $OUT, the deadline and stage(); wheels, warp, PYTHONPATH, $OUT/gpu.txt
quiet() { grep -v "^Module\|^Warp\|^   \|it/s\]\|robot/s" "$1" | tail -"${2:-25}"; }
rtc() { python3 -m rtcjax.cli "$@"; }
stage backend-planning "${BP_S:-170}" python3 benchmarks/backend_planning.py --backends native,mjx-warp \
  --sets "${BP_SETS:-ch5:20,ch4:10}" --seeds "${BP_SEEDS:-7,0,1,2,3}" --time-limit "${BP_LIMIT:-30}" \
  --json "$OUT/backend_planning.json" > "$OUT/backend_planning.md" 2> "$OUT/backend_planning.log"
quiet "$OUT/backend_planning.md" 30
stage plan-warp "${PLAN_S:-280}" python3 -m rtcjax.cli bench plan --robots "${PLAN_R:-1,16,128,1024}" --backend mjx-warp \
  --baseline-max "${BASE_MAX:-16}" --time-limit 60 --out "$OUT/plan_warp.json" > "$OUT/plan_warp.log" 2>&1
quiet "$OUT/plan_warp.log"
stage plan-native "${NAT_S:-100}" python3 -m rtcjax.cli bench plan --robots "${NAT_R:-128}" --backend native \
  --baseline-max "${NAT_BASE:-8}" --time-limit 60 --out "$OUT/plan_native.json" > "$OUT/plan_native.log" 2>&1
quiet "$OUT/plan_native.log"
