#!/usr/bin/env bash
# GPU session for MJX's Warp implementation, in one call (results under $OUT):
#   tp_warp.json / tp_warp.log     rollout throughput: mjx-warp beside raw mujoco.batch on all host cores (JSON rewritten after every row)
#   tp_warp_graph.json / .log      mjx-warp again with XLA's CUDA-graph option (xla_gpu_graph_min_graph_size=1)
#   parity_warp.md                 final object positions of mjx-warp against native (benchmarks/backend_parity.py)
#   prof_warp.md                   bare step loop: MJX's JAX code vs Warp, with and without the graph option
#   demo/, demo.log                `rtc demo` (backend auto, so mjx-warp): rollouts, solve, render
# Stages run in that order; each gets at most its cap (TP_S, TPG_S, PARITY_S, PROF_S, DEMO_S seconds; 0 skips) and
# none runs past DEADLINE_S (default 570 s) after the start, so one 600 s call keeps what it measured.
# warp-lang's wheel (149 MB) is over the device's 64 MiB carry, so it travels
# before this call as an xz tarball in parts (warp-clang.so, its CPU compiler, left out), stashed in $WSTASH
# (default /root/wst, outside the tree, which each call replaces) by an earlier call; MuJoCo wheels in .whl/.
# benchmarks/pack_warp.sh makes the parts and names the two calls.
set -u
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
T0=$SECONDS; DEADLINE=${DEADLINE_S:-570}; exec 3>&1  # stage messages on fd 3: the call's output, not the result files
left() { local l=$(( DEADLINE - (SECONDS - T0) )); (( l < $1 )) && echo "$l" || echo "$1"; }
stage() {  # stage NAME CAP CMD...: run CMD under the smaller of CAP and the time left
  local name=$1 cap; cap=$(left "$2"); shift 2
  (( cap > 10 )) || { echo "== $name: skipped, no time left" >&3; return; }
  echo "== $name: up to $cap s" >&3; timeout "$cap" "$@"; echo "== $name: rc $? after $((SECONDS - T0)) s" >&3
}
ls "${WSTASH:-/root/wst}"/part00 > /dev/null || { echo "warp parts missing: run the stash calls first (benchmarks/pack_warp.sh)"; exit 2; }
# the wheels carried in .whl/ or stashed beside the parts (benchmarks/pack_warp.sh), one of each name
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site \
  $( (ls .whl/*.whl 2>/dev/null; ls "${WSTASH:-/root/wst}"/*.whl 2>/dev/null) | awk -F/ '!seen[$NF]++') || exit 1
cat "${WSTASH:-/root/wst}"/part[0-9]* | sha256sum > "$OUT/gpu.txt"
cat "${WSTASH:-/root/wst}"/part[0-9]* | xz -d | tar x -C /tmp/site || exit 1
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; nproc; } >> "$OUT/gpu.txt"
python3 -c "import warp; warp.init(); print('warp', warp.__version__, warp.get_cuda_devices())" >> "$OUT/gpu.txt" 2>&1
cat "$OUT/gpu.txt"
quiet() { grep -v "^Module\|^Warp\|^   " "$1" | tail -"${2:-20}"; }
stage throughput "${TP_S:-280}" python3 -m rtcjax.cli bench rollout --objects "${TP_OBJECTS:-10,20}" \
  --batches "${TP_BATCHES:-4096,16384,32768}" --engines "${TP_ENGINES:-mjx-warp,raw-batch}" --repeats 2 --max-seconds 60 --out "$OUT/tp_warp.json" \
  > "$OUT/tp_warp.log" 2>&1
quiet "$OUT/tp_warp.log"
XLA_FLAGS="${XLA_FLAGS:-} --xla_gpu_graph_min_graph_size=1" stage throughput-graph "${TPG_S:-100}" \
  python3 -m rtcjax.cli bench rollout --objects 10 --batches "${TPG_BATCHES:-4096,16384}" --engines mjx-warp \
  --repeats 2 --max-seconds 60 --out "$OUT/tp_warp_graph.json" > "$OUT/tp_warp_graph.log" 2>&1
quiet "$OUT/tp_warp_graph.log"
stage parity "${PARITY_S:-70}" python3 benchmarks/backend_parity.py --backends mjx-warp --samples 256 \
  > "$OUT/parity_warp.md" 2> "$OUT/parity_warp.log"
cat "$OUT/parity_warp.md"
stage profile "${PROF_S:-150}" python3 benchmarks/mjx_step_profile.py --batch 4096 --steps 50 --objects "${PROF_OBJECTS:-10,20}" \
  --variants "${PROF:-default,warp,warp+xlagraph}" --repeats 3 > "$OUT/prof_warp.md" 2> "$OUT/prof_warp.log"
cat "$OUT/prof_warp.md"
# the README's main job on this machine: auto picks mjx-warp here; solve and render
stage demo "${DEMO_S:-120}" python3 -m rtcjax.cli demo --samples "${DEMO_SAMPLES:-1024}" -o "$OUT/demo" > "$OUT/demo.log" 2>&1
quiet "$OUT/demo.log" 12
