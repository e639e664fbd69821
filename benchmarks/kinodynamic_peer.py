#!/usr/bin/env python3
"""Kinodynamic planners against OMPL, in one run: OMPL 2.0's ``control::RRT`` and ``KPIECE1`` (one
propagation at a time, native MuJoCo ``mj_step`` in a Python propagator; `ompl_peer`) against
`rtcjax.search`'s batched RRT and KPIECE (B nodes per propagation call) on the same scenes, start
states, goal regions, control bounds, validity and time limits (numbers, not a test).

Every planner solves the chapter-3 reach (`rtcjax.search.problem.reach_problem`) of each scene
(preset × seed) for each run seed, and stops at its first solution or at the time limit. Per
planner: success rate, median time to the first solution (solved runs), mean propagations per
second, median tree size; a markdown table with the hardware, and JSON of every run.

OMPL runs in spawned processes, one fresh process per run (OMPL's RNG seeds once per process).
With ``--workers 1`` (a shared CPU) the two sides alternate run by run, so both see the same load;
with more, all OMPL runs go first on ``--workers`` processes at once (the host's cores: all of
them) and the table adds OMPL's aggregate propagations per second (the mean per-run rate while
they ran together × their number; and Σ propagations / the phase's wall time, start-up
included), then the batched planners run. These run in this process, one search at a time, on
``--backend``; their compilation is done before the clock starts (the searches' warm-up).

  python benchmarks/kinodynamic_peer.py [--preset ch3] [--scenes 0-2] [--seeds 0-1] [--time-limit 30]
      [--planners ompl-rrt,ompl-kpiece,rrt,kpiece] [--backend native|mjx|mjx-warp] [--batch 64]
      [--m 1] [--capacity 8192] [--workers 1] [--deadline S] [--json out.json] [--md out.md]

Exit statuses: 0 when the runs finished (whatever they found), 2 on bad input (one line
``rtc: error: …``, nothing run or written), 3 when ``ompl`` is not installed and an OMPL planner
was asked for (``pip install '.[peer]'``).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

OMPL_PLANNERS = ("ompl-rrt", "ompl-kpiece")
OURS = ("rrt", "kpiece")
PLANNERS = OMPL_PLANNERS + OURS
BACKENDS = ("native", "mjx", "mjx-warp")


def parse_ints(s: str) -> list[int]:
    out: list[int] = []
    for part in s.split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    if not out:
        raise ValueError(f"empty list {s!r}")
    return out


def make_problem(preset: str, scene_seed: int, backend: str = "native"):
    """The chapter-3 reach of scene ``scene_seed`` of ``preset``: a `rtcjax.search.problem.Problem`."""
    from rtcjax.scene.random import random_scene
    from rtcjax.search.problem import reach_problem
    from rtcjax.search.space import Propagator, search_model

    bm = search_model(random_scene(preset, scene_seed))
    return reach_problem(Propagator(bm, backend=backend), bm.initial_state()[0])


def run_seed(scene_seed: int, run_seed: int) -> int:
    """The seed of one run (both sides): the scene's and the run's, combined."""
    return 1000 * int(scene_seed) + int(run_seed)


def _ompl_worker_init() -> None:
    """An OMPL worker uses JAX only for small host-side arrays: keep it off the GPU (16 workers would each
    preallocate most of its memory)."""
    os.environ["JAX_PLATFORMS"] = "cpu"


def ompl_run(args: tuple) -> dict:
    """One OMPL run in a fresh process: (planner, preset, scene seed, run seed, time limit, goal bias)."""
    planner, preset, scene_seed, seed, time_limit, goal_bias = args
    import jax

    from ompl_peer import OmplProblem, quiet_ompl, seed_ompl

    quiet_ompl()
    s = run_seed(scene_seed, seed)
    seed_ompl(s)
    problem = make_problem(preset, scene_seed)
    op = OmplProblem(problem, key=jax.random.PRNGKey(s))
    r = op.solve(planner.removeprefix("ompl-"), time_limit, goal_bias)
    return {"planner": planner, "scene": scene_seed, "seed": seed, "solved": r.solved, "planning_time_s": r.planning_time_s,
            "propagations": r.propagations, "propagations_per_s": r.propagations_per_s, "tree_size": r.tree_size,
            "goal_distance": r.goal_distance, "solution_length": int(len(r.controls)),
            "engine_share": op.prop.engine_s / max(r.planning_time_s, 1e-9)}


def ours_run(planner: str, problem, scene_seed: int, seed: int, time_limit: float, cfg_kw: dict) -> dict:
    import dataclasses

    import jax

    from rtcjax.search.problem import any_of, solved, time_limit as limit

    if planner == "rrt":
        from rtcjax.search import rrt as mod

        cfg_cls = mod.RRTConfig
    else:
        from rtcjax.search import kpiece as mod

        cfg_cls = mod.KPIECEConfig
    fields = {f.name for f in dataclasses.fields(cfg_cls)}
    cfg = cfg_cls(**{k: v for k, v in cfg_kw.items() if k in fields})
    problem.propagator.count = 0
    r = mod.plan(problem, cfg, jax.random.PRNGKey(run_seed(scene_seed, seed)), any_of(limit(time_limit), solved()))
    return {"planner": planner, "scene": scene_seed, "seed": seed, "solved": bool(r.solved), "failure": r.failure,
            "planning_time_s": float(r.planning_time_s), "propagations": int(r.propagations),
            "propagations_per_s": r.propagations / max(r.planning_time_s, 1e-9), "tree_size": int(r.tree_size),
            "iterations": int(r.iterations), "goal_distance": float(r.goal_distance), "solution_length": int(len(r.controls))}


def summarise(rows: list[dict], planners: list[str]) -> list[dict]:
    out = []
    for p in planners:
        rs = [r for r in rows if r["planner"] == p]
        if not rs:
            continue
        ok = [r for r in rs if r["solved"]]
        out.append({
            "planner": p, "runs": len(rs), "solved": len(ok), "success": len(ok) / len(rs),
            "median_time_to_solution_s": float(np.median([r["planning_time_s"] for r in ok])) if ok else None,
            "propagations_per_s": float(np.mean([r["propagations_per_s"] for r in rs])),
            "median_tree_size": float(np.median([r["tree_size"] for r in rs])),
        })
    return out


def table(summary: list[dict], meta: dict) -> str:
    lines = [
        f"Chapter-3 reach, preset {meta['preset']}, scenes {meta['scenes']}, run seeds {meta['seeds']}, time limit "
        f"{meta['time_limit']} s; batched planners on {meta['backend']}, B = {meta['batch']}, m = {meta['m']}, "
        f"capacity {meta['capacity']}; OMPL in {meta['workers']} worker process(es).",
        f"Hardware: {meta['hardware']}.",
        "",
        "| planner | solved | success | median time to first solution (s) | propagations/s (per run) | median tree size |",
        "|---|---|---|---|---|---|",
    ]
    for s in summary:
        t = "–" if s["median_time_to_solution_s"] is None else f"{s['median_time_to_solution_s']:.2f}"
        lines.append(f"| {s['planner']} | {s['solved']}/{s['runs']} | {100 * s['success']:.0f} % | {t} | "
                     f"{s['propagations_per_s']:.0f} | {s['median_tree_size']:.0f} |")
    if meta.get("skipped_after_deadline"):
        lines += ["", f"{meta['skipped_after_deadline']} batched run(s) not started: the --deadline was near."]
    if meta.get("ompl_aggregate_propagations_per_s"):
        lines += ["", f"OMPL on {meta['ompl_concurrent']} processes at once: {meta['ompl_aggregate_propagations_per_s']:.0f} "
                      f"propagations/s (mean per-run rate × {meta['ompl_concurrent']}); Σ propagations / the phase's wall "
                      f"time, start-up included: {meta['ompl_phase_propagations_per_s']:.0f}/s over {meta['ompl_phase_s']:.0f} s."]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="ch3")
    ap.add_argument("--scenes", default="0-2", help="scene seeds, e.g. 0-9 or 0,3,5")
    ap.add_argument("--seeds", default="0", help="run seeds per scene")
    ap.add_argument("--time-limit", type=float, default=30.0, help="s per planning run")
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--backend", default="native", help="the batched planners' backend: " + ", ".join(BACKENDS))
    ap.add_argument("--batch", type=int, default=64, help="B: nodes expanded per propagation call")
    ap.add_argument("--m", type=int, default=1, help="controls tried per RRT node (OMPL's RRT in Python: 1)")
    ap.add_argument("--capacity", type=int, default=8192, help="tree slots of the batched planners")
    ap.add_argument("--goal-bias", type=float, default=0.1, help="RRT goal bias (both sides; thesis: 0.1 reaching)")
    ap.add_argument("--workers", type=int, default=1, help="OMPL processes at once (the host's cores: all of them)")
    ap.add_argument("--deadline", type=float, default=float("inf"),
                    help="s of wall time after which no further batched run starts (what ran is kept)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--md", type=Path, default=None)
    a = ap.parse_args(argv)

    def bad(msg: str) -> int:
        print(f"rtc: error: {msg}", file=sys.stderr)
        return 2

    from rtcjax.scene.random import PRESETS

    try:
        scenes, seeds = parse_ints(a.scenes), parse_ints(a.seeds)
    except ValueError as e:
        return bad(f"--scenes/--seeds: {e}")
    planners = [p.strip() for p in a.planners.split(",") if p.strip()]
    if not planners or any(p not in PLANNERS for p in planners):
        return bad(f"--planners: choose from {', '.join(PLANNERS)}, got {a.planners!r}")
    if a.preset not in PRESETS:
        return bad(f"--preset: choose from {', '.join(PRESETS)}, got {a.preset!r}")
    if a.backend not in BACKENDS:
        return bad(f"--backend: choose from {', '.join(BACKENDS)}, got {a.backend!r}")
    if not (a.time_limit > 0 and np.isfinite(a.time_limit)):
        return bad(f"--time-limit must be a positive number of seconds, got {a.time_limit}")
    if a.batch < 1 or a.m < 1 or a.workers < 1 or a.capacity <= a.batch * a.m:
        return bad("--batch, --m and --workers must be at least 1 and --capacity above batch·m")
    if not 0.0 <= a.goal_bias <= 1.0:
        return bad(f"--goal-bias must be in [0, 1], got {a.goal_bias}")
    from ompl_peer import ompl_available

    if any(p in OMPL_PLANNERS for p in planners) and not ompl_available():
        print("rtc: error: the OMPL planners need the 'ompl' package (pip install '.[peer]')", file=sys.stderr)
        return 3

    from rtcjax.sweep.results import hardware_line

    meta = {"preset": a.preset, "scenes": a.scenes, "seeds": a.seeds, "time_limit": a.time_limit, "backend": a.backend,
            "batch": a.batch, "m": a.m, "capacity": a.capacity, "goal_bias": a.goal_bias, "workers": a.workers,
            "hardware": hardware_line(), "cpu_count": os.cpu_count()}
    rows: list[dict] = []
    t_start = time.perf_counter()

    def show(r: dict) -> None:
        rows.append(r)
        print(f"{r['planner']:12s} scene {r['scene']} seed {r['seed']}: solved {r['solved']} in "
              f"{r['planning_time_s']:.1f} s, {r['propagations']} propagations ({r['propagations_per_s']:.0f}/s), "
              f"tree {r['tree_size']}", flush=True)

    cfg_kw = {"batch": a.batch, "m": a.m, "capacity": a.capacity, "goal_bias": a.goal_bias}
    ompl_ps, ours = [p for p in planners if p in OMPL_PLANNERS], [p for p in planners if p in OURS]
    problems: dict[int, object] = {}

    def run_ours(sc: int, sd: int) -> None:
        for p in ours:
            if time.perf_counter() - t_start + a.time_limit > a.deadline:
                meta["skipped_after_deadline"] = meta.get("skipped_after_deadline", 0) + 1
                continue
            if sc not in problems:
                problems.clear()
                problems[sc] = make_problem(a.preset, sc, a.backend)
            # KPIECE: OMPL's KPIECE1 defaults, which the bindings cannot change (goal bias 0.05, border 0.8)
            kw = dict(cfg_kw) if p == "rrt" else {**cfg_kw, "goal_bias": 0.05, "border_fraction": 0.8}
            show(ours_run(p, problems[sc], sc, sd, a.time_limit, kw))

    groups = [(sc, sd) for sc in scenes for sd in seeds]
    with mp.get_context("spawn").Pool(a.workers, _ompl_worker_init, maxtasksperchild=1) as pool:
        if a.workers == 1:
            # one core's worth of OMPL: alternate the two sides run by run, so a shared CPU's load falls on both
            meta["order"] = "interleaved"
            for sc, sd in groups:
                for r in pool.imap(ompl_run, [(p, a.preset, sc, sd, a.time_limit, a.goal_bias) for p in ompl_ps]):
                    show(r)
                run_ours(sc, sd)
        else:
            # OMPL on all the workers at once (its all-core throughput), then the batched planners
            meta["order"] = "phases"
            jobs = [(p, a.preset, sc, sd, a.time_limit, a.goal_bias) for sc, sd in groups for p in ompl_ps]
            t0 = time.perf_counter()
            for r in pool.imap(ompl_run, jobs):
                show(r)
            if jobs:
                om = [r for r in rows if r["planner"] in OMPL_PLANNERS]
                meta["ompl_phase_s"] = time.perf_counter() - t0
                meta["ompl_concurrent"] = min(a.workers, len(jobs))
                # the mean per-run rate while `concurrent` runs shared the host, times `concurrent`; the phase's
                # Σ propagations / wall time also counts each worker's start-up (imports, model, compiles)
                meta["ompl_aggregate_propagations_per_s"] = float(np.mean([r["propagations_per_s"] for r in om])) * \
                    meta["ompl_concurrent"]
                meta["ompl_phase_propagations_per_s"] = sum(r["propagations"] for r in om) / meta["ompl_phase_s"]
            for sc, sd in groups:
                run_ours(sc, sd)

    summary = summarise(rows, planners)
    md = table(summary, meta)
    print()
    print(md)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"meta": meta, "summary": summary, "runs": rows}, indent=1))
    if a.md:
        a.md.parent.mkdir(parents=True, exist_ok=True)
        a.md.write_text(md + "\n")
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)   # skips nanobind's leak report at interpreter exit (ompl_peer's notes)
