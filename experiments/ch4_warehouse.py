#!/usr/bin/env python3
"""Thesis Table 4.4: a warehouse of 6 robots, 50 orders, one operator; Adaptive vs Autonomous (and Fixed 5, Adaptive Heuristic).

Each (planner, world noise) cell is one `rtc warehouse` run (rtcjax.fleet.warehouse) into
``results/warehouse/<preset>-<planner>-<noise>/`` (resumable: a killed sweep continues where it
stopped), and the table beside the thesis's goes to ``results/<name>.md``. **The operator is
simulated** (rtcjax.human.simulated), never a person. The same grid as a sweep (here, in a process
pool or on Ray): ``rtc sweep experiments/sweeps/ch4_warehouse.toml --out DIR`` and ``rtc sweep report DIR``.

  python experiments/ch4_warehouse.py [--robots 6] [--orders 50] [--presets ch4] [--noises 0,0.02]
      [--planners or-hitl-adaptive,autonomous,or-hitl-fixed:5,adaptive-heuristic] [--backend native] [--name ch4_warehouse]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rtcjax.fleet.warehouse import WarehouseConfig, run_warehouse
from rtcjax.sweep.results import hardware_line

THESIS = {  # Table 4.4 (one person, no noise)
    "or-hitl-adaptive": "37/50, optimisation 94.7 ± 15.1 s, human 5.5 ± 1.0 s",
    "autonomous": "16/50, optimisation 149.7 ± 15.9 s",
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, default=6)
    ap.add_argument("--orders", type=int, default=50)
    ap.add_argument("--presets", default="ch4")
    ap.add_argument("--noises", default="0,0.02")
    ap.add_argument("--planners", default="or-hitl-adaptive,autonomous,or-hitl-fixed:5,adaptive-heuristic")
    ap.add_argument("--time-limit", type=float, default=180.0)
    ap.add_argument("--backend", default="native")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--name", default="ch4_warehouse")
    args = ap.parse_args()

    rows = []
    for preset in args.presets.split(","):
        for spec in args.planners.split(","):
            name, _, z = spec.partition(":")
            for noise in (float(v) for v in args.noises.split(",")):
                cfg = WarehouseConfig(robots=args.robots, orders=args.orders, preset=preset, seed=args.seed, planner=name,
                                      help_after=float(z) if z else 20.0, time_limit=args.time_limit, world_noise=noise,
                                      backend=args.backend)
                folder = args.out / "warehouse" / f"{preset}-{spec.replace(':', '')}-{noise:g}"
                done = (folder / "summary.json").exists() and json.loads((folder / "summary.json").read_text())["orders"] == args.orders
                s = json.loads((folder / "summary.json").read_text()) if done else \
                    run_warehouse(cfg, folder, resume=(folder / "config.json").exists())
                print(f"{preset:10s} {spec:20s} noise {noise:g}: {s['successes']}/{s['orders']}", flush=True)
                rows.append((preset, spec, noise, s, folder))
    lines = [
        f"# Warehouse: {args.robots} robots, {args.orders} orders, one operator (thesis Table 4.4)",
        "",
        "**The operator is simulated** (privileged look-ahead over the heuristic's pushes, lognormal response time, median "
        "2.5 s, booked in simulated time); no person took part. Time limit "
        f"{args.time_limit:g} s per order. Planning time is measured wall time (each batched iteration charged to every "
        "robot in it); human, queueing and execution time are simulated.",
        "",
        f"Hardware: {hardware_line()}.",
        "",
        "| preset | planner | world noise σ | fulfilled | optimisation s / order | human s / order | queued s (sum) | requests "
        "| operator busy | orders / sim. hour | ROHE | wall s | thesis (Table 4.4) | run |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    for preset, spec, noise, s, folder in rows:
        o, h = s["optimisation_time_s"], s["human_time_per_order_s"]
        lines.append(
            f"| {preset} | {spec} | {noise:g} | {s['successes']}/{s['orders']} | {o['mean']:.2f} ± {o['ci95']:.2f} "
            f"| {h['mean']:.2f} ± {h['ci95']:.2f} | {s['queued_time_s']:.1f} | {s['requests']} | {100 * s['operator_utilisation']:.1f} % "
            f"| {s['orders_per_sim_hour']:.0f} | {s['rohe']:.2f} | {s['wall_s_last_part']:.0f} | {THESIS.get(spec, '—') if preset == 'ch4' and noise == 0 else '—'} "
            f"| `{folder}` |")
    (args.out / f"{args.name}.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out / (args.name + '.md')}")


if __name__ == "__main__":
    main()
