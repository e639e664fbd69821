#!/usr/bin/env python3
"""Warehouse scaling (numbers, not a test): fleets of R robots fulfilling 10·R orders, one simulated operator
per 10 robots (one for R < 10), beside the same orders fulfilled by one robot (the one-at-a-time baseline), on
one or more backends, all in the same run.

  python benchmarks/warehouse_scaling.py [--robots 6,60] [--backends native[,mjx-warp]] [--baseline-orders 20]
                                         [--part-s S] [--out DIR]

Prints a markdown table: wall time, the wall time to the first finished order (warm-up: compiles, Warp's kernel
build), the wall second the queue ran dry (what follows is the last orders' tail, up to one order's time limit),
orders per wall second over the whole run and after the warm-up, the latter against the first backend's
fleet of the same size (the peer: `native` is the MuJoCo engine on all host cores), the share of the wall inside the
batched rollout calls, rollouts per wall second, peak memory (RSS of this process so far), fulfilled orders; and
the hardware. ``--part-s`` stops each fleet after S wall seconds (a resumable part, as `rtc warehouse --part-s`):
its rates are then of the part. The baseline fulfils the first ``--baseline-orders`` orders with one robot.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import tempfile
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", default="6,60")
    ap.add_argument("--backends", "--backend", default="native", help="comma-separated; the first is the peer")
    ap.add_argument("--preset", default="ch4")
    ap.add_argument("--planner", default="or-hitl-adaptive")
    ap.add_argument("--baseline-orders", type=int, default=20)
    ap.add_argument("--part-s", type=float, default=None, help="stop each fleet after this many wall seconds")
    ap.add_argument("--out", type=Path, default=None, help="keep the run folders here (default: a temporary folder)")
    args = ap.parse_args()

    from rtcjax.bench.rollout import hardware
    from rtcjax.fleet.warehouse import WarehouseConfig, WarehouseStopped, run_warehouse

    hw = hardware()
    root = args.out or Path(tempfile.mkdtemp(prefix="rtc-wh-"))
    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    rows = []

    def one(backend, R, orders, tag, part_s):
        folder = root / f"{backend}-{tag}-R{R}-N{orders}"
        shutil.rmtree(folder, ignore_errors=True)
        cfg = WarehouseConfig(robots=R, orders=orders, preset=args.preset, seed=0, planner=args.planner,
                              operators=max(1, R // 10), backend=backend)
        try:
            s = run_warehouse(cfg, folder, part_s=part_s)
        except WarehouseStopped as e:   # an error part-way: what finished is summarised; the table says so
            s = e.summary
        wall, n = s["wall_s_last_part"], s["orders_last_part"]
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        row = dict(backend=backend, tag=tag + ("" if s["complete"] else " (part)"), R=R, orders=n, h=cfg.operators,
                   wall=wall, warm=s.get("first_order_wall_s_last_part"), spent=s.get("queue_spent_wall_s_last_part"),
                   rate=n / wall,
                   after=s.get("orders_per_wall_s_after_first_last_part"), calls=s["call_s_last_part"] / wall,
                   ro=s["rollouts_last_part"] / wall, rss=rss, ok=s["successes"], stopped=s.get("stopped_by"))
        rows.append(row)
        print(f"{backend:9s} {tag:14s} R={R:5d} orders={n:6d}: {wall:8.1f} s wall, {n / wall:7.2f} orders/s"
              + (f", stopped by {row['stopped']}" if row["stopped"] else ""), flush=True)

    for b in backends:
        one(b, 1, args.baseline_orders, "one-at-a-time", None)
        for R in (int(v) for v in args.robots.split(",")):
            one(b, R, 10 * R, "fleet", args.part_s)
    print(f"\nhardware: {hw['cpu']} ({hw['cores']} cores); JAX device {hw['jax_device']}; backends {', '.join(backends)}\n")
    print("| backend | mode | robots | orders | operators | wall s | warm-up s | queue dry at s | orders / wall s | "
          f"after warm-up | vs {backends[0]} | in calls | rollouts / wall s | peak RSS MiB | fulfilled |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    peer = {r["R"]: r for r in rows if r["backend"] == backends[0]}
    f = lambda v, d=2: "—" if v is None else f"{v:.{d}f}"  # noqa: E731
    for r in rows:
        p = peer.get(r["R"])
        vs = (f"{r['after'] / p['after']:.2f}×" if p and r["after"] and p["after"] else "—")
        print(f"| {r['backend']} | {r['tag']} | {r['R']} | {r['orders']} | {r['h']} | {r['wall']:.1f} | {f(r['warm'], 1)} | "
              f"{f(r['spent'], 1)} | "
              f"{r['rate']:.2f} | {f(r['after'])} | {vs} | {100 * r['calls']:.0f} % | {r['ro']:,.0f} | {r['rss']:.0f} | "
              f"{r['ok']}/{r['orders']} |")


if __name__ == "__main__":
    main()
