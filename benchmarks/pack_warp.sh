#!/usr/bin/env bash
# Pack warp-lang for the device machine, whose carry limit (64 MiB a call, the tracked tree of ~22 MB
# included) is below its wheel's 149 MB: download the cp312 wheel, drop its examples, tests and CPU
# compiler (warp-clang.so; the GPU needs NVRTC only), xz the rest (~79 MB) and split it into
# .wp1/part00, .wp2/part01 and .wp3/part02 (27 MB each), all git-ignored. About 4 minutes on 2 cores.
# Each part leaves room beside the tree (~29 MB since results/ grew), so three calls stash the parts in /root/wst
# and the run carries only the MuJoCo wheels (.whl: mujoco, mujoco-core, mujoco-mjx, ompl, glfw,
# pyopengl, ~25 MB; .whl2: trimesh); benchmarks/gpu_env.sh installs from the stash. The wheels, for the
# device's Python 3.12 (--no-deps; mujoco 4 needs mujoco-core):
#   pip download --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
#     --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform any -d .whl \
#     mujoco==4.0.1 mujoco-core==4.0.1 mujoco-mjx==3.17.0 ompl==2.0.1 glfw pyopengl   (and trimesh into .whl2)
#
# Then, on the device, four calls back to back (the machine stays warm 30 s):
#   run(carry=[".wp1"], "mkdir -p /root/wst && cp .wp1/* /root/wst/")
#   run(carry=[".wp2"], "cp .wp2/* /root/wst/")
#   run(carry=[".wp3"], "cp .wp3/* /root/wst/")
#   run(carry=[".whl", ".whl2"], "STAGES=plan bash benchmarks/gpu_scale.sh", timeout_s=600)
# (gpu_warp.sh runs its stages under one 570 s deadline; caps TP_S, TPG_S, PARITY_S, PROF_S)
# (/root/wst lies outside the tree: each call replaces the tree, ignored folders too.)
# The compiled kernels can travel too: a call with SAVE_CACHE=1 returns cache.part0, 1, …; copy them into .wc/
# (git-ignored) and, on the next fresh machine, stash them beside the parts with run(carry=[".wc"], "cp .wc/* /root/wst/")
# before the run: gpu_env.sh restores Warp's kernel cache (SAVE_CACHE=all: the JAX cache too), and Warp's kernel
# build is skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
V=${WARP_VERSION:-1.18.0}
tmp=$(mktemp -d)
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_34_x86_64 --platform manylinux_2_17_x86_64 \
  -d "$tmp" "warp-lang==$V"
mkdir "$tmp/x" && (cd "$tmp/x" && unzip -q "$tmp"/warp_lang-*.whl && rm -rf warp/examples warp/tests warp/bin/warp-clang.so)
(cd "$tmp/x" && tar cf - . | xz -T0 -9 > "$tmp/warp.tar.xz")
mkdir -p .git/info   # a fresh checkout may lack it
for d in .wp1 .wp2 .wp3; do grep -qx "/$d/" .git/info/exclude || echo "/$d/" >> .git/info/exclude; rm -rf "$d"; mkdir "$d"; done
split -b 27000000 -d "$tmp/warp.tar.xz" "$tmp/part"
mv "$tmp/part00" .wp1/part00 && mv "$tmp/part01" .wp2/part01 && mv "$tmp/part02" .wp3/part02
[ ! -e "$tmp/part03" ] || { echo "pack_warp: tarball over 81 MB, needs another stash call" >&2; exit 1; }
ls -l .wp1 .wp2 .wp3
rm -rf "$tmp"
