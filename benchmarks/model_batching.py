#!/usr/bin/env python3
"""What a fleet's rollout call pays for its robots' own models, beside the same worlds of one shared model.

A warehouse step rolls out K samples of each of R robots in one call, every robot on its own scene's model (the
fields that differ between scenes are stacked per robot: `rtcjax.dynamics.mjx_backend.stack_models`), while
`rtc bench rollout` rolls out one robot's K = B samples on one model. Session 31 measured ~2.8 s a 1 000-robot
`ch4` warehouse step on mjx-warp against ~0.7 s that `rtc bench rollout`'s rate gives for its ~3 800 worlds; this
benchmark separates the suspects on the same worlds, in one run:

* ``shared``   R copies of one scene (every model field shared),
* ``own``      R different scenes of the preset (as a warehouse),
* ``own-poolN`` the same with Warp's contact pool grown to N contacts a world (twice and four times its start, as
  after overflows; mjx-warp only),

each on the backends named (default ``mjx-warp,native``; native is the peer, MuJoCo's engine on all host cores),
the same controls (the throughput benchmark's forward pushes, with noise), timed as the median of repeats after
a first call (its compile). Prints a markdown table with the hardware; ``--out`` writes JSON.

  python benchmarks/model_batching.py [--robots 1024] [--samples 4] [--preset ch4] [--backends mjx-warp,native]
      [--repeats 3] [--out mb.json]

Exit status: 0 done; 2 bad arguments.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np


def _batched_leaves(roll) -> tuple[int, int]:
    """(leaves stacked per robot, all leaves) of an MjxRollout's model."""
    import jax

    axes = jax.tree_util.tree_leaves(roll.mx_axes, is_leaf=lambda a: a is None)
    return sum(a is not None for a in axes), len(axes)


def measure(bm, backend: str, x0, u, repeats: int, pool: int | None = None) -> dict:
    """Median wall s of a call (after a first one) and the first call's s, on ``backend``."""
    if backend == "native":
        from rtcjax.dynamics.native import NativeRollout

        roll, extra = NativeRollout(bm), {}
    else:
        from rtcjax.dynamics.mjx_backend import MjxRollout

        roll = MjxRollout(bm, impl="warp" if backend == "mjx-warp" else "jax", warp_contacts=pool)
        b, total = _batched_leaves(roll)
        extra = dict(per_robot_leaves=b, leaves=total)
    t = time.perf_counter()
    out = roll(x0, u)
    first = time.perf_counter() - t
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = roll(x0, u)
        times.append(time.perf_counter() - t)
    if backend == "mjx-warp":
        extra["pool"] = roll.warp_contacts
    return dict(first_s=first, call_s=statistics.median(times), unstable=int(np.asarray(out.unstable).sum()), **extra)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", type=int, default=1024)
    p.add_argument("--samples", type=int, default=4)
    p.add_argument("--preset", default="ch4")
    p.add_argument("--knots", type=int, default=8)
    p.add_argument("--backends", default="mjx-warp,native")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    backends = [b for b in a.backends.split(",") if b]
    if a.robots < 1 or a.samples < 1 or a.knots < 2 or a.repeats < 1 or not set(backends) <= {"native", "mjx", "mjx-warp"}:
        print("model_batching: --robots, --samples ≥ 1, --knots ≥ 2, --repeats ≥ 1, backends of native, mjx, mjx-warp",
              file=sys.stderr)
        return 2
    from rtcjax.bench.rollout import _controls, hardware
    from rtcjax.dynamics import make_batch_model
    from rtcjax.dynamics.mjx_backend import WARP_CONTACTS
    from rtcjax.scene.random import random_scene

    R, K, n = a.robots, a.samples, a.knots
    scenes = [random_scene(a.preset, s) for s in range(R)]
    variants = {"shared": make_batch_model([scenes[0]] * R), "own": make_batch_model(scenes)}
    rng = np.random.default_rng(0)
    u = _controls(rng, R * K, n).reshape(R, K, n, 4)   # the throughput benchmark's pushes, one row a world
    hw = hardware()
    print(f"# {R} robots × {K} samples = {R * K} worlds, {n} knots; {hw}", flush=True)
    rows = []
    for backend in backends:
        for name, bm in variants.items():
            pools = [None, 2 * WARP_CONTACTS, 4 * WARP_CONTACTS] if (backend == "mjx-warp" and name == "own") else [None]
            for pool in pools:
                x0 = bm.initial_state()
                r = measure(bm, backend, x0, u, a.repeats, pool)
                steps = R * K * n * bm.steps_per_knot
                row = dict(backend=backend, variant=name + (f"-pool{pool}" if pool else ""), worlds=R * K,
                           steps_per_s=steps / r["call_s"], step_ms=r["call_s"] / (n * bm.steps_per_knot) * 1e3, **r)
                rows.append(row)
                print(json.dumps(row), flush=True)
    print("\n| backend | variant | worlds | per-robot model leaves | pool | first call s | call s | ms / engine step "
          "| steps/s | unstable |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        leaves = f"{r['per_robot_leaves']} of {r['leaves']}" if "leaves" in r else "—"
        print(f"| {r['backend']} | {r['variant']} | {r['worlds']} | {leaves} | {r.get('pool', '—')} | {r['first_s']:.1f} "
              f"| {r['call_s']:.3f} | {r['step_ms']:.2f} | {r['steps_per_s']:,.0f} | {r['unstable']} |")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(dict(hardware=hw, robots=R, samples=K, knots=n, preset=a.preset, rows=rows), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
