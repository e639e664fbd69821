#!/usr/bin/env python3
"""Where do native and mjx-warp part on a tail scene? (issue 10 §3; numbers, not a test)

Given a scene and two `rtc solve --out` results of it (``--native`` and ``--warp``), prints:

1. native's executed knots replayed on both engines from the scene's start: the largest object and
   gripper difference (m) at each knot, and each engine's peak contact force (N);
2. mjx-warp's executed knots replayed on native (the World's engine), the robot then held still: the
   World's state where mjx-warp's planner went on from; and from there ``--samples`` noisy samples of
   the straight-line reach (the planner's draw, `rtcjax.optim.trajopt.ask`) rolled out on both
   engines: how many exceed the scene preset's force threshold on each, and the samples whose peak
   forces differ most (a jam on one engine only is a knife edge).

  python benchmarks/tail_replay.py s891.json --native nat/s891.json --warp warp/s891.json [--samples 64]

Session 42 (2-core CPU): `ch4` seed 891, native solved in 2 iterations, mjx-warp failed after 60.
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def main() -> None:
    from rtcjax.dynamics import make_batch_model, rollout
    from rtcjax.dynamics.mjx_backend import MjxRollout
    from rtcjax.optim import initial
    from rtcjax.optim.costs import CostConfig
    from rtcjax.optim.trajopt import OptConfig, OptState, ask, robot_keys
    from rtcjax.scene.controls import N_KNOTS
    from rtcjax.scene.spec import load

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--native", required=True, help="rtc solve --out result of the scene on native")
    ap.add_argument("--warp", required=True, help="... and on mjx-warp")
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--costs", default="ch4", help="the cost preset the scenes were solved with (rtc solve --costs)")
    args = ap.parse_args()
    scene = load(args.scene)
    bm = make_batch_model([scene])
    mask, n = bm.mask[0], N_KNOTS
    warp = MjxRollout(bm, impl="warp")
    thr = CostConfig.preset(args.costs).force_threshold

    def knots(path):
        u = np.asarray(json.load(open(path))["controls"], float)[:n]
        c = np.zeros((1, 1, n, 4))
        c[0, 0, :len(u)] = u
        c[0, 0, len(u):, 3] = u[-1, 3]   # the gripper command held, the base still
        return c, len(u)

    c, k = knots(args.native)
    a, b = rollout(bm, bm.initial_state(), c, backend="native"), warp(bm.initial_state(), c)
    d_obj = np.linalg.norm(np.asarray(a.objects)[0, 0, ..., :2] - np.asarray(b.objects)[0, 0, ..., :2], axis=-1)[:, mask]
    d_rob = np.linalg.norm(np.asarray(a.robot)[0, 0, :, :2] - np.asarray(b.robot)[0, 0, :, :2], axis=-1)
    print(f"1. native's {k} executed knots on both engines")
    print("| knot | objects Δ max (m) | gripper Δ (m) | peak force native (N) | peak force mjx-warp (N) |")
    print("|---:|---:|---:|---:|---:|")
    fa, fb = np.asarray(a.contact_force)[0, 0][:, mask], np.asarray(b.contact_force)[0, 0][:, mask]
    for i in range(n):
        print(f"| {i + 1} | {d_obj[i + 1].max():.2e} | {d_rob[i + 1]:.2e} | {fa[i].max():.1f} | {fb[i].max():.1f} |")

    c, k = knots(args.warp)
    x = np.asarray(rollout(bm, bm.initial_state(), c, backend="native").final_state)[:, 0]
    goal = int(bm.goal_slot[0])
    u0 = initial.reach(bm.robot_pose(x[0]), bm.object_poses(x[0])[goal, :2], n, bm.knot_dt)
    cand, _ = ask(robot_keys(args.seed, [0]), OptState(np.asarray(u0[None], np.float32), *([None] * 6)),
                  OptConfig(k=args.samples), np.ones(1, bool))
    cand = np.asarray(cand, np.float64)
    a, b = rollout(bm, x, cand, backend="native"), warp(x, cand)
    pa = np.asarray(a.contact_force)[0][..., mask].max(axis=(1, 2))
    pb = np.asarray(b.contact_force)[0][..., mask].max(axis=(1, 2))
    d = np.linalg.norm(np.asarray(a.objects)[0][..., :2] - np.asarray(b.objects)[0][..., :2], axis=-1)[..., mask].max(axis=(1, 2))
    print(f"\n2. from the World's state after mjx-warp's {k} executed knots: {args.samples} samples of the reach")
    print(f"peak force > {thr:g} N: native {(pa > thr).sum()}, mjx-warp {(pb > thr).sum()}; object Δ per sample: "
          f"median {np.median(d):.4f} m, max {d.max():.4f} m")
    flip = np.nonzero((pa > thr) != (pb > thr))[0]
    print(f"samples over the threshold on one engine only: {len(flip)}: "
          + ", ".join(f"#{i} native {pa[i]:.1f} N / mjx-warp {pb[i]:.1f} N" for i in flip[:8]))
    from rtcjax.dynamics.mjx_backend import device_summary
    print(f"\nhardware: {device_summary()}")


if __name__ == "__main__":
    main()
