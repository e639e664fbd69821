#!/usr/bin/env bash
# GPU session for fleet scale (issues 10 and 11), in calls of at most 10 minutes; results under $OUT.
#   STAGES=plan       rtc bench plan, R = 1024 (env PLAN_R) as one fleet beside one at a time on mjx-warp
#                     (plan_warp.json/.log), and the same R on native, all host cores (plan_native.json/.log)
#   STAGES=fleets     the plan stage's fleets alone (no baselines), R = PLAN_R, on each of FLEET_BACKENDS (default
#                     "mjx-warp native"), each for at most FLEET_S (150) s: plan_fleet_<backend>.json/.log, with the
#                     wall seconds by which 50/90/99/100 % of the robots had finished (how much of the wall is the tail);
#                     FLEET_NOISE (m/s, default 0) gives every World velocity noise, so that native's plans, too, meet
#                     a model error (with 0 they hold exactly; benchmarks/RESULTS.md Session 43): files then end _n<noise>;
#                     FLEET_SEED (default 0) the planners' seed (the problems stay ch4 seeds 0 … R−1): files end _s<seed>;
#                     FLEET_SET planner settings, space separated (e.g. "restart_fresh_every=1": rtc bench plan --set),
#                     with FLEET_TAG (e.g. _fresh1) to tell their files apart
#   STAGES=tail       after STAGES=fleets in the same call: the mjx-warp fleet's TAIL_N (16) slowest robots' ch4 scenes
#                     solved again as one fleet on mjx-warp and on native, at most TAIL_ITERS (300) iterations, TAIL_S
#                     (150) s each: $OUT/tail.md (parity_table.py), whether the tail is the scenes' or the GPU's
#   STAGES=graph      the plan stage's mjx-warp fleet alone (no baseline) once per Warp graph mode in GRAPHS (default
#                     "default warp_staged"; RTC_WARP_GRAPH, rtcjax/dynamics/mjx_backend.py) and smallest fused call
#                     in BUCKETS (default 2048; RTC_MIN_BUCKET, rtcjax/optim/batch.py), R = PLAN_R (1024), each for at
#                     most GRAPH_S (200) s: plan_graph_<mode>_b<bucket>.json/.log; the "in calls" column says how much
#                     of the wall is the batched calls and how much the host's. A fresh machine first builds Warp's
#                     kernels (~100 s): session 26's R = 512 run did not finish in 215 s on a fresh machine
#   STAGES=latency    one rollout call's latency by batch size on mjx-warp beside the raw engine (LAT_BATCHES, default
#                     128,512,2048,4096; 10 objects, 8 knots; latency_<mode>.json/.log) once per Warp graph mode in LAT_GRAPHS
#                     (default "default"; e.g. "default jax warp_staged"): whether a smaller fused call (RTC_MIN_BUCKET) or
#                     another capture would return sooner. Session 27: ~0.8 ms an engine step at 128-512 worlds, a floor
#                     of ~0.32 s for a call of 400 steps; the first mjx-warp row on a fresh machine waits for Warp's kernel
#                     build (>150 s)
#   STAGES=warehouse  rtc warehouse, 1000 robots (env WH_R) × 10 000 ch4 orders (WH_N), one simulated operator per
#                     10 robots, on mjx-warp for at most WH_S s of wall (--part-s; a resumable part), then the same
#                     warehouse on native for NAT_WH_S s (WH_BACKENDS="warp native" by default); run folders /root/runs/wh_{warp,native} (a later call on the
#                     warm machine resumes them); each backend's summary, report, pictures and log in $OUT/wh_<b>.tar;
#                     WH_PROFILE="warp" (or "native", "all") runs that backend under cProfile (the main thread:
#                     the host's share of a fleet step) and adds profile.txt (by own time, then cumulative);
#                     WH_TAG (e.g. _r141) suffixes the run folders and tars, so that a variant (RTC_BUCKET_RATIO=1.41:
#                     finer buckets, rtcjax/optim/batch.py) runs fresh beside the default one on the same machine;
#                     WH_NOISE (m/s, default 0) the Worlds' velocity noise (thesis: 0.02; give it a WH_TAG too, e.g. _n0.02)
#   STAGES=batching   benchmarks/model_batching.py: one rollout call of MB_R (1024) robots × MB_K (4) samples on one
#                     shared model, on each robot's own `ch4` model and with Warp's contact pool ×2 and ×4, on mjx-warp
#                     beside native, for at most MB_S (240) s: batching.json/.log (does the fleet's call cost more than
#                     `rtc bench rollout`'s worlds, and why)
#   STAGES=parity     issue 10 §3: the same scenes (PAR_SETS, default ch4:10 ch4:20 ch5:10 ch5:20; PAR_SEEDS seeds
#                     each, default 10) planned by `rtc solve … --out` as one fleet per set on mjx-warp and on native,
#                     bounded by --max-iterations PAR_ITERS (default 150) instead of wall time, so that the two
#                     backends differ only in their physics; parity.md compares success and execution failures
#   STAGES=train      issue 12: rtc train --generate-auto TRAIN_AUTO (4000) --generate-human TRAIN_HUMAN (1500) on
#                     mjx-warp fleets of TRAIN_R (500) robots, 60 s orders, planning clock 0.2 s, for at most TRAIN_S
#                     s, its generation a part of TRAIN_PART_S (TRAIN_S − 90) s (a later call on the warm machine
#                     continues it); $OUT/train.log (its progress bars give the generation rate), the data so far
#                     ($OUT/train_data.tgz.part*: cat them | tar xz; data/<kind>/parts.jsonl holds each part's wall) and,
#                     when it finished, $OUT/train/report.json (its "generation": the wall each kind cost) and plots;
#                     TRAIN_PRESET (default ch5; e.g. heavy, in /root/train_heavy) and TRAIN_LIMIT (60 s) set the orders,
#                     TRAIN_COSTS (default ch4; ch5: the thesis's ch. 5 weights with the blocker term) their planner's costs;
#                     the checkpoint, once trained, as $OUT/train_ckpt.tgz
#   STAGES=ch5big     issue 12 §2 past the thesis's 30 robots: experiments/ch5_fleet.py's --big cells C5_BIG (default
#                     1000:1,1000:100: 1 000 robots, one simulated operator, and one per 10) × C5_N (1000: one order a
#                     robot, all at once) ch5 orders of C5_LIMIT (30) s, planning clock 0.2 s, C5_PLANNERS (default
#                     pgf,or-hitl-adaptive,autonomous; PGF with C5_PREDICTOR, default results/ch5_predictor_gpu/ckpt;
#                     /root/train: the checkpoints STAGES=train made on this machine, e.g. with TRAIN_COSTS=ch5 beside
#                     C5_EXTRA="--costs ch5", whose costs must match the checkpoint's),
#                     C5_PQ (default --plan-while-queued; C5_PQ= drops it), on mjx-warp, C5_EXTRA (more arguments,
#                     e.g. "--max-help 2"); C5_SIZES (e.g. 1,5,10,20,30): Fig. 5.5's one-operator sizes as operator
#                     teams (--teams: ceil(C5_N/s) fleets of each size s side by side, one run a planner; C5_BIG= then
#                     drops the --big cells), C5_NAME the table's name (default ch5_fleet_R1000),
#                     for at most C5_S (540) s (each cell resumes on a later call
#                     on the warm machine); $OUT/ch5big.log and $OUT/ch5big.tgz: the table, its plot, and each cell's
#                     summary, report, outcome events and events but iterations and knots (events_lite.jsonl; its
#                     full event log stays on the machine)
# warp-lang and the MuJoCo wheels travel as for benchmarks/gpu_warp.sh (benchmarks/pack_warp.sh: two calls
# puts warp and the wheels in /root/wst, one call a stash folder .stash1, .stash2, …). Stages share one deadline (DEADLINE_S, default 570 s). SAVE_CACHE=1 brings
# the compiled kernels back (cache.part*: copy them into .wc/, stash them with one more call; gpu_env.sh restores them).
set -u
# a later call on the warm machine finds the packages installed already (/tmp/site)
[ -d /tmp/site/mujoco ] && export SKIP_INSTALL=1
source benchmarks/gpu_env.sh   # $OUT, the deadline and stage(); wheels, warp, PYTHONPATH, $OUT/gpu.txt
quiet() { grep -v "^Module\|^Warp\|^   \|it/s\]\|robot/s\|order/s\]" "$1" | tail -"${2:-25}"; }
for s in ${STAGES:-plan}; do case $s in
plan)
  stage plan-warp "${PLAN_S:-330}" python3 -m rtcjax.cli bench plan --robots "${PLAN_R:-1024}" --backend mjx-warp \
    --baseline-max "${BASE_MAX:-16}" --time-limit 60 --out "$OUT/plan_warp.json" > "$OUT/plan_warp.log" 2>&1
  quiet "$OUT/plan_warp.log"
  stage plan-native "${NAT_S:-220}" python3 -m rtcjax.cli bench plan --robots "${PLAN_R:-1024}" --backend native \
    --baseline-max "${NAT_BASE:-8}" --time-limit 60 --out "$OUT/plan_native.json" > "$OUT/plan_native.log" 2>&1
  quiet "$OUT/plan_native.log";;
