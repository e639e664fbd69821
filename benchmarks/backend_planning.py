#!/usr/bin/env python3
"""Planning success on every backend: the same scenes solved on native, mjx and mjx-warp (numbers, not a test).

Each scene (preset × object count × seed) is solved with
``rtcjax.optim.replan.solve(scene, PlannerConfig(time_limit=...), backend=b, seed=s)``
on each backend in turn (scene by scene, so a run cut short keeps comparable
rows); the world that executes the plans is always the native engine. Prints a
line per solve, then per backend and scene set: success rate, mean / median
iterations, execution failures, timeouts (and other failures), median planning
time, as a markdown table, with the hardware.

A backend may carry options after '@', ';'-separated: ``mjx-warp@graph=jax``
runs mjx-warp with Warp's step under the CUDA-graph mode ``jax``
(`rtcjax.dynamics.mjx_backend.WARP_GRAPH_MODE`; ``graph=default``: MJX's own
choice), ``contacts=256`` with contact pools of 256 a world
(``WARP_CONTACTS``), ``precision=highest`` under JAX's
``jax_default_matmul_precision``.

  python benchmarks/backend_planning.py [--backends native,mjx,mjx-warp] [--sets ch4:10,ch4:20,ch5:10,ch5:20]
      [--seeds 0-9] [--solve-seed scene] [--time-limit 60] [--costs ch4] [--deadline 1e9] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def parse_seeds(s: str) -> list[int]:
    out = []
    for part in s.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def available_backends() -> list[str]:
    """native always; mjx and mjx-warp where JAX sees a GPU or the packages import (MJX runs on a CPU too, slowly)."""
    out = ["native"]
    try:
        from mujoco import mjx  # noqa: F401

        out.append("mjx")
    except Exception:
        return out
    from rtcjax.dynamics.mjx_backend import warp_available

    if warp_available():
        out.append("mjx-warp")
    return out


def set_options(spec: str) -> str:
    """Apply ``backend@key=value,...`` options; return the plain backend name."""
    from rtcjax.dynamics import mjx_backend

    name, _, opts = spec.partition("@")
    import jax

    mjx_backend.WARP_GRAPH_MODE = None
    mjx_backend.WARP_CONTACTS = 48
    jax.config.update("jax_default_matmul_precision", None)
    for kv in filter(None, opts.split(";")):
        k, _, v = kv.partition("=")
        if k == "graph":
            mjx_backend.WARP_GRAPH_MODE = None if v == "default" else v
        elif k == "contacts":
            mjx_backend.WARP_CONTACTS = int(v)
        elif k == "precision":
            jax.config.update("jax_default_matmul_precision", v)
        else:
            raise SystemExit(f"unknown backend option {k!r} in {spec!r}")
    return name


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--backends", default="", help="comma-separated; default: every available backend")
    ap.add_argument("--sets", default="ch4:10,ch4:20,ch5:10,ch5:20", help="preset:objects,...")
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--solve-seed", default="scene", help="the optimiser's seed: 'scene' (the scene's seed) or a number "
                    "(0 is `rtc solve`'s default)")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--costs", default="ch4", help="cost preset (ch4 as `rtc solve`, or ch5; 'scene': the scene's preset)")
    ap.add_argument("--deadline", type=float, default=1e9, help="seconds: no new solve starts after this")
    ap.add_argument("--json", default=None, help="write every solve's result here (rewritten after each)")
    args = ap.parse_args()

    from rtcjax.bench.rollout import hardware
    from rtcjax.optim.costs import CostConfig
    from rtcjax.fleet.solve import PlannerConfig, solve
    from rtcjax.scene.random import random_scene
    from rtcjax.scene.spec import SceneError

    t_start = time.perf_counter()
    hw = hardware()
    hw_line = (f"hardware: {hw['cpu']} ({hw['cores']} cores); JAX device {hw['jax_device']}; mujoco {hw['mujoco']}, "
               f"jax {hw['jax']}, python {hw['python']}")
    print(hw_line, flush=True)
    backends = [b for b in args.backends.split(",") if b] or available_backends()
    seeds = parse_seeds(args.seeds)
    sets = [(p, int(n)) for p, n in (s.split(":") for s in args.sets.split(",") if s)]
    results = []
    stopped = False
    for preset, n in sets:
        costs = preset if args.costs == "scene" else args.costs
        cfg = PlannerConfig(time_limit=args.time_limit, cost=CostConfig.preset("ch5" if costs == "ch5" else "ch4"))
        for seed in seeds:
            try:
                scene = random_scene(preset, seed, n_objects=n)
            except SceneError as e:
                print(f"{preset}:{n} seed {seed}: no scene ({e})", flush=True)
                continue
            for spec in backends:
                if time.perf_counter() - t_start > args.deadline:
                    stopped = True
                    break
                be = set_options(spec)
                t0 = time.perf_counter()
                try:
                    r = solve(scene, cfg, backend=be, seed=seed if args.solve_seed == "scene" else int(args.solve_seed))
                    row = dict(success=bool(r.success), failure=r.failure, iterations=int(r.iterations),
                               planning_time_s=float(r.planning_time_s), restarts=int(r.restarts))
                except Exception as e:  # a crash is a result too
                    row = dict(success=False, failure=f"error: {type(e).__name__}: {str(e)[:200]}", iterations=0,
                               planning_time_s=float("nan"), restarts=0)
                row.update(set=f"{preset}:{n}", seed=seed, backend=spec, wall_s=time.perf_counter() - t0)
                results.append(row)
                print(f"{preset}:{n} seed {seed} {spec}: {'ok' if row['success'] else 'FAILED ' + str(row['failure'])}, "
                      f"{row['iterations']} iterations, {row['restarts']} restarts, planning {row['planning_time_s']:.2f} s "
                      f"(wall {row['wall_s']:.1f} s)", flush=True)
                if args.json:
                    with open(args.json, "w") as f:
                        json.dump(dict(hardware=hw, time_limit=args.time_limit, costs=args.costs, results=results), f, indent=1)
            if stopped:
                break
        if stopped:
            break
    if stopped:
        print(f"(deadline {args.deadline:.0f} s reached: later solves not run)", flush=True)

    print(f"\ntime limit {args.time_limit:.0f} s a solve; cost preset {args.costs}; scene seeds {args.seeds}; "
          f"optimiser seed {args.solve_seed}\n")
    print("| scenes | backend | solved | success | mean iterations | median iterations | execution failures | timeouts "
          "| other failures | median planning s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    groups = [(s, b) for s in [f"{p}:{n}" for p, n in sets] for b in backends] + [("all", b) for b in backends]
    for s, b in groups:
        rows = [r for r in results if r["backend"] == b and (s == "all" or r["set"] == s)]
        if not rows:
            continue
        ok = sum(r["success"] for r in rows)
        it = np.array([r["iterations"] for r in rows], float)
        pt = np.array([r["planning_time_s"] for r in rows], float)
        ex = sum(r["failure"] == "execution" for r in rows)
        to = sum(r["failure"] == "timeout" for r in rows)
        other = len(rows) - ok - ex - to
        print(f"| {s} | {b} | {ok}/{len(rows)} | {100.0 * ok / len(rows):.0f} % | {it.mean():.1f} | {np.median(it):.0f} | {ex} | {to} "
              f"| {other} | {np.nanmedian(pt):.2f} |")
    print(f"\n{hw_line}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
