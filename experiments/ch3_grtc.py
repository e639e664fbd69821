#!/usr/bin/env python3
"""Thesis ch. 3, Fig. 3.6 and Table 3.1: kinodynamic RRT, KPIECE, GRTC-Heuristic, GRTC-HITL and NAMO
on random `ch3` scenes (10 cylinders of 10 kg), each run planned and executed in the World through
the ``rtc solve`` driver (`rtcjax.fleet.search_solve.solve_search`).

Fig. 3.6: success rate and mean planning time per scene, the time spent producing high-level
actions shown apart (planning wall time + guidance time count against ``--t-overall``; execution
is simulated and reported apart). Table 3.1: proposed, successful and failed actions and guidance
time, GRTC-HITL vs GRTC-Heuristic. Thesis numbers side by side.

**The operator of GRTC-HITL is simulated** (`rtcjax.human.simulated.SimulatedOperator`: privileged
look-ahead over the straight-line heuristic's candidate pushes, lognormal response time with
median 2.5 s, simulated, never slept) — no person took part. The thesis's person guided each
scene once and the reach was then planned 10 times from the state left; here every run is guided
afresh (its own operator seed).

Writes ``results/<name>.csv`` (one row per finished run, fsynced; a killed sweep resumes),
``results/<name>.md`` and ``results/<name>.png``.

  python experiments/ch3_grtc.py [--scenes 10] [--runs 10] [--t-overall 300] [--t-pushing 10]
      [--planners rrt,kpiece,grtc-heuristic,grtc-hitl,namo] [--backend native] [--low-level rrt|kpiece]
      [--first-scene 0] [--try-reach 0]
      [--out results] [--name ch3_grtc]

Exit statuses: 0 when the sweep finished, 2 on bad input (one line ``rtc: error: …``, nothing run).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

FIELDS = ["planner", "noise", "seed", "scene", "run", "success", "failure", "planning_time_s", "guidance_time_s",
          "execution_time_s", "actions", "successful_actions", "failed_actions", "tree_nodes", "propagations", "searches",
          "t_overall", "t_pushing", "backend", "low_level", "try_reach_s", "operator_give_up", "reach_limit_s",
          "restart"]
PLANNERS = ("rrt", "kpiece", "grtc-heuristic", "grtc-hitl", "namo")
# Thesis ch. 3 (Fig. 3.6 text, Table 3.1): overall success; planning time read from Fig. 3.6 (approximate).
THESIS_RATE = {"grtc-hitl": 0.72, "kpiece": 0.28, "grtc-heuristic": 0.14, "rrt": 0.11, "namo": 0.0}
THESIS_SUCCESS = {p: f"{100 * r:.0f} %" + (" (every 10-object scene)" if p == "namo" else "") for p, r in THESIS_RATE.items()}
THESIS_TIME = {"grtc-hitl": "≈ 100 s", "kpiece": "150–300 s", "grtc-heuristic": "150–300 s", "rrt": "150–300 s", "namo": "–"}
THESIS_TENTH_S = {"grtc-hitl": 10.0, "kpiece": 15.0, "grtc-heuristic": 15.0, "rrt": 15.0, "namo": 15.0}
THESIS_T31 = {  # (μ, σ): GRTC-HITL, GRTC-Heuristic
    "proposed actions": ((4.9, 3.3), (88.4, 58.2)),
    "successful actions": ((3.1, 1.0), (3.0, 1.4)),
    "guidance time (s)": ((13.6, 10.0), (124.3, 81.7)),
}


def run_seed(scene: int, run: int) -> int:
    return 1000 * scene + run


def solve_one(planner: str, scene, scene_id: int, run: int, args):
    """One run through the `rtc solve` driver (`rtcjax.fleet.search_solve.solve_search`): a `SearchSolveResult`."""
    from rtcjax.fleet.search_solve import solve_search
    from rtcjax.search import GUIDED_PLANNERS
    from rtcjax.search.grtc import GRTCConfig

    seed = run_seed(scene_id, run)
    op = None
    if planner == "grtc-hitl":   # the operator of `rtc solve --planner grtc-hitl --operator simulated`
        from rtcjax.search.grtc import simulated_operator

        op = simulated_operator(seed, backend=args.backend, give_up=getattr(args, "operator_give_up", 0))
    return solve_search(scene, planner, time_limit=args.t_overall, seed=seed, backend=args.backend, operator=op,
                        world_noise=args.world_noise, cfg=GRTCConfig(t_pushing=args.t_pushing),
                        low_level=args.low_level, try_reach_s=args.try_reach if planner in GUIDED_PLANNERS else None,
                        reach_s=getattr(args, "reach_limit", 0.0) if planner in GUIDED_PLANNERS else None,
                        restart=getattr(args, "restart", 0))


def row_of(planner: str, scene_id: int, run: int, noise: float, r, args) -> dict:
    from rtcjax.search import GUIDED_PLANNERS

    return {"t_overall": args.t_overall, "t_pushing": args.t_pushing, "backend": args.backend,
            "low_level": args.low_level, "try_reach_s": args.try_reach if planner in GUIDED_PLANNERS else 0.0,
            "operator_give_up": getattr(args, "operator_give_up", 0) if planner == "grtc-hitl" else 0,
            "reach_limit_s": getattr(args, "reach_limit", 0.0) if planner in GUIDED_PLANNERS else 0.0,
            "restart": getattr(args, "restart", 0),
            "planner": planner, "noise": noise, "seed": run_seed(scene_id, run), "scene": scene_id, "run": run,
            "success": bool(r.success), "failure": r.failure or "", "planning_time_s": f"{r.planning_time_s:.3f}",
            "guidance_time_s": f"{r.guidance_time_s:.3f}", "execution_time_s": f"{r.execution_time_s:.3f}",
            "actions": r.human_inputs, "successful_actions": r.successful_actions, "failed_actions": r.failed_inputs,
            "tree_nodes": r.tree_nodes, "propagations": r.propagations, "searches": r.searches}


def _f(r, k) -> float:
    return float(r[k])


def _ms(xs) -> str:
    from rtcjax.sweep.results import mean_sd

    return mean_sd(xs)


def summarise(rows: list[dict], planners: list[str], args, hw: str, missing: list[str]) -> str:
    from rtcjax.sweep.results import ci95

    scenes = sorted({int(r["scene"]) for r in rows})
    out = [
        "# Chapter 3: kinodynamic RRT / KPIECE and Guided-RTC (Fig. 3.6, Table 3.1)",
        "",
        "**The GRTC-HITL operator is simulated** (privileged look-ahead over the straight-line heuristic's candidate "
        "pushes, lognormal response time, median 2.5 s, simulated time; no person took part). Every run is guided "
        "afresh; the thesis's person guided each scene once and the reach was then planned 10 times. "
        + (f"**It heeds failure reports**: after {args.operator_give_up} failed pushes of one object (none done since) "
           "it proposes that object no more (`--operator-give-up`)."
           if getattr(args, "operator_give_up", 0) else
           "It ignores failure reports (`--operator-give-up 0`): it may propose the same blocker's push again and again."),
        "",
        f"{len(scenes)} random `ch3` scenes (seeds {scenes[0] if scenes else '–'}–{scenes[-1] if scenes else '–'}; 10 "
        f"cylinders of 10 kg) × {args.runs} runs, T_overall = {args.t_overall:g} s (planning wall + guidance), "
        f"T_pushing = {args.t_pushing:g} s, GRTC's low-level planner {args.low_level}"
        f"{' (thesis)' if args.low_level == 'rrt' else ' (thesis: RRT)'}, "
        + (f"**GRTC and NAMO try the reach alone for {args.try_reach:g} s** whenever the state is new and ask for "
           "an action only when it fails (`--try-reach`; the thesis's Algorithm 1 asks first), "
           if getattr(args, "try_reach", 0.0) > 0 else "")
        + (f"**a reach the action source names is planned for at most {args.reach_limit:g} s**, then the next "
           "action is asked for (`--reach-limit`; the thesis plans it until T_overall), "
           if getattr(args, "reach_limit", 0.0) > 0 else "")
        + (f"**the reach search restarts its tree on Luby's schedule of {args.restart} iterations** (`--restart`; "
           "OMPL and the thesis grow one tree), " if getattr(args, "restart", 0) > 0 else "")
        + f"batched planners on `{args.backend}` (`rtcjax.search`, "
        f"`GRTCConfig` batch sizes), world noise {args.world_noise:g}, plans executed in the World. "
        + ("**Reduced run** (thesis: 10 scenes × 10 runs, T_overall 300 s): " + args.reduced + ". "
           if args.reduced else "")
        + f"Hardware: {hw}.",
    ]
    if missing:
        out += ["", "Not run (not among `rtcjax.search.SEARCH_PLANNERS`): " + ", ".join(missing) + "."]
    out += [
        "",
        "## Overall",
        "",
        "| planner | runs | success | planning s (mean ± 95 % CI) | planning s, solved runs (median) | guidance s (mean) "
        "| execution s (mean, simulated) | propagations (mean) | thesis success | thesis planning time |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    for p in planners:
        rs = [r for r in rows if r["planner"] == p]
        if not rs:
            continue
        n, ok = len(rs), sum(r["success"] in (True, "True") for r in rs)
        pt = [_f(r, "planning_time_s") + _f(r, "guidance_time_s") for r in rs]
        ci = ci95(pt)
        solved = [t for t, r in zip(pt, rs) if r["success"] in (True, "True")]
        out.append(f"| {p} | {n} | {ok}/{n} = {100 * ok / n:.0f} % | {statistics.mean(pt):.1f}"
                   f"{'' if np.isnan(ci) else f' ± {ci:.1f}'} "
                   f"| {f'{statistics.median(solved):.1f}' if solved else '–'} "
                   f"| {statistics.mean(_f(r, 'guidance_time_s') for r in rs):.1f} "
                   f"| {statistics.mean(_f(r, 'execution_time_s') for r in rs):.1f} "
                   f"| {statistics.mean(_f(r, 'propagations') for r in rs):.0f} "
                   f"| {THESIS_SUCCESS.get(p, '–')} | {THESIS_TIME.get(p, '–')} |")
    out += ["", "Planning s = planning wall time + guidance time (what T_overall counts); the mean is over all runs "
            "(a failed run counts the time it took to fail), the median over the solved ones.", "",
            "## Per scene (Fig. 3.6): success / mean planning s (of which guidance)", "",
            "| scene | " + " | ".join(planners) + " |", "|---|" + "---|" * len(planners)]
    for s in scenes:
        cells = []
        for p in planners:
            rs = [r for r in rows if r["planner"] == p and int(r["scene"]) == s]
            if not rs:
                cells.append("–")
                continue
            ok = sum(r["success"] in (True, "True") for r in rs)
            pt = statistics.mean(_f(r, "planning_time_s") + _f(r, "guidance_time_s") for r in rs)
            g = statistics.mean(_f(r, "guidance_time_s") for r in rs)
            cells.append(f"{ok}/{len(rs)}, {pt:.0f} s ({g:.0f})")
        out.append(f"| S{s + 1} (seed {s}) | " + " | ".join(cells) + " |")
    hitl = [r for r in rows if r["planner"] == "grtc-hitl"]
    heur = [r for r in rows if r["planner"] == "grtc-heuristic"]
    if hitl or heur:
        out += ["", "## Guidance (Table 3.1): μ ± σ per run", "",
                "| | GRTC-HITL (simulated) | thesis GRTC-HITL | GRTC-Heuristic | thesis GRTC-Heuristic |", "|---|---|---|---|---|"]
        for label, key in (("proposed actions", "actions"), ("successful actions", "successful_actions"),
                           ("failed actions", "failed_actions"), ("guidance time (s)", "guidance_time_s")):
            th = THESIS_T31.get(label)
            t1, t2 = (f"{th[0][0]} ± {th[0][1]}", f"{th[1][0]} ± {th[1][1]}") if th else ("–", "–")
            out.append(f"| {label} | {_ms(_f(r, key) for r in hitl)} | {t1} | {_ms(_f(r, key) for r in heur)} | {t2} |")
        out += ["", "Failed actions: refused by validation or not planned (approach or push); the thesis reports "
                    "proposed and successful ones only."]
    out += ["", "## Goal (issue 13)", "",
            "Every planner at least its thesis success rate in a tenth of its planning time; GRTC-HITL ≥ 90 %. A "
            "tenth of the thesis's time: of the low end of Fig. 3.6's range (150 s → 15 s; GRTC-HITL ≈ 100 s → 10 s)."
            + (" Judged on this reduced run only, with its run count." if args.reduced else ""), "",
            "| planner | success (ours vs thesis) | mean planning s (ours vs a tenth of the thesis's) | verdict |",
            "|---|---|---|---|"]
    for p in planners:
        rs = [r for r in rows if r["planner"] == p]
        if not rs or p not in THESIS_RATE:
            continue
        rate = sum(r["success"] in (True, "True") for r in rs) / len(rs)
        pt = statistics.mean(_f(r, "planning_time_s") + _f(r, "guidance_time_s") for r in rs)
        ok_rate, ok_time = rate >= THESIS_RATE[p], pt <= THESIS_TENTH_S[p]
        verdict = ("met" if ok_rate and ok_time else
                   "not met: " + " and ".join(w for w, bad in (("success below the thesis's", not ok_rate),
                                                                ("slower than a tenth", not ok_time)) if bad))
        if p == "grtc-hitl":
            verdict += f"; ≥ 90 %: {'yes' if rate >= 0.9 else 'no'}"
        out.append(f"| {p} | {100 * rate:.0f} % vs {100 * THESIS_RATE[p]:.0f} % | {pt:.1f} vs {THESIS_TENTH_S[p]:g} "
                   f"| {verdict} |")
    return "\n".join(out) + "\n"


def plot(rows: list[dict], planners: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = sorted({int(r["scene"]) for r in rows})
    present = [p for p in planners if any(r["planner"] == p for r in rows)]
    if not scenes or not present:
        return
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(max(6, 1.2 * len(scenes) * len(present) / 2), 6), sharex=True)
    w = 0.8 / len(present)
    for j, p in enumerate(present):
        xs, succ, plan, guide = [], [], [], []
        for i, s in enumerate(scenes):
            rs = [r for r in rows if r["planner"] == p and int(r["scene"]) == s]
            if not rs:
                continue
            xs.append(i + (j - (len(present) - 1) / 2) * w)
            succ.append(100 * sum(r["success"] in (True, "True") for r in rs) / len(rs))
            plan.append(statistics.mean(_f(r, "planning_time_s") for r in rs))
            guide.append(statistics.mean(_f(r, "guidance_time_s") for r in rs))
        c = f"C{j}"
        a1.bar(xs, succ, w, color=c, label=p)
        a2.bar(xs, plan, w, color=c)
        a2.bar(xs, guide, w, bottom=plan, color=c, alpha=0.35)
    a1.set_ylabel("success %")
    a1.set_ylim(0, 100)
    a1.legend(fontsize=8, ncol=len(present))
    a2.set_ylabel("mean planning s\n(light: guidance)")
    a2.set_xticks(range(len(scenes)), [f"S{s + 1}" for s in scenes])
    fig.suptitle("ch. 3: success and planning time per scene (GRTC-HITL operator simulated)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=10, help="ch3 scene seeds first … first + scenes − 1")
    ap.add_argument("--first-scene", type=int, default=0, help="the first ch3 scene seed (held-out scenes: ≥ 10)")
    ap.add_argument("--runs", type=int, default=10, help="runs per scene and planner")
    ap.add_argument("--t-overall", type=float, default=300.0, help="s: planning + guidance limit of a run")
    ap.add_argument("--t-pushing", type=float, default=10.0, help="s: each approach / push plan")
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--backend", default="native")
    ap.add_argument("--world-noise", type=float, default=0.0)
    ap.add_argument("--low-level", default="rrt", help="GRTC's approach, push and reach searches: rrt (thesis) | kpiece")
    ap.add_argument("--try-reach", type=float, default=0.0,
                    help="s: GRTC and NAMO first plan the reach alone this long whenever the state is new (0: thesis)")
    ap.add_argument("--reach-limit", type=float, default=0.0,
                    help="s: with --try-reach, a reach the action source names is planned this long at most, then "
                         "the next action is asked for (0: until T_overall, the thesis)")
    ap.add_argument("--operator-give-up", type=int, default=0,
                    help="GRTC-HITL's simulated operator drops an object after this many failed pushes of it (0: never)")
    ap.add_argument("--restart", type=int, default=0,
                    help="iterations: the reach search (RRT, KPIECE) starts a fresh tree on Luby's schedule of this "
                         "unit (0: one tree, as OMPL and the thesis; `rtc solve`'s default is 24 for RRT)")
    ap.add_argument("--reduced", default="", help="say how this run is reduced from the thesis's (printed in the report)")
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--name", default="ch3_grtc")
    args = ap.parse_args(argv)

    def bad(msg: str) -> int:
        print(f"rtc: error: {msg}", file=sys.stderr)
        return 2

    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    if not planners or any(p not in PLANNERS for p in planners):
        return bad(f"--planners: choose from {', '.join(PLANNERS)}, got {args.planners!r}")
    if args.scenes < 1 or args.runs < 1:
        return bad("--scenes and --runs must be at least 1")
    if args.first_scene < 0:
        return bad(f"--first-scene must be ≥ 0, got {args.first_scene}")
    if not (args.try_reach >= 0 and np.isfinite(args.try_reach)):
        return bad(f"--try-reach must be a non-negative number of seconds, got {args.try_reach}")
    if not (args.reach_limit >= 0 and np.isfinite(args.reach_limit)):
        return bad(f"--reach-limit must be a non-negative number of seconds, got {args.reach_limit}")
    if args.reach_limit > 0 and args.try_reach <= 0:
        return bad("--reach-limit works with --try-reach (Algorithm 1 plans the reach until T_overall)")
    for name in ("t_overall", "t_pushing"):
        v = getattr(args, name)
        if not (v > 0 and np.isfinite(v)):
            return bad(f"--{name.replace('_', '-')} must be a positive number of seconds, got {v}")
    if args.backend not in ("native", "mjx", "mjx-warp"):
        return bad(f"--backend: choose native, mjx or mjx-warp, got {args.backend!r}")
    if args.low_level not in ("rrt", "kpiece"):
        return bad(f"--low-level: choose rrt or kpiece, got {args.low_level!r}")
    if args.restart < 0:
        return bad(f"--restart must be a whole number of iterations ≥ 0 (0: one tree), got {args.restart}")
    if args.operator_give_up < 0:
        return bad(f"--operator-give-up must be ≥ 0 (0: never), got {args.operator_give_up}")
    if not (args.world_noise >= 0 and np.isfinite(args.world_noise)):
        return bad(f"--world-noise must be ≥ 0, got {args.world_noise}")

    from rtcjax.scene.random import random_scene
    from rtcjax.sweep.results import Sweep, hardware_line, read_rows, write_summary

    from rtcjax.search import GUIDED_PLANNERS, SEARCH_PLANNERS

    missing = [p for p in planners if p not in SEARCH_PLANNERS]
    todo = [p for p in planners if p not in missing]
    path = args.out / f"{args.name}.csv"
    # a CSV from before --low-level / --try-reach / --operator-give-up: RRT, ask first, an operator that never gives up
    added = {"low_level": "rrt", "try_reach_s": "0.0", "operator_give_up": "0", "reach_limit_s": "0.0", "restart": "0"}
    if path.exists():   # a resumed sweep must keep its settings
        old = read_rows(path, added)
        r0 = old[0] if old else None
        if r0 is not None and (r0.get("t_overall") is None or float(r0["t_overall"]) != args.t_overall
                               or float(r0["t_pushing"]) != args.t_pushing or r0["backend"] != args.backend
                               or r0["low_level"] != args.low_level
                               or any(float(r["try_reach_s"]) != args.try_reach
                                      for r in old if r["planner"] in GUIDED_PLANNERS)
                               or any(int(r["operator_give_up"]) != args.operator_give_up
                                      for r in old if r["planner"] == "grtc-hitl")
                               or any(float(r["reach_limit_s"]) != args.reach_limit
                                      for r in old if r["planner"] in GUIDED_PLANNERS)
                               or any(int(r["restart"] or 0) != args.restart for r in old)):
            return bad(f"{path} holds runs of other settings (T_overall {r0.get('t_overall')}, T_pushing "
                       f"{r0.get('t_pushing')}, backend {r0.get('backend')}, low level {r0.get('low_level')}, "
                       f"try-reach of its guided runs not {args.try_reach:g} s, or GRTC-HITL's operator-give-up "
                       f"not {args.operator_give_up}, or reach limit not {args.reach_limit:g} s, or restart not "
                       f"{args.restart}); "
                       "choose another --name or --out")
    sweep = Sweep(path, FIELDS, added)
    with sweep:
        for s in range(args.first_scene, args.first_scene + args.scenes):
            scene = random_scene("ch3", s)
            for run in range(args.runs):
                for p in todo:
                    if sweep.has(p, args.world_noise, run_seed(s, run)):
                        continue
                    t = time.perf_counter()
                    o = solve_one(p, scene, s, run, args)
                    row = row_of(p, s, run, args.world_noise, o, args)
                    sweep.add(row)
                    print(f"S{s + 1} run {run} {p:15s} {'ok  ' if o.success else 'FAIL'} {o.failure or '':10s} "
                          f"plan {o.planning_time_s:6.1f} s guide {o.guidance_time_s:5.1f} s actions {o.human_inputs} "
                          f"({o.failed_inputs} failed) ({time.perf_counter() - t:.0f} s wall)", flush=True)
    rows = [r for r in sweep.rows() if r["planner"] in planners
            and args.first_scene <= int(r["scene"]) < args.first_scene + args.scenes and int(r["run"]) < args.runs]
    write_summary(summarise(rows, planners, args, hardware_line(), missing), args.out / f"{args.name}.md")
    plot(rows, planners, args.out / f"{args.name}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
