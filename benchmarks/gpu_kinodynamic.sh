#!/usr/bin/env bash
# GPU session for issue 13, section 3: batched RRT / KPIECE on mjx-warp (B = 4096) against OMPL 2.0's
# RRT / KPIECE1 on ALL the host's cores (one OMPL process per core), in one run of
# benchmarks/kinodynamic_peer.py. Results under $OUT:
#   gpu.txt   the card, cores, warp's devices
#   kp.md     the table (success, median time to first solution, propagations/s, tree size) + hardware
#   kp.json   every run
#   kp.log    the per-run lines and stderr
# Targets (issue 13): mjx-warp ≥ 50× OMPL's aggregate propagations/s on all cores, ≥ 10× faster median time
# to solution.
#
# Needs, as gpu_planning.sh: warp-lang in two parts ($WSTASH, benchmarks/pack_warp.sh), the MuJoCo wheels in
# .whl/ — and the OMPL wheel for the device's Python 3.12 there too:
#   pip download --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
#     --platform manylinux_2_17_x86_64 -d .whl 'ompl==2.0.1'          (4.6 MB)
# The code under test is $SRC (default this tree), first on
# PYTHONPATH. Knobs: KP_SCENES (0-4), KP_SEEDS (0-1: 20 OMPL runs fill 16 cores), KP_LIMIT (15 s a run), KP_BATCH (4096), KP_WORKERS (all
# cores), KP_BACKEND (mjx-warp); one deadline DEADLINE_S (560 s) so a 600 s call keeps what it measured.
set -u
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
T0=$SECONDS; DEADLINE=${DEADLINE_S:-560}
[ -n "${SKIP_INSTALL:-}" ] || ls .whl/ompl-*.whl "${WSTASH:-/root/wst}"/ompl-*.whl 2> /dev/null | grep -q . \
  || { echo "the OMPL wheel is neither in .whl/ nor stashed (see the header)"; exit 2; }
. "$(dirname "$0")/gpu_env.sh"   # installs the carried packages (the OMPL wheel with them), writes gpu.txt
$PY -c "import ompl; from ompl import control; print('ompl', ompl.__file__)" >> "$OUT/gpu.txt" 2>&1
cat "$OUT/gpu.txt"

LEFT=$(( DEADLINE - (SECONDS - T0) ))
echo "== kinodynamic_peer: up to $LEFT s"
timeout "$LEFT" $PY "$SRC/benchmarks/kinodynamic_peer.py" --preset ch3 --scenes "${KP_SCENES:-0-4}" --seeds "${KP_SEEDS:-0-1}" \
  --time-limit "${KP_LIMIT:-15}" --backend "${KP_BACKEND:-mjx-warp}" --batch "${KP_BATCH:-4096}" --m 1 \
  --capacity "${KP_CAPACITY:-262144}" --workers "${KP_WORKERS:-$(nproc)}" --deadline $(( LEFT - 20 )) \
  --json "$OUT/kp.json" --md "$OUT/kp.md" > "$OUT/kp.log" 2>&1
echo "== kinodynamic_peer: rc $? after $((SECONDS - T0)) s"
quiet "$OUT/kp.log" | grep -v "leaked\|nanobind\|^ - " | tail -40