latency)
  for g in ${LAT_GRAPHS:-default}; do
    RTC_WARP_GRAPH=$g stage "latency-$g" "${LAT_S:-150}" python3 -m rtcjax.cli bench rollout --objects 10 \
      --batches "${LAT_BATCHES:-128,512,2048,4096}" --engines "${LAT_ENGINES:-mjx-warp,raw-batch}" --repeats 2 \
      --out "$OUT/latency_$g.json" > "$OUT/latency_$g.log" 2>&1
    quiet "$OUT/latency_$g.log" 12
  done;;
fleets)
  for be in ${FLEET_BACKENDS:-mjx-warp native}; do
    f=plan_fleet_$be${FLEET_NOISE:+_n$FLEET_NOISE}${FLEET_SEED:+_s$FLEET_SEED}${FLEET_TAG:-}
    sets=(); for kv in ${FLEET_SET:-}; do sets+=(--set "$kv"); done
    stage "fleet-$be" "${FLEET_S:-150}" python3 -m rtcjax.cli bench plan --robots "${PLAN_R:-1024}" --backend "$be" \
      --no-baseline --time-limit 60 --world-noise "${FLEET_NOISE:-0}" --seed "${FLEET_SEED:-0}" ${sets[@]+"${sets[@]}"} \
      --out "$OUT/$f.json" > "$OUT/$f.log" 2>&1
    quiet "$OUT/$f.log" 6
  done;;
