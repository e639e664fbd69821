#!/usr/bin/env python3
"""Thesis ch. 4, Tables 4.1 and 4.2: OR-HITL (Fixed 5, Fixed 20, Adaptive), Adaptive Heuristic and Autonomous.

Random `ch4` scenes, with and without world noise. The operator is SIMULATED
(`rtcjax.human.simulated.SimulatedOperator`: privileged look-ahead, lognormal
response time with median 2.5 s, simulated, never slept) — no person took part.
Writes ``results/ch4_hitl.csv`` (appended per run; a killed sweep resumes) and
``results/ch4_hitl.md``.

  python experiments/ch4_hitl.py [--scenes 30] [--time-limit 180] [--noises 0,0.02]
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from rtcjax.sweep.results import Sweep, ci95, hardware_line, result_row, run_grid, write_summary

FIELDS = ["planner", "noise", "seed", "success", "failure", "planning_time_s", "execution_time_s", "human_time_s",
          "total_time_s", "human_inputs", "failed_inputs", "first_help_iteration", "iterations"]
PLANNERS = ("autonomous", "or-hitl-fixed:5", "or-hitl-fixed:20", "or-hitl-adaptive", "adaptive-heuristic")
THESIS = {
    ("autonomous", 0.0): "74.6 %, 79.8 s",
    ("or-hitl-fixed:5", 0.0): "90.0 %, 38.1 s, human 9.6 s",
    ("or-hitl-fixed:20", 0.0): "93.3 %, 44.2 s, human 7.0 s",
    ("or-hitl-adaptive", 0.0): "96.6 %, 31.0 s, human 2.5 s",
    ("adaptive-heuristic", 0.0): "82.5 %, 86.4 s",
    ("or-hitl-adaptive", 0.02): "58/60 = 96.7 %, 62 s, human 5.4 s",
    ("autonomous", 0.02): "35/60 = 58.3 %, 118 s",
}


def summarise(rows, hw: str, args) -> str:
    out = [
        "# Chapter 4, OR-HITL with a simulated operator",
        "",
        "**The operator is simulated** (privileged look-ahead over the straight-line heuristic's candidate pushes, "
        "lognormal response time, median 2.5 s, simulated time; no person took part).",
        "",
        f"{args.scenes} random `ch4` scenes (seeds 0–{args.scenes - 1}), time limit {args.time_limit:.0f} s (planning wall + "
        f"simulated human + simulated execution), backend `native`, greedy optimiser, k = 15.",
        "",
        f"Hardware: {hw}.",
        "",
        "| planner | world noise σ | runs | success | planning s (mean ± 95 % CI) | median planning s | human s (mean) "
        "| human inputs / problem | failed inputs | first help at iteration (mean, of those helped) | total s (mean) | thesis |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for p in PLANNERS:
        for noise in sorted({float(r["noise"]) for r in rows}):
            rs = [r for r in rows if r["planner"] == p and float(r["noise"]) == noise]
            if not rs:
                continue
            n = len(rs)
            succ = sum(r["success"] == "True" for r in rs)
            pt = [float(r["planning_time_s"]) for r in rs]
            fh = [int(r["first_help_iteration"]) for r in rs if r["first_help_iteration"] not in ("", "None")]
            out.append(
                f"| {p} | {noise:g} | {n} | {succ}/{n} = {100 * succ / n:.1f} % | {statistics.mean(pt):.2f} ± {ci95(pt):.2f} "
                f"| {statistics.median(pt):.2f} | {statistics.mean(float(r['human_time_s']) for r in rs):.2f} "
                f"| {statistics.mean(int(r['human_inputs']) for r in rs):.2f} | {sum(int(r['failed_inputs']) for r in rs)} "
                f"| {statistics.mean(fh) if fh else float('nan'):.1f} | {statistics.mean(float(r['total_time_s']) for r in rs):.1f} "
                f"| {THESIS.get((p, noise), '—')} |"
            )
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=30)
    ap.add_argument("--time-limit", type=float, default=180.0)
    ap.add_argument("--noises", default="0,0.02")
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--name", default="ch4_hitl")
    args = ap.parse_args()

    from rtcjax.human.simulated import SimulatedOperator
    from rtcjax.fleet.solve import PlannerConfig, solve

    def one(scene, bm, spec, noise, seed):
        name, _, z = spec.partition(":")
        cfg = PlannerConfig(planner=name, time_limit=args.time_limit, help_after=float(z) if z else 20.0)
        op = SimulatedOperator({0: bm}, seed=seed) if name.startswith("or-hitl") else None
        r = solve(scene, cfg, backend="native", seed=seed, world_noise=noise, bm=bm, operator=op)
        row, line = result_row(spec, noise, seed, r)
        row.update(human_time_s=f"{r.human_time_s:.3f}", human_inputs=r.human_inputs, failed_inputs=r.failed_inputs,
                   first_help_iteration="" if r.first_help_iteration is None else r.first_help_iteration)
        return row, f"{line}  human {r.human_time_s:5.1f} s ({r.human_inputs})"

    sweep = Sweep(args.out / f"{args.name}.csv", FIELDS)
    run_grid(sweep, "ch4", args.scenes, args.noises, args.planners, one)
    write_summary(summarise(sweep.rows(), hardware_line(), args), args.out / f"{args.name}.md")


if __name__ == "__main__":
    main()
