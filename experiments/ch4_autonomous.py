#!/usr/bin/env python3
"""Thesis ch. 4, Autonomous rows of Tables 4.1 and 4.2: online vs open-loop, with and without world noise.

Random `ch4` scenes (seeds 0 … S−1), planners `autonomous` and `ol-autonomous`,
world noise 0 and 0.02 m/s. Writes ``results/ch4_autonomous.csv`` (one row per
run, appended as runs finish, so a killed sweep keeps what it did and resumes)
and ``results/ch4_autonomous.md`` (the summary beside the thesis numbers).
No human is involved: every planner here is autonomous.

  python experiments/ch4_autonomous.py [--scenes 30] [--time-limit 180] [--backend native]
      [--update greedy] [--out results]
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from rtcjax.sweep.results import Sweep, ci95, hardware_line, result_row, run_grid, write_summary

FIELDS = ["planner", "noise", "seed", "success", "failure", "planning_time_s", "execution_time_s", "total_time_s",
          "iterations", "replanning_iterations", "restarts", "final_cost"]
THESIS = {  # Table 4.1 (no noise, 10 objects) and Table 4.2 (noise, of 60)
    ("autonomous", 0.0): "74.6 % success, 79.8 s planning (Table 4.1)",
    ("autonomous", 0.02): "35/60 = 58.3 % success, 118 s total (Table 4.2)",
    ("ol-autonomous", 0.02): "23/60 = 38.3 % success, 121 s total (Table 4.2)",
    ("ol-autonomous", 0.0): "—",
}


def summarise(rows, hardware: str, args) -> str:
    lines = [
        "# Chapter 4, autonomous planners (no human)",
        "",
        f"{args.scenes} random `{args.preset}` scenes (seeds 0–{args.scenes - 1}), time limit {args.time_limit:.0f} s "
        f"(planning wall time + simulated execution), backend `{args.backend}`, optimiser `{args.update}`, "
        f"k = 15, noise std 0.04. World noise: the thesis's N(0, σ) m/s on objects faster than 0.05 m/s.",
        "",
        f"Hardware: {hardware}.",
        "",
        "| planner | world noise σ (m/s) | runs | success | optimisation fail | execution fail | timeout | unstable "
        "| planning time s (mean ± 95 % CI) | median planning s | replanning iterations (mean) | total time s (mean) | thesis |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for planner in ("autonomous", "ol-autonomous"):
        for noise in sorted({float(r["noise"]) for r in rows}):
            rs = [r for r in rows if r["planner"] == planner and float(r["noise"]) == noise]
            if not rs:
                continue
            n = len(rs)
            succ = sum(r["success"] == "True" for r in rs)
            fails = {f: sum(r["failure"] == f for r in rs) for f in ("optimisation", "execution", "timeout", "unstable")}
            pt = [float(r["planning_time_s"]) for r in rs]
            rp = [int(r["replanning_iterations"]) for r in rs]
            tt = [float(r["total_time_s"]) for r in rs]
            lines.append(
                f"| {planner} | {noise:g} | {n} | {succ}/{n} = {100 * succ / n:.1f} % | {fails['optimisation']} | {fails['execution']} "
                f"| {fails['timeout']} | {fails['unstable']} | {statistics.mean(pt):.2f} ± {ci95(pt):.2f} | {statistics.median(pt):.2f} "
                f"| {statistics.mean(rp):.2f} | {statistics.mean(tt):.1f} | {THESIS.get((planner, noise), '—')} |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=30)
    ap.add_argument("--time-limit", type=float, default=180.0)
    ap.add_argument("--backend", default="native")
    ap.add_argument("--update", default="greedy", choices=["greedy", "mppi"])
    ap.add_argument("--noises", default="0,0.02")
    ap.add_argument("--preset", default="ch4", help="scene randomiser: ch4, ch4-boxes, ch5")
    ap.add_argument("--planners", default="autonomous,ol-autonomous")
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--name", default="ch4_autonomous")
    args = ap.parse_args()

    from rtcjax.fleet.solve import PlannerConfig, solve
    from rtcjax.optim.trajopt import OptConfig

    def one(scene, bm, planner, noise, seed):
        cfg = PlannerConfig(planner=planner, time_limit=args.time_limit, opt=OptConfig(update=args.update))
        r = solve(scene, cfg, backend=args.backend, seed=seed, world_noise=noise, bm=bm)
        row, line = result_row(planner, noise, seed, r)
        row.update(replanning_iterations=r.replanning_iterations, restarts=r.restarts,
                   final_cost=f"{r.cost.get('total', float('nan')):.1f}")
        return row, f"{line}  iters {r.iterations:4d}"

    sweep = Sweep(args.out / f"{args.name}.csv", FIELDS)
    run_grid(sweep, args.preset, args.scenes, args.noises, args.planners, one)
    write_summary(summarise(sweep.rows(), hardware_line(), args), args.out / f"{args.name}.md")


if __name__ == "__main__":
    main()
