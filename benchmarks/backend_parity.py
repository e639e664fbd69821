#!/usr/bin/env python3
"""How far the MJX implementations land from the native engine (numbers, not a test).

For a 10-object (ch4) and a 20-object (ch5) shelf, K push-into-clutter control
sequences (the throughput benchmark's) run on ``native`` (MuJoCo C, float64) and
on each MJX implementation asked for (float32); prints, per backend and knot
count, the median / 95th-percentile / max distance of every object's final
position from native's (m), the gripper's, and the share of rollouts flagged
unstable.

  python benchmarks/backend_parity.py [--backends mjx,mjx-warp] [--samples 64]
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--backends", default="mjx,mjx-warp")
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--objects", default="10,20")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from rtcjax.bench.rollout import PRESET_FOR, _controls, hardware
    from rtcjax.dynamics import make_batch_model, rollout
    from rtcjax.scene.random import random_scene

    hw = hardware()
    print(f"hardware: {hw['cpu']} ({hw['cores']} cores); JAX device {hw['jax_device']}; mujoco {hw['mujoco']}, jax {hw['jax']}\n")
    print("| objects | backend | samples | objects Δ median (m) | p95 (m) | max (m) | gripper Δ max (m) | unstable |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|")
    rng = np.random.default_rng(args.seed)
    for n in (int(s) for s in args.objects.split(",")):
        bm = make_batch_model(random_scene(PRESET_FOR.get(n, "ch5"), args.seed, n_objects=n))
        u = _controls(rng, args.samples, 8)[None]
        x0 = bm.initial_state()
        ref = rollout(bm, x0, u, backend="native")
        for be in args.backends.split(","):
            r = rollout(bm, x0, u, backend=be)
            d_obj = np.linalg.norm(r.objects[..., -1, :, :2] - ref.objects[..., -1, :, :2], axis=-1).ravel()
            d_rob = np.linalg.norm(r.robot[..., -1, :2] - ref.robot[..., -1, :2], axis=-1).max()
            print(f"| {n} | {be} | {args.samples} | {np.median(d_obj):.2e} | {np.percentile(d_obj, 95):.2e} | {d_obj.max():.2e} "
                  f"| {d_rob:.2e} | {r.unstable.mean():.2f} |", flush=True)


if __name__ == "__main__":
    main()
