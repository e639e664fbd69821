#!/usr/bin/env bash
# GPU session for planning on mjx-warp (issue 10, section 3), in one call (results under $OUT):
#   gpu.txt        the card (nvidia-smi), cores, warp's devices
#   diag.md/.json  benchmarks/gpu_planning_diag.py: the planner's first batch on native and on mjx-warp variants,
#                  and one engine step from 512 contact states of native on mjx-warp and mjx (DIAG_ONESTEP)
#   plan.md/.json  benchmarks/backend_planning.py: solve() on native, mjx-warp and the mjx-warp variants that
#                  agreed with native in the diagnosis (PLAN_NCAND of them, default 2, after PLAN_BASE, default
#                  native,mjx-warp; PLAN_BACKENDS overrides the choice)
#   diag_mjx.md    the diagnosis for MJX's JAX code (default and 'highest' matmul precision), if time is left
# Stages share one deadline (DEADLINE_S, default 560 s), so one 600 s call keeps what it measured.
# warp-lang travels in two parts as for gpu_warp.sh (benchmarks/pack_warp.sh: one call a stash folder .stash1, .stash2, … stashes them, and the wheels, in
# $WSTASH, default /root/wst); MuJoCo wheels in .whl/. The code under test is $SRC (default this tree), put first on PYTHONPATH.
set -u
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
T0=$SECONDS; DEADLINE=${DEADLINE_S:-560}
left() { echo $(( DEADLINE - (SECONDS - T0) )); }
. "$(dirname "$0")/gpu_env.sh"   # installs the carried packages, writes gpu.txt
cat "$OUT/gpu.txt"

echo "== diag: up to $(( $(left) - ${PLAN_S:-250} )) s"
timeout $(( $(left) - ${PLAN_S:-250} )) $PY "$SRC/benchmarks/gpu_planning_diag.py" --scenes "${DIAG_SCENES:-ch5:7,ch4:3}" \
  --variants "${DIAG_VARIANTS:-native,warp,warp-graph-jax,warp-graph-none,warp-again,warp-c256,warp-k4096,warp-k1,warp-highest,warp-graph-staged}" \
  --onestep "${DIAG_ONESTEP:-512}" --onestep-backends "${DIAG_ONESTEP_BACKENDS:-warp}" --deadline $(( $(left) - ${PLAN_S:-250} - 25 )) --json "$OUT/diag.json" > "$OUT/diag.md" 2> /tmp/diag.log
echo "== diag: rc $? after $((SECONDS - T0)) s"; quiet "$OUT/diag.md"

# mjx-warp variants whose first batch on ch5:7 landed nearer native than plain mjx-warp did
CANDS=$($PY - "$OUT/diag.json" "${PLAN_NCAND:-2}" <<'EOF' 2>/dev/null
import json, sys
opt = {"warp-graph-jax": "graph=jax", "warp-graph-none": "graph=none", "warp-graph-staged": "graph=warp_staged",
       "warp-c256": "contacts=256", "warp-highest": "precision=highest"}
rows = [r for r in json.load(open(sys.argv[1])) if r["scene"] == "ch5:7"]
base = next((r["object_dmax"] for r in rows if r["variant"] == "warp"), float("inf"))
good = sorted((r["object_dmax"], opt[r["variant"]]) for r in rows if r["variant"] in opt and r["object_dmax"] < 0.5 * base)
print(",".join(f"mjx-warp@{o}" for _, o in good[:int(sys.argv[2])]) or "mjx-warp@graph=none")
EOF
)
PLAN_BACKENDS=${PLAN_BACKENDS:-${PLAN_BASE:-native,mjx-warp},${CANDS:-mjx-warp@graph=none}}
echo "== plan ($PLAN_BACKENDS): up to $(( $(left) - ${MJX_S:-0} )) s"
timeout $(( $(left) - ${MJX_S:-0} )) $PY "$SRC/benchmarks/backend_planning.py" --backends "$PLAN_BACKENDS" \
  --sets "${PLAN_SETS:-ch5:20,ch4:10}" --seeds "${PLAN_SEEDS:-7,0,1,2,3,4}" --solve-seed "${PLAN_SOLVE_SEED:-0}" --time-limit "${PLAN_LIMIT:-20}" \
  --deadline $(( $(left) - ${MJX_S:-0} - 30 )) --json "$OUT/plan.json" > "$OUT/plan.md" 2> /tmp/plan.log
echo "== plan: rc $? after $((SECONDS - T0)) s"; quiet "$OUT/plan.md"

if (( $(left) > 60 )); then
  echo "== diag mjx: up to $(left) s"
  timeout $(left) $PY "$SRC/benchmarks/gpu_planning_diag.py" --scenes "${MJX_SCENES:-ch4:3}" --variants native,mjx,mjx-highest \
    --deadline $(( $(left) - 40 )) > "$OUT/diag_mjx.md" 2> /tmp/diag_mjx.log
  echo "== diag mjx: rc $? after $((SECONDS - T0)) s"; quiet "$OUT/diag_mjx.md"
fi
for f in /tmp/diag.log /tmp/plan.log /tmp/diag_mjx.log; do [ -e $f ] && { echo "== $f"; quiet $f | tail -c 3000; }; done > "$OUT/stderr_tail.txt"
