#!/usr/bin/env python3
"""Thesis ch. 3, Table 3.2: one operator guiding four GRTC-HITL robots in parallel vs each robot guided
individually — success rate, guidance time, overall planning time and the time robots waited for
the operator ("planner idle time").

The same random `ch3` scenes (10 cylinders of 10 kg) are solved twice per run: **individually**
(``rtc solve --planner grtc-hitl``, `rtcjax.fleet.search_solve.solve_search`: the operator answers at
once) and **in parallel**, consecutive scenes in groups of ``--group`` sharing one operator
(`rtcjax.fleet.search_parallel.solve_shared`: a robot that asks while the operator answers another
queues, first come first served; the wait counts against its T_overall and is reported apart).
Robot i of a group runs with the same seed, search key, World and operator seed as its individual
run, so only the operator's queue differs (and the wall time of its time-limited searches).

How "in parallel" is run: on one simulated clock (see `rtcjax.fleet.search_parallel`): each robot's
timeline is its measured planning wall time + the operator's simulated response times + its waiting
+ simulated execution; the robots' searches are computed one at a time in the order of that clock
(each as if on its own computer), not on threads competing for this 2-core CPU.

**The operator is simulated** (`rtcjax.human.simulated.SimulatedOperator`, as ``rtc solve --operator
simulated`` builds it: privileged look-ahead over the straight-line heuristic's candidate pushes whose
approach states a wall leaves clear, lognormal response time with median ``--median-s`` (2.5 s),
simulated, never slept; with ``--operator-give-up K`` it proposes no more pushes of an object after K failed
pushes of it, none done since). It is not distracted by other robots unless ``--switch-s`` adds seconds to
each answer that follows one to another robot. The thesis's person: 20 scenes, 20 robots in groups of
four vs 20 guided individually, T_overall 300 s.

Writes ``results/<name>.csv`` (one row per robot run, fsynced; a killed run resumes by whole groups)
and ``results/<name>.md``.

  python experiments/ch3_parallel.py [--scenes 4] [--group 4] [--runs 1] [--t-overall 60] [--t-pushing 10]
      [--median-s 2.5] [--switch-s 0] [--try-reach 0] [--operator-give-up 0] [--restart 0] [--backend native] [--thesis] [--out results] [--name ch3_parallel_cpu_reduced]

The defaults are a reduced run (one group of four, T_overall 60 s: a few minutes on a 2-core CPU);
``--thesis`` sets the thesis's 20 scenes and T_overall 300 s. Exit statuses: 0 when the run finished,
2 on bad input (one line ``rtc: error: …``, nothing run).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

FIELDS = ["planner", "noise", "seed", "scene", "run", "group", "success", "failure", "planning_time_s", "guidance_time_s",
          "waiting_time_s", "execution_time_s", "overall_s", "total_time_s", "actions", "successful_actions",
          "failed_actions", "propagations", "t_overall", "t_pushing", "median_s", "switch_s", "backend", "try_reach_s",
          "operator_give_up", "restart"]
MODES = ("parallel", "individual")
# columns added since the first CSVs, as such a CSV ran (before --try-reach: Algorithm 1; before --operator-give-up:
# an operator that ignores failure reports; before --restart: one reach tree)
ADDED = {"try_reach_s": "0.0", "operator_give_up": "0", "restart": "0"}
# Thesis Table 3.2 (μ, σ) and the success rates of §3.5.4's text.
THESIS = {
    "success": ("60 %", "70 %"),
    "guidance time (s)": ((21.1, 28.0), (13.0, 14.4)),
    "overall planning time (s)": ((139.7, 117.9), (122.8, 120.0)),
    "waiting (planner idle) time (s)": ((14.8, 9.4), (0.0, 0.0)),
}


def run_seed(scene: int, run: int) -> int:
    return 1000 * scene + run


def operator_for(run: int, args):
    from rtcjax.search.grtc import simulated_operator

    return simulated_operator(run, median_s=args.median_s, give_up=args.operator_give_up)


def row_of(mode: str, scene_id: int, run: int, group: int, r, args) -> dict:
    overall = r.planning_time_s + r.guidance_time_s + r.queued_time_s
    return {"planner": mode, "noise": 0.0, "seed": run_seed(scene_id, run), "scene": scene_id, "run": run, "group": group,
            "success": bool(r.success), "failure": r.failure or "", "planning_time_s": f"{r.planning_time_s:.3f}",
            "guidance_time_s": f"{r.guidance_time_s:.3f}", "waiting_time_s": f"{r.queued_time_s:.3f}",
            "execution_time_s": f"{r.execution_time_s:.3f}", "overall_s": f"{overall:.3f}",
            "total_time_s": f"{r.total_time_s:.3f}", "actions": r.human_inputs, "successful_actions": r.successful_actions,
            "failed_actions": r.failed_inputs, "propagations": r.propagations, "t_overall": args.t_overall,
            "t_pushing": args.t_pushing, "median_s": args.median_s, "switch_s": args.switch_s, "backend": args.backend,
            "try_reach_s": args.try_reach, "operator_give_up": args.operator_give_up, "restart": r.restart}


def _f(r, k) -> float:
    return float(r[k])


def _ok(r) -> bool:
    return r["success"] in (True, "True")


def _ms(xs) -> str:
    from rtcjax.sweep.results import mean_sd

    return mean_sd(xs)


def summarise(rows: list[dict], args, hw: str, groups: list[dict]) -> str:
    by = {m: [r for r in rows if r["planner"] == m] for m in MODES}
    scenes = sorted({int(r["scene"]) for r in rows})
    out = [
        "# Chapter 3: one operator guiding GRTC-HITL robots in parallel vs individually (Table 3.2)",
        "",
        f"**The operator is simulated** (privileged look-ahead over the straight-line heuristic's candidate pushes, "
        f"lognormal response time, median {args.median_s:g} s, simulated time; "
        + (f"{args.switch_s:g} s more for an answer that follows one to another robot; " if args.switch_s else
           "not slowed by other robots' requests; ")
        + (f"it gives up on an object after {args.operator_give_up} failed pushes of it with no action done since "
           "(`--operator-give-up`); " if args.operator_give_up else "it ignores failure reports; ")
        + "no person took part). Parallel: groups of "
        f"{args.group} robots sharing the one operator, first come first served "
        "(`rtcjax.fleet.search_parallel.solve_shared`); individual: each robot alone with the operator "
        "(`rtc solve --planner grtc-hitl`). Same scenes, seeds, search keys and operator seeds in both.",
        "",
        f"{len(scenes)} random `ch3` scenes (seeds {scenes[0] if scenes else '–'}–{scenes[-1] if scenes else '–'}; "
        f"10 cylinders of 10 kg) × {args.runs} run(s), T_overall = {args.t_overall:g} s (planning wall + guidance + "
        f"waiting), T_pushing = {args.t_pushing:g} s, batched RRT on `{args.backend}`, plans executed in the World. "
        "Robots in a group run on one simulated clock: each robot's timeline is its measured planning wall time + the "
        "operator's simulated answers + its waiting + simulated execution; their searches are computed one at a time "
        "(each as if on its own computer), so the groups differ from the individual runs only by the operator's queue "
        "and the wall-time noise of time-limited searches. "
        + (f"**Reduced run** (thesis: 20 scenes, 20 robots in groups of four vs 20 individually, T_overall 300 s): "
           f"{len(scenes)} scenes × {args.runs} run(s), T_overall {args.t_overall:g} s. " if args.reduced else "")
        + (f"**Beyond the thesis, every robot tries the reach alone for {args.try_reach:g} s** whenever its state is "
           "new and asks only when that fails (`--try-reach`, `GRTCConfig.try_reach_s`). " if args.try_reach > 0 else "")
        + (f"**Beyond the thesis, the reach search restarts its tree on Luby's schedule of {args.restart} iterations** "
           "(`--restart`; the thesis grew one tree). " if args.restart > 0 else "The reach search grows one tree, as the thesis. ")
        + f"Hardware: {hw}.",
        "",
        "## Table 3.2: μ ± σ per robot",
        "",
        "| | parallel (ours, simulated operator) | thesis parallel | individual (ours, simulated operator) | thesis individual |",
        "|---|---|---|---|---|",
    ]
    p, i = by["parallel"], by["individual"]

    def rate(rs) -> str:
        return f"{sum(map(_ok, rs))}/{len(rs)} = {100 * sum(map(_ok, rs)) / len(rs):.0f} %" if rs else "–"

    out.append(f"| success | {rate(p)} | {THESIS['success'][0]} | {rate(i)} | {THESIS['success'][1]} |")
    for label, key in (("guidance time (s)", "guidance_time_s"), ("overall planning time (s)", "overall_s"),
                       ("waiting (planner idle) time (s)", "waiting_time_s")):
        (a, sa), (b, sb) = THESIS[label]
        out.append(f"| {label} | {_ms(_f(r, key) for r in p)} | {a} ± {sa} | {_ms(_f(r, key) for r in i)} | {b} ± {sb} |")
    for label, key in (("planning compute (s, wall)", "planning_time_s"), ("execution (s, simulated)", "execution_time_s"),
                       ("proposed actions", "actions"), ("successful actions", "successful_actions"),
                       ("failed actions", "failed_actions")):
        out.append(f"| {label} | {_ms(_f(r, key) for r in p)} | – | {_ms(_f(r, key) for r in i)} | – |")
    waited = [_f(r, "waiting_time_s") for r in p if _f(r, "waiting_time_s") > 0]
    out += ["",
            "Overall planning time = planning compute + guidance + waiting (what T_overall counts; the thesis's "
            "overall planning time, with the human's time inside its limit). Waiting: time a robot's request queued "
            "while the operator answered other robots. "
            + (f"{len(waited)} of {len(p)} parallel robots waited at all (mean of those {statistics.mean(waited):.1f} s)."
               if waited else f"None of the {len(p)} parallel robots waited." if p else ""),
            ""]
    if groups:
        out += ["## The operator in each parallel group", "",
                "| group (scenes) | run | operator busy s | last robot done s | operator busy share | answers |",
                "|---|---:|---:|---:|---:|---:|"]
        for g in groups:
            share = g["busy"] / g["makespan"] if g["makespan"] > 0 else float("nan")
            out.append(f"| {g['group']} ({', '.join(f'S{s + 1}' for s in g['scenes'])}) | {g['run']} | {g['busy']:.1f} | "
                       f"{g['makespan']:.1f} | {100 * share:.0f} % | {g['answers']} |")
        out += ["", "Last robot done: the latest finishing time (planning + guidance + waiting + execution) on the "
                    "group's simulated clock. Groups of a resumed run read from the CSV are not listed.", ""]
    out += ["## Per scene: success / overall planning s / waiting s", "",
            "| scene | parallel | individual |", "|---|---|---|"]
    for s in scenes:
        cells = []
        for m in MODES:
            rs = [r for r in by[m] if int(r["scene"]) == s]
            cells.append("–" if not rs else
                         f"{sum(map(_ok, rs))}/{len(rs)}, {statistics.mean(_f(r, 'overall_s') for r in rs):.0f} s, "
                         f"{statistics.mean(_f(r, 'waiting_time_s') for r in rs):.1f} s")
        out.append(f"| S{s + 1} (seed {s}) | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=None, help="ch3 scene seeds 0 … scenes−1 (default 4; --thesis 20)")
    ap.add_argument("--group", type=int, default=4, help="robots sharing the operator in the parallel runs")
    ap.add_argument("--runs", type=int, default=1, help="runs of every scene in each mode")
    ap.add_argument("--t-overall", type=float, default=None, help="s: planning + guidance + waiting limit (default 60; --thesis 300)")
    ap.add_argument("--t-pushing", type=float, default=10.0, help="s: each approach / push plan")
    ap.add_argument("--median-s", type=float, default=2.5, help="s: the simulated operator's median response time")
    ap.add_argument("--switch-s", type=float, default=0.0, help="s: added to an answer that follows one to another robot")
    ap.add_argument("--backend", default="native")
    ap.add_argument("--try-reach", type=float, default=0.0, help="s: plan the reach alone first whenever the state is new, "
                    "ask only when it fails (beyond the thesis; 0: Algorithm 1)")
    ap.add_argument("--operator-give-up", type=int, default=0,
                    help="the simulated operator proposes no more pushes of an object after this many failed pushes of "
                         "it with no action done since (0: never, it ignores failure reports, as the committed runs)")
    ap.add_argument("--restart", type=int, default=0,
                    help="iterations: the reach search restarts its tree on Luby's schedule of this unit (beyond the "
                         "thesis; `rtc solve`'s default is 24; 0: one tree, as the committed runs)")
    ap.add_argument("--thesis", action="store_true", help="the thesis's scale: 20 scenes, T_overall 300 s")
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--name", default=None, help="file stem (default ch3_parallel_cpu_reduced; --thesis ch3_parallel)")
    args = ap.parse_args(argv)

    def bad(msg: str) -> int:
        print(f"rtc: error: {msg}", file=sys.stderr)
        return 2

    args.scenes = args.scenes if args.scenes is not None else (20 if args.thesis else 4)
    args.t_overall = args.t_overall if args.t_overall is not None else (300.0 if args.thesis else 60.0)
    args.name = args.name or ("ch3_parallel" if args.thesis else "ch3_parallel_cpu_reduced")
    args.reduced = args.scenes < 20 or args.t_overall < 300.0
    if args.scenes < 1 or args.runs < 1:
        return bad("--scenes and --runs must be at least 1")
    if args.group < 2:
        return bad(f"--group must be at least 2 robots, got {args.group}")
    if args.scenes % args.group:
        return bad(f"--scenes ({args.scenes}) must be a multiple of --group ({args.group}): every parallel robot in a full group")
    for name in ("t_overall", "t_pushing", "median_s"):
        v = getattr(args, name)
        if not (v > 0 and np.isfinite(v)):
            return bad(f"--{name.replace('_', '-')} must be a positive number of seconds, got {v}")
    if not (args.switch_s >= 0 and np.isfinite(args.switch_s)):
        return bad(f"--switch-s must be ≥ 0 seconds, got {args.switch_s}")
    if not (args.try_reach >= 0 and np.isfinite(args.try_reach)):
        return bad(f"--try-reach must be a non-negative number of seconds, got {args.try_reach}")
    if args.operator_give_up < 0:
        return bad(f"--operator-give-up must be ≥ 0 (0: never), got {args.operator_give_up}")
    if args.restart < 0:
        return bad(f"--restart must be a whole number of iterations ≥ 0 (0: one tree), got {args.restart}")
    if args.backend not in ("native", "mjx", "mjx-warp"):
        return bad(f"--backend: choose native, mjx or mjx-warp, got {args.backend!r}")

    path = args.out / f"{args.name}.csv"
    if path.exists():   # a resumed run must keep its settings
        from rtcjax.sweep.results import read_rows

        rows = read_rows(path, ADDED)
        r0 = rows[0] if rows else None
        want = {"t_overall": args.t_overall, "t_pushing": args.t_pushing, "median_s": args.median_s,
                "switch_s": args.switch_s, "try_reach_s": args.try_reach, "operator_give_up": args.operator_give_up,
                "restart": args.restart}
        if r0 is not None and (any(r0.get(k) is None or float(r0[k]) != v for k, v in want.items())
                               or r0.get("backend") != args.backend):
            return bad(f"{path} holds runs of other settings ({', '.join(f'{k} {r0.get(k)}' for k in (*want, 'backend'))}); "
                       "choose another --name or --out")

    from rtcjax.fleet.search_parallel import solve_shared
    from rtcjax.fleet.search_solve import search_config, solve_search
    from rtcjax.scene.random import random_scene
    from rtcjax.search.grtc import GRTCConfig
    from rtcjax.sweep.results import Sweep, hardware_line, write_summary

    cfg = search_config("grtc-hitl", args.t_overall, GRTCConfig(t_pushing=args.t_pushing, try_reach_s=args.try_reach),
                        restart=args.restart)
    groups = []
    sweep = Sweep(path, FIELDS, ADDED)
    with sweep:
        for run in range(args.runs):
            for g0 in range(0, args.scenes, args.group):
                ids = list(range(g0, min(g0 + args.group, args.scenes)))
                gi = g0 // args.group
                scenes = [random_scene("ch3", s) for s in ids]
                for s, sc in zip(ids, scenes):
                    if sweep.has("individual", 0.0, run_seed(s, run)):
                        continue
                    t = time.perf_counter()
                    r = solve_search(sc, "grtc-hitl", time_limit=args.t_overall, seed=run_seed(s, run), backend=args.backend,
                                     operator=operator_for(run, args), cfg=cfg)
                    sweep.add(row_of("individual", s, run, gi, r, args))
                    print(f"S{s + 1} run {run} individual {'ok  ' if r.success else 'FAIL'} {r.failure or '':10s} "
                          f"plan {r.planning_time_s:6.1f} s guide {r.guidance_time_s:5.1f} s actions {r.human_inputs} "
                          f"({time.perf_counter() - t:.0f} s wall)", flush=True)
                if all(sweep.has("parallel", 0.0, run_seed(s, run)) for s in ids):
                    continue
                t = time.perf_counter()
                sh = solve_shared(scenes, operator_for(run, args), time_limit=args.t_overall,
                                  seeds=[run_seed(s, run) for s in ids], backend=args.backend, cfg=cfg,
                                  switch_s=args.switch_s)
                for s, r in zip(ids, sh.results):
                    sweep.add(row_of("parallel", s, run, gi, r, args))
                    print(f"S{s + 1} run {run} parallel   {'ok  ' if r.success else 'FAIL'} {r.failure or '':10s} "
                          f"plan {r.planning_time_s:6.1f} s guide {r.guidance_time_s:5.1f} s wait {r.queued_time_s:5.1f} s "
                          f"actions {r.human_inputs}", flush=True)
                groups.append({"group": gi, "run": run, "scenes": ids, "busy": sh.operator_busy_s,
                               "makespan": sh.makespan_s, "answers": len(sh.bookings)})
                print(f"group {gi} run {run}: operator busy {sh.operator_busy_s:.1f} s of {sh.makespan_s:.1f} s "
                      f"({time.perf_counter() - t:.0f} s wall)", flush=True)
    rows = [r for r in sweep.rows() if int(r["scene"]) < args.scenes and int(r["run"]) < args.runs]
    write_summary(summarise(rows, args, hardware_line(), groups), args.out / f"{args.name}.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
