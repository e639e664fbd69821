#!/usr/bin/env python3
"""The fleet's robot axis over D local devices (numbers, not a test): one planner iteration of R robots × k samples,
and optionally a warehouse, on 1 device (the baseline, always in the same run) and on each D of ``--devices``.

  python benchmarks/sharded_fleet.py --devices 1,2,4 --robots 64,256 --backend mjx-warp [--orders-per-robot 3]

Per (D, R): ``Core.iterate`` of every robot (all planning) on random ``--preset`` scenes (seeds 0 … R−1), after
one warm-up iteration that compiles the shape; the median wall time of ``--iterations`` timed iterations (JAX
results awaited), rollouts per wall second (R × k / that; parked robots of a padded fleet are not counted), and
the speed-up over D = 1 at the same R, and whether every robot's best cost after those iterations equals the
D = 1 run's ("=": bit for bit). ``--mesh-baseline`` adds D = 1 through the sharded program (`jax.shard_map` on a
1-device mesh: on one GPU, the check that the Warp FFI call runs under it, and its overhead). With ``--orders-per-robot M`` each (D, R) also runs a warehouse of R robots
and M·R orders (``--planner``, one simulated operator per 10 robots) after a warm-up warehouse of the same shape,
and reports orders per wall second. Prints a markdown table and the hardware; ``--json`` writes the rows.

On a CPU, try it with forced host devices (the flag must be set before JAX starts):
  XLA_FLAGS=--xla_force_host_platform_device_count=4 python benchmarks/sharded_fleet.py --devices 1,4 \\
      --robots 6 --backend mjx --samples 3 --knots 3 --iterations 2
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v.strip()]


def iteration_row(D: int, R: int, args, mesh: bool = False) -> dict:
    """Time ``Core.iterate`` of R robots on D devices (``mesh``: D = 1 through the sharded program too)."""
    import jax
    import numpy as np

    from rtcjax.dynamics import make_batch_model
    from rtcjax.dynamics.sharding import RobotMesh
    from rtcjax.optim import step as S
    from rtcjax.optim.planners import load
    from rtcjax.optim.trajopt import OptConfig
    from rtcjax.scene.layout import Layout
    from rtcjax.scene.random import random_scene

    scenes = [random_scene(args.preset, s) for s in range(R)]
    layout = Layout.covering(scenes) if args.preset == "ch4-boxes" else Layout.of(scenes[0])
    bm = make_batch_model(scenes, layout=layout)
    cfg = load("autonomous", {"opt": OptConfig(k=args.samples), "n_knots": args.knots})
    fleet = S.Fleet.make(bm, cfg, args.backend, devices=RobotMesh.make(D) if mesh else D)
    fs = S.init(fleet, bm.initial_state(), list(range(R)), 0)
    core, rb, on = fleet.core, fs.robots, np.ones(R, bool)
    horizon = np.full(R, cfg.n_knots)

    def once(opt, stall, keys):
        out = core.iterate(rb.x, opt, stall, keys, on, fs.task, horizon)
        jax.block_until_ready(out)
        return out

    t = time.perf_counter()
    opt, stall, _, keys = once(fs.opt, fs.stall, fs.keys)          # compile (or load from the cache)
    compile_s = time.perf_counter() - t
    times = []
    for _ in range(args.iterations):
        t = time.perf_counter()
        opt, stall, _, keys = once(opt, stall, keys)
        times.append(time.perf_counter() - t)
    it = statistics.median(times)
    pad = 0 if core.mesh is None else core.mesh.padded(R) - R
    return {"devices": D, "mesh": core.mesh is not None, "robots": R, "parked": pad, "samples": args.samples,
            "knots": cfg.n_knots, "iteration_s": it, "rollouts_per_s": R * args.samples / it, "compile_s": compile_s,
            "costs": np.asarray(opt.cost, float).tolist()}


def warehouse_row(D: int, R: int, args, root: Path) -> dict:
    """Orders per wall second of a warehouse of R robots on D devices (after a warm-up of the same shape)."""
    from rtcjax.fleet.warehouse import WarehouseConfig, run_warehouse

    kw = dict(robots=R, preset=args.preset, seed=0, planner=args.planner, operators=max(1, R // 10),
              backend=args.backend, devices=D)
    warm = root / f"warm-D{D}-R{R}"
    shutil.rmtree(warm, ignore_errors=True)
    run_warehouse(WarehouseConfig(orders=R, time_limit=1e-3, **kw), warm)     # compiles every call of this shape
    folder = root / f"D{D}-R{R}"
    shutil.rmtree(folder, ignore_errors=True)
    orders = args.orders_per_robot * R
    t = time.perf_counter()
    s = run_warehouse(WarehouseConfig(orders=orders, time_limit=args.time_limit, **kw), folder)
    wall = time.perf_counter() - t
    return {"orders": orders, "fulfilled": s["successes"], "warehouse_wall_s": wall, "orders_per_s": orders / wall,
            "warehouse_rollouts_per_s": s["rollouts_last_part"] / wall}


def same_costs(row: dict, base: dict) -> str:
    """Whether every robot's best cost after the same iterations equals the 1-device run's: "=" (bit for bit) or the
    largest difference."""
    import numpy as np

    d = np.max(np.abs(np.asarray(row["costs"]) - np.asarray(base["costs"])))
    return "=" if d == 0 else f"{d:.2g}"


def table(rows: list[dict]) -> str:
    base = {r["robots"]: r for r in rows if r["devices"] == 1 and not r["mesh"]}
    wh = any("orders" in r for r in rows)
    head = "| devices | robots | parked | samples × knots | iteration s | rollouts / s | vs 1 device | costs vs 1 device |"
    rule = "|---:|---:|---:|---:|---:|---:|---:|---|"
    if wh:
        head += " orders | fulfilled | orders / s | vs 1 device |"
        rule += "---:|---:|---:|---:|"
    lines = [head, rule]
    for r in rows:
        b = base.get(r["robots"])
        sp = f"{b['iteration_s'] / r['iteration_s']:.2f}×" if b else ""
        dev = f"{r['devices']}" + (" (mesh)" if r["mesh"] and r["devices"] == 1 else "")
        line = (f"| {dev} | {r['robots']} | {r['parked']} | {r['samples']} × {r['knots']} | {r['iteration_s']:.4f} | "
                f"{r['rollouts_per_s']:,.0f} | {sp} | {same_costs(r, b) if b else ''} |")
        if wh and "orders" in r:
            wsp = f"{r['orders_per_s'] / b['orders_per_s']:.2f}×" if b and "orders" in b else ""
            line += f" {r['orders']} | {r['fulfilled']} | {r['orders_per_s']:.3f} | {wsp} |"
        elif wh:
            line += "  |  |  |  |"
        lines.append(line)
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--devices", default="1,2,4", help="device counts, comma separated ('all' allowed); 1 always runs first")
    ap.add_argument("--robots", default="64,256", help="fleet sizes R, comma separated")
    ap.add_argument("--backend", default="mjx-warp", help="mjx or mjx-warp")
    ap.add_argument("--preset", default="ch4")
    ap.add_argument("--samples", type=int, default=15, help="k samples per robot")
    ap.add_argument("--knots", type=int, default=8, help="knots per trajectory")
    ap.add_argument("--iterations", type=int, default=5, help="timed iterations per (devices, robots)")
    ap.add_argument("--mesh-baseline", action="store_true",
                    help="also run 1 device through the sharded program (shard_map on a 1-device mesh)")
    ap.add_argument("--orders-per-robot", type=int, default=0, help="also run a warehouse of R robots and M·R orders")
    ap.add_argument("--planner", default="autonomous", help="the warehouse's planner")
    ap.add_argument("--time-limit", type=float, default=60.0, help="the warehouse's seconds per order")
    ap.add_argument("--json", type=Path, default=None, help="write the rows and the hardware here (after every row)")
    args = ap.parse_args()

    import jax

    from rtcjax.bench.rollout import hardware
    from rtcjax.dynamics.sharding import device_count

    if args.backend not in ("mjx", "mjx-warp"):
        ap.error("--backend: mjx or mjx-warp (native runs on one device)")
    counts = [device_count(d if d == "all" else int(d), args.backend) for d in args.devices.split(",")]
    counts = [1] + [d for d in dict.fromkeys(counts) if d != 1]
    hw = hardware()
    hw["local_devices"] = f"{jax.local_device_count()} × {getattr(jax.local_devices()[0], 'device_kind', '?')}"
    root = Path(tempfile.mkdtemp(prefix="rtc-shard-"))
    rows: list[dict] = []
    try:
        runs = [(1, False)] + ([(1, True)] if args.mesh_baseline else []) + [(D, True) for D in counts[1:]]
        for R in _ints(args.robots):
            for D, mesh in runs:
                row = iteration_row(D, R, args, mesh)
                if args.orders_per_robot > 0 and not (mesh and D == 1):   # a 1-device warehouse is the plain one
                    row.update(warehouse_row(D, R, args, root))
                rows.append(row)
                print(f"D={D}{' (mesh)' if mesh and D == 1 else ''} R={R:6d}: iteration {row['iteration_s']:.4f} s, {row['rollouts_per_s']:,.0f} rollouts/s"
                      + (f", {row['orders_per_s']:.3f} orders/s" if "orders_per_s" in row else "")
                      + f" (compile {row['compile_s']:.1f} s)", flush=True)
                if args.json is not None:
                    tmp = f"{args.json}.tmp"
                    Path(tmp).write_text(json.dumps({"hardware": hw, "backend": args.backend, "rows": rows}, indent=1))
                    os.replace(tmp, args.json)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f"\nhardware: {hw['cpu']} ({hw['cores']} cores); JAX devices {hw['local_devices']} ({hw['jax_device']}); "
          f"backend {args.backend}; mujoco {hw['mujoco']}, jax {hw['jax']}\n")
    print(table(rows))


if __name__ == "__main__":
    main()