tail)
  # the GPU fleet's slowest robots (STAGES=fleets' per_robot) solved again as one fleet on each backend, bounded by
  # iterations: whether their scenes are hard on both or on the GPU alone (issue 10 §3)
  J=$OUT/plan_fleet_mjx-warp.json; P=$OUT/parity; d=/tmp/tail_scenes; N=${TAIL_N:-16}; mkdir -p "$P" "$d"
  [ -f "$J" ] || { echo "tail: no $J: run STAGES=fleets first (in the same call)"; exit 2; }
  for s in $(python3 -c "import json; r = next(x for x in json.load(open('$J'))['rows'] if x.get('per_robot'))['per_robot']
print(*[x['seed'] for x in sorted(r, key=lambda x: -(x['done_s'] or 1e9))[:$N]])"); do
    python3 -m rtcjax.cli scene random --preset ch4 --seed "$s" --out "$d/s$s.json" > /dev/null
  done
  for be in mjx-warp native; do
    stage "tail-$be" "${TAIL_S:-150}" python3 -m rtcjax.cli solve "$d"/s*.json --planner autonomous --backend "$be" \
      --max-iterations "${TAIL_ITERS:-300}" --time-limit 100000 --seed 0 --quiet --out "$P/ch4_slowest-${N}_$be" \
      > "$P/ch4_slowest-${N}_$be.log" 2>&1
  done
  python3 "$SRC/benchmarks/parity_table.py" "$P" | tee "$OUT/tail.md";;
graph)
  for g in ${GRAPHS:-default warp_staged}; do for b in ${BUCKETS:-2048}; do
    RTC_WARP_GRAPH=$g RTC_MIN_BUCKET=$b stage "graph-$g-b$b" "${GRAPH_S:-200}" python3 -m rtcjax.cli bench plan \
      --robots "${PLAN_R:-1024}" --backend mjx-warp --no-baseline --time-limit 60 --out "$OUT/plan_graph_${g}_b$b.json" \
      > "$OUT/plan_graph_${g}_b$b.log" 2>&1
    quiet "$OUT/plan_graph_${g}_b$b.log" 8
  done; done;;
