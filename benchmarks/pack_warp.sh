#!/usr/bin/env bash
# Pack warp-lang and the MuJoCo wheels for the device machine, whose carry limit (64 MiB a call, the tracked tree
# included: ~40 MiB on disk by Session 44, and growing) is far below warp-lang's 149 MB wheel: download the cp312
# wheel, drop its examples, tests and CPU compiler (warp-clang.so; the GPU needs NVRTC only), xz the rest (~79 MB),
# split it into parts of PART_MB (default 12) MB, and put each part, and the MuJoCo wheels packed into folders of at
# most PART_MB, into its own stash folder .stash1, .stash2, … (git-ignored; .stash1/nparts holds the number of warp
# parts). About 4 minutes on 2 cores (WARP_TARBALL=file reuses a tarball made before). The wheels, for the device's
# Python 3.12 (--no-deps; mujoco 4 needs mujoco-core): mujoco 4.0.1, mujoco-core, mujoco-mjx 3.17.0, ompl 2.0.1, glfw,
# pyopengl and trimesh (which MJX imports).
#
# Then, on the device, one call a stash folder, back to back (the machine stays warm 30 s), and the run itself:
#   run(carry=[".stash1"], "mkdir -p /root/wst && cp .stash1/* /root/wst/")     … the same for .stash2, .stash3, …
#   run(carry=[], "STAGES=plan bash benchmarks/gpu_scale.sh", timeout_s=600)
# (benchmarks/gpu_env.sh installs the wheels and warp from /root/wst; /root/wst lies outside the tree, which each
# call replaces, ignored folders too. Session 44's 27 MB parts no longer fitted beside the tree.)
# The compiled kernels can travel too: a call with SAVE_CACHE=1 returns cache.part0, 1, …; copy them into .wc/
# (git-ignored) and, on the next fresh machine, stash them beside the parts with run(carry=[".wc"], "cp .wc/* /root/wst/")
# before the run: gpu_env.sh restores Warp's kernel cache (SAVE_CACHE=all: the JAX cache too), and Warp's kernel
# build is skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
V=${WARP_VERSION:-1.18.0}
MB=${PART_MB:-12}
tmp=$(mktemp -d)
if [ -n "${WARP_TARBALL:-}" ]; then
  cp "$WARP_TARBALL" "$tmp/warp.tar.xz"
else
  python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_34_x86_64 --platform manylinux_2_17_x86_64 \
    -d "$tmp" "warp-lang==$V"
  mkdir "$tmp/x" && (cd "$tmp/x" && unzip -q "$tmp"/warp_lang-*.whl && rm -rf warp/examples warp/tests warp/bin/warp-clang.so)
  (cd "$tmp/x" && tar cf - . | xz -T0 -9 > "$tmp/warp.tar.xz")
fi
mkdir -p "$tmp/whl"
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform any -d "$tmp/whl" \
  mujoco==4.0.1 mujoco-core==4.0.1 mujoco-mjx==3.17.0 ompl==2.0.1 glfw pyopengl trimesh
rm -rf .stash[0-9]*
split -b "${MB}000000" -d "$tmp/warp.tar.xz" "$tmp/part"
n=0
for f in "$tmp"/part*; do n=$((n + 1)); mkdir ".stash$n"; mv "$f" ".stash$n/"; done
echo "$n" > .stash1/nparts
# the wheels, largest first, each into the first folder after the parts with room for it
k=$n
for w in $(ls -S "$tmp"/whl/*.whl); do
  size=$(stat -c %s "$w"); placed=
  for ((j = n + 1; j <= k; j++)); do
    used=$(du -cb ".stash$j" | tail -1 | cut -f1)
    if (( used + size <= MB * 1000000 )); then mv "$w" ".stash$j/"; placed=1; break; fi
  done
  [ -n "$placed" ] || { k=$((k + 1)); mkdir ".stash$k"; mv "$w" ".stash$k/"; }
done
du -sb .stash[0-9]* | sort -V
echo "pack_warp: $k stash folders ($n warp parts); one call each: run(carry=[\".stashN\"], \"mkdir -p /root/wst && cp .stashN/* /root/wst/\")"
rm -rf "$tmp"
