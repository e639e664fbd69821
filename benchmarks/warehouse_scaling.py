#!/usr/bin/env python3
"""Warehouse scaling (numbers, not a test): fleets of R robots fulfilling 10·R orders, one simulated operator
per 10 robots (one for R < 10), beside the same orders fulfilled by one robot (the one-at-a-time baseline) in the
same run.

  python benchmarks/warehouse_scaling.py [--robots 6,60] [--backend native] [--baseline-orders 20] [--out DIR]

Prints a markdown table: wall time, orders per wall second, rollouts per wall second, peak memory (RSS of this
process), fulfilled orders; and the hardware. The baseline fulfils the first ``--baseline-orders`` orders with
one robot (its rate, orders per wall second, is what compares).
"""

from __future__ import annotations

import argparse
import resource
import shutil
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", default="6,60")
    ap.add_argument("--backend", default="native")
    ap.add_argument("--preset", default="ch4")
    ap.add_argument("--planner", default="or-hitl-adaptive")
    ap.add_argument("--baseline-orders", type=int, default=20)
    ap.add_argument("--out", type=Path, default=None, help="keep the run folders here (default: a temporary folder)")
    args = ap.parse_args()

    from rtcjax.bench.rollout import hardware
    from rtcjax.fleet.warehouse import WarehouseConfig, run_warehouse

    hw = hardware()
    root = args.out or Path(tempfile.mkdtemp(prefix="rtc-wh-"))
    rows = []

    def one(R, orders, tag):
        folder = root / f"{tag}-R{R}-N{orders}"
        shutil.rmtree(folder, ignore_errors=True)
        cfg = WarehouseConfig(robots=R, orders=orders, preset=args.preset, seed=0, planner=args.planner,
                              operators=max(1, R // 10), backend=args.backend)
        t = time.perf_counter()
        s = run_warehouse(cfg, folder)
        wall = time.perf_counter() - t
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        rows.append((tag, R, orders, cfg.operators, wall, orders / wall, s["rollouts_last_part"] / wall, rss, s["successes"]))
        print(f"{tag:14s} R={R:5d} orders={orders:6d}: {wall:8.1f} s wall, {orders / wall:7.2f} orders/s", flush=True)

    one(1, args.baseline_orders, "one-at-a-time")
    for R in (int(v) for v in args.robots.split(",")):
        one(R, 10 * R, "fleet")
    print(f"\nhardware: {hw['cpu']} ({hw['cores']} cores); JAX device {hw['jax_device']}; backend {args.backend}\n")
    print("| mode | robots | orders | operators | wall s | orders / wall s | rollouts / wall s | peak RSS MiB | fulfilled |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    base = rows[0][5]
    for tag, R, n, h, wall, rate, ro, rss, ok in rows:
        print(f"| {tag} | {R} | {n} | {h} | {wall:.1f} | {rate:.2f} ({rate / base:.1f}×) | {ro:,.0f} | {rss:.0f} | {ok}/{n} |")


if __name__ == "__main__":
    main()
