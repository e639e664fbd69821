"""Executing one knot in many worlds: `WorldBatch` beside `World.step` one after another and on a thread pool.

A fleet executes the knots its robots chose in their `World`s after every planning step. Until session 27 the fleet
stepped each world with `World.step` on a pool of threads (`min(32, cores)`); now one `WorldBatch.step` call
executes them all. This prints, for n worlds of random `ch4` scenes with the thesis's execution noise, the wall
milliseconds per knot per world of each way, and checks that all three give the same reports.

    python benchmarks/world_execution.py [--worlds 16,128,512] [--knots 4] [--noise 0.02] [--json out.json]
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import time

import numpy as np

from rtcjax.bench.rollout import hardware
from rtcjax.dynamics import make_batch_model
from rtcjax.dynamics.world import World
from rtcjax.dynamics.worlds import WorldBatch
from rtcjax.scene.random import random_scene


def _controls(knots: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    u = rng.uniform(-0.05, 0.05, (knots, n, 4))
    u[..., 0] = np.abs(u[..., 0]) + 0.06   # forward into the clutter: contacts, moving objects, noise draws
    u[..., 3] = 0.0
    return u


def run(n: int, knots: int, noise: float) -> dict:
    bm = make_batch_model([random_scene("ch4", s) for s in range(n)])
    u = _controls(knots, n)

    def worlds():
        return [World(bm, robot=r, noise_std=noise, seed=[0, r]) for r in range(n)]

    pool = concurrent.futures.ThreadPoolExecutor(min(32, os.cpu_count() or 1))
    wb = WorldBatch()
    ways = {
        "World.step, one after another": lambda ws, k: [w.step(u[k, i]) for i, w in enumerate(ws)],
        "World.step on threads (the fleet before)": lambda ws, k: list(pool.map(lambda i: ws[i].step(u[k, i]), range(n))),
        "WorldBatch.step (the fleet now)": lambda ws, k: wb.step(ws, u[k]),
    }
    out, ref = {}, None
    for name, fn in ways.items():
        ws = worlds()
        t = time.perf_counter()
        reps = [fn(ws, k) for k in range(knots)]
        dt = time.perf_counter() - t
        xs = np.array([[r.x for r in rk] for rk in reps])
        if ref is None:
            ref = xs
        out[name] = {"ms_per_knot_per_world": 1e3 * dt / (knots * n), "same_reports": bool(np.array_equal(xs, ref))}
    pool.shutdown()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="16,128,512")
    ap.add_argument("--knots", type=int, default=4)
    ap.add_argument("--noise", type=float, default=0.02, help="the thesis's velocity-noise std (m/s per 0.0015 s step)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    hw = hardware()
    rows = []
    print(f"hardware: {hw['cpu']} ({hw['cores']} cores); mujoco {hw['mujoco']}; ch4 scenes, noise {a.noise}, "
          f"{a.knots} knots\n")
    print("| worlds | way | ms / knot / world | × one after another | same reports |")
    print("|---:|---|---:|---:|---|")
    for n in (int(s) for s in a.worlds.split(",")):
        res = run(n, a.knots, a.noise)
        base = res["World.step, one after another"]["ms_per_knot_per_world"]
        for name, r in res.items():
            rows.append({"worlds": n, "way": name, **r})
            print(f"| {n} | {name} | {r['ms_per_knot_per_world']:.2f} | {base / r['ms_per_knot_per_world']:.2f}× | "
                  f"{'yes' if r['same_reports'] else 'NO'} |", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"hardware": hw, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