warehouse)
  R=${WH_R:-1000}; N=${WH_N:-10000}
  for b in ${WH_BACKENDS:-warp native}; do
    be=$([ $b = warp ] && echo mjx-warp || echo native); cap=$([ $b = warp ] && echo "${WH_S:-330}" || echo "${NAT_WH_S:-150}")
    run=/root/runs/wh_$b${WH_TAG:-}; res=$([ -f "$run/config.json" ] && echo --resume || true)   # a later call resumes it
    mkdir -p /root/runs
    prof=(); case " ${WH_PROFILE:-} " in *" $b "*|*" all "*) prof=(-m cProfile -o "$run.pstats");; esac   # cProfile's main thread
    # on a fresh machine (no Warp kernel cache) much of the ~180 s before the first fleet step falls outside the
    # part's clock (Session 33: a 290 s part was still running at a cap of 350 s): more margin then
    margin=60; [ $b = warp ] && [ -z "$(ls -A /root/.cache/warp 2>/dev/null)" ] && margin=200
    stage "warehouse-$b" $((cap + margin)) python3 "${prof[@]}" -m rtcjax.cli warehouse --robots "$R" --orders "$N" --preset ch4 --seed 0 \
      --planner or-hitl-adaptive --operator simulated --operators $(( R / 10 > 0 ? R / 10 : 1 )) --backend "$be" \
      --world-noise "${WH_NOISE:-0}" --part-s "$cap" --out "$run" $res > "$run.log" 2>&1
    quiet "$run.log" 6
    # one file a backend (a call returns at most 8): the summary, the report, its pictures and the log
    mkdir -p "$run"; cp "$run.log" "$run/log.txt"
    [ -f "$run.pstats" ] && python3 -c "import pstats,sys; s=pstats.Stats(sys.argv[1], stream=sys.stdout); s.sort_stats('tottime').print_stats(45); s.sort_stats('cumulative').print_stats(60)" "$run.pstats" > "$run/profile.txt" 2>&1
    tar cf "$OUT/wh_$b${WH_TAG:-}.tar" -C "$run" log.txt $(cd "$run" && ls summary.json report.md profile.txt *.png 2>/dev/null)
    python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print({k: s.get(k) for k in ('orders','successes','orders_last_part','wall_s_last_part','rollouts_last_part','fleet_steps_last_part','call_s_last_part','calls_last_part','first_order_wall_s_last_part','orders_per_wall_s_after_first_last_part','queue_spent_wall_s_last_part','warp_last_part','wall_s_by_part_last_part','complete')})" "$run/summary.json" || true
  done;;
batching)
  # benchmarks/model_batching.py: one call's wall on one shared model, on each robot's own, and with Warp's contact
  # pool grown (×2, ×4), on mjx-warp beside native (all host cores), MB_R robots × MB_K samples
  stage batching "${MB_S:-240}" python3 benchmarks/model_batching.py --robots "${MB_R:-1024}" --samples "${MB_K:-4}" \
    --out "$OUT/batching.json" > "$OUT/batching.log" 2>&1
  grep -v "^{" "$OUT/batching.log" | quiet /dev/stdin 14;;
