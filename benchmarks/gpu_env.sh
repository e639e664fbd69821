# Sourced by the GPU session scripts (gpu_fleet.sh, gpu_sharded.sh, gpu_planning.sh, gpu_kinodynamic.sh) on the
# device machine. Makes $OUT (default /tmp/out) and `stage NAME CAP CMD...` (runs CMD under the smaller of CAP and
# what is left of DEADLINE_S, default 570 s; messages on fd 3); installs the carried MuJoCo wheels (.whl/, the OMPL
# wheel with them when present) and the stashed warp-lang parts ($WSTASH, default /root/wst; benchmarks/pack_warp.sh)
# into /tmp/site unless SKIP_INSTALL is set (a dry run where the packages are importable already); puts SRC (the code
# under test, default this tree), /tmp/site and this tree on PYTHONPATH; sets PY (default python3); writes the cards,
# cores and warp's devices to $OUT/gpu.txt; defines `quiet` (drops Warp's module chatter).
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
T0=${T0:-$SECONDS}; DEADLINE=${DEADLINE:-${DEADLINE_S:-570}}; exec 3>&1
# seconds left before the deadline, or CAP when fewer than those are asked for
left() { local l=$(( DEADLINE - (SECONDS - T0) )); if [ -n "${1:-}" ] && (( l >= $1 )); then echo "$1"; else echo "$l"; fi; }
stage() { local name=$1 cap; cap=$(left "$2"); shift 2
  (( cap > 10 )) || { echo "== $name: skipped, no time left" >&3; return; }
  echo "== $name: up to $cap s" >&3; timeout "$cap" "$@"; echo "== $name: rc $? after $((SECONDS - T0)) s" >&3; }
WST=${WSTASH:-/root/wst}
SRC=${SRC:-$PWD}
if [ -z "${SKIP_INSTALL:-}" ]; then
  mkdir -p "$WST"; for d in .wp1 .wp2 .wp3 .stash[0-9]*; do [ -d "$d" ] && cp "$d"/* "$WST"/; done   # carried by this call
  # the warp parts: as many as $WST/nparts says (benchmarks/pack_warp.sh), or Session 43's three
  np=$(cat "$WST/nparts" 2>/dev/null || echo 3)
  for ((i = 0; i < np; i++)); do [ -f "$WST/part$(printf %02d $i)" ] || { echo "warp part $i of $np missing in $WST: run the stash calls first (benchmarks/pack_warp.sh)"; exit 2; }; done
  # the wheels: carried in .whl/ and .whl2/ (trimesh, which MJX imports) or stashed in $WST, one of each name
  wheels=$( (ls .whl/*.whl .whl2/*.whl 2>/dev/null; ls "$WST"/*.whl 2>/dev/null) | awk -F/ '!seen[$NF]++')
  [ -n "$wheels" ] || { echo "no MuJoCo wheels: carry .whl or stash them (benchmarks/pack_warp.sh)"; exit 2; }
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site $wheels || exit 1
  cat "$WST"/part[0-9]* | xz -d | tar x -C /tmp/site || exit 1
fi
# compiled kernels of an earlier machine: Warp's kernel cache (and rtcjax's JAX cache), brought back by SAVE_CACHE
# (benchmarks/gpu_scale.sh) as cache.part0, 1, … and stashed in $WST by one more call (`cp .wc/* /root/wst/`);
# a fresh machine then skips Warp's ~100-150 s kernel build (same warp-lang, same GPU architecture)
if ls "$WST"/cache.part* > /dev/null 2>&1 && [ ! -d /root/.cache/warp ]; then
  mkdir -p /root/.cache && cat "$WST"/cache.part* | xz -d | tar x -C /root/.cache && echo "kernel caches restored" >&3
fi
PY=${PY:-python3}
export PYTHONPATH=$SRC:/tmp/site:$PWD PYTHONUNBUFFERED=1
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; nproc; grep -m1 "model name" /proc/cpuinfo; } > "$OUT/gpu.txt"
$PY -c "import warp; warp.init(); print('warp', warp.__version__, warp.get_cuda_devices())" >> "$OUT/gpu.txt" 2>&1
cat "$OUT/gpu.txt"
quiet() { grep -v "^Module\|^Warp\|^   " "$@"; }
