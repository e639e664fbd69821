#!/usr/bin/env bash
# GPU session for the sharded fleet (issue 14 §1; issue 16 reruns it on 2 and 4 GPUs), one call; results under $OUT:
#   gpu.txt                the cards, cores, warp's devices
#   iterate.md / .json     benchmarks/sharded_fleet.py on mjx-warp: one planner iteration of R = SHARD_R robots × 15
#                          samples × 8 knots on 1 device, on 1 device through the sharded program (--mesh-baseline),
#                          and on SHARD_DEVICES (default all: every local GPU; e.g. 2,4); every robot's cost against 1 device
#   warehouse.md / .json   the same with a warehouse of R = WH_R robots, WH_ORDERS orders each (autonomous, 30 s limit)
# Stages under one deadline (DEADLINE_S, default 570 s; caps IT_S, WH_S). warp-lang and the MuJoCo wheels travel as for
# benchmarks/gpu_warp.sh (benchmarks/pack_warp.sh: one call a stash folder .stash1, .stash2, … puts warp and the wheels in /root/wst).
set -u
source benchmarks/gpu_env.sh   # $OUT, the deadline and stage(); wheels, warp, PYTHONPATH, $OUT/gpu.txt
BENCH=(python3 benchmarks/sharded_fleet.py --devices "${SHARD_DEVICES:-all}" --mesh-baseline --backend mjx-warp)
stage iterate "${IT_S:-240}" "${BENCH[@]}" --robots "${SHARD_R:-64,256,1024}" --json "$OUT/iterate.json" \
  > "$OUT/iterate.md" 2> "$OUT/iterate.log"
grep -v "^Module\|^Warp" "$OUT/iterate.md" | tail -12
stage warehouse "${WH_S:-330}" "${BENCH[@]}" --robots "${WH_R:-64,256}" --orders-per-robot "${WH_ORDERS:-1}" --time-limit 30 \
  --json "$OUT/warehouse.json" > "$OUT/warehouse.md" 2> "$OUT/warehouse.log"
grep -v "^Module\|^Warp" "$OUT/warehouse.md" | tail -12