parity)
  P=$OUT/parity; mkdir -p "$P"
  for set in ${PAR_SETS:-ch4:10 ch4:20 ch5:10 ch5:20}; do
    pre=${set%%:*}; nob=${set##*:}; d=/tmp/parity_scenes/${pre}_$nob; mkdir -p "$d"
    for s in $(seq 0 $(( ${PAR_SEEDS:-10} - 1 ))); do
      [ -f "$d/s$s.json" ] || python3 -m rtcjax.cli scene random --preset "$pre" --seed "$s" --objects "$nob" --out "$d/s$s.json" > /dev/null
    done
    for be in mjx-warp native; do
      stage "parity-$set-$be" "${PAR_S:-150}" python3 -m rtcjax.cli solve "$d"/s*.json --planner autonomous --backend "$be" \
        --max-iterations "${PAR_ITERS:-150}" --time-limit 100000 --seed 0 --quiet --out "$P/${pre}_${nob}_$be" > "$P/${pre}_${nob}_$be.log" 2>&1
    done
  done
  python3 "$SRC/benchmarks/parity_table.py" "$P" | tee "$OUT/parity.md";;
train)
  # --part-s ends the generation cleanly before the stage's cap, so each part logs its wall (data/<kind>/parts.jsonl)
  TD=/root/train${TRAIN_PRESET:+_$TRAIN_PRESET}   # another preset: its own folder (a later call continues it)
  stage train "${TRAIN_S:-540}" python3 -m rtcjax.cli train --generate-auto "${TRAIN_AUTO:-4000}" \
    --generate-human "${TRAIN_HUMAN:-1500}" --robots "${TRAIN_R:-500}" --time-limit "${TRAIN_LIMIT:-60}" \
    --planning-clock 0.2 --preset "${TRAIN_PRESET:-ch5}" --costs "${TRAIN_COSTS:-ch4}" --backend mjx-warp --epochs 200 --seed 0 \
    --part-s "${TRAIN_PART_S:-$(( ${TRAIN_S:-540} - 90 ))}" --out "$TD" > "$OUT/train.log" 2>&1
  tr '\r' '\n' < "$OUT/train.log" | quiet /dev/stdin 15
  mkdir -p "$OUT/train" && cp "$TD"/report.json "$TD"/*.png "$OUT/train/" 2>/dev/null
  # the generated data (event logs, parts' walls) in pieces of 15 MB: train again on the CPU from them
  tar czf - -C "$TD" data | split -b 15M - "$OUT/train_data.tgz.part"
  # the checkpoints (auto/, human/; < 1 MB) once trained: $TD is STAGES=ch5big's C5_PREDICTOR on this machine
  [ -d "$TD/human" ] && tar czf "$OUT/train_ckpt.tgz" -C "$TD" auto human;;
ch5big)
  C5=/root/c5; mkdir -p "$C5"; NAME=${C5_NAME:-ch5_fleet_R1000}
  stage ch5big "${C5_S:-540}" python3 experiments/ch5_fleet.py --predictor "${C5_PREDICTOR:-results/ch5_predictor_gpu/ckpt}" \
    --sizes "${C5_SIZES:-}" ${C5_SIZES:+--teams --orders "${C5_N:-1000}"} \
    --big "${C5_BIG-1000:1,1000:100}" --big-orders "${C5_N:-1000}" --planners "${C5_PLANNERS:-pgf,or-hitl-adaptive,autonomous}" \
    ${C5_PQ---plan-while-queued} --backend mjx-warp --time-limit "${C5_LIMIT:-30}" --planning-clock 0.2 --out "$C5" --name "$NAME" ${C5_EXTRA:-} \
    > "$OUT/ch5big.log" 2>&1
  tr '\r' '\n' < "$OUT/ch5big.log" | quiet /dev/stdin 12
  # the outcomes alone of each cell's event log (the paired statistics' input), beside its summary and report
  # and events_lite.jsonl: every event but the iterations and knots (requests, answers, windows, bookings, outcomes), enough
  # for experiments/ch5_fleet.py --only-finished to tabulate the cell again (renamed events.jsonl)
  for d in "$C5"/warehouse/*/; do
    grep '"type": "outcome"' "$d/events.jsonl" > "$d/outcomes.jsonl" 2>/dev/null
    grep -v '"type": "iteration"\|"type": "knot"' "$d/events.jsonl" > "$d/events_lite.jsonl" 2>/dev/null
  done
  (cd "$C5" && tar czf "$OUT/ch5big.tgz" $(ls "$NAME".* 2>/dev/null) $(ls warehouse/*/{config.json,summary.json,report.md,outcomes.jsonl,events_lite.jsonl,*.png} 2>/dev/null));;
esac; done
# SAVE_CACHE=1: Warp's kernel cache back as $OUT/cache.part0, 1, … (15 MiB each); SAVE_CACHE=all: the JAX cache
# with it. At most 8 files come back from a call, so the stages keep their own files few (the warehouse: one tar a
# backend); see benchmarks/gpu_env.sh for the way back in
if [ -n "${SAVE_CACHE:-}" ]; then
  tar cf - -C /root/.cache warp $([ "$SAVE_CACHE" = all ] && echo rtcjax) 2> /dev/null | xz -T0 -6 | split -b 15m -d -a 1 - "$OUT/cache.part"
  ls -l "$OUT"/cache.part*
fi
