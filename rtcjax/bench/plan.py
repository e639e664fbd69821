"""Fleet planning throughput: R problems solved as one fleet beside the same R solved one at a time.

For each fleet size R, random ``ch4`` scenes (seeds 0 … R−1) are planned and
executed with the autonomous planner, twice in the same run:

* ``fleet`` — `solve_fleet` over all R: one batched call per iteration;
* ``one-at-a-time`` — `solve` of each scene in turn (the one-robot loop) on
  the same backend and one device, the baseline; for large R on the first ``baseline_max``
  scenes only (its rate, problems solved per wall second, is what compares).

Both are timed as wall seconds of the whole run after a warm-up that
compiles every program of that shape (JIT compiles are not counted). Numbers:
problems solved, solved per wall second, median planning time per problem
(wall, as each robot is charged), rollouts simulated per wall second, the share of the wall time spent
inside the batched rollout calls (the rest is the host's: executing knots in the Worlds, bookkeeping, transfers),
the set-up inside the fleet's wall (its models, their placement on the device and its worlds, before the first step),
and the worlds a call holds on average, real and as stepped (a GPU call is padded to its bucket). A fleet row
also gives the wall seconds (from the fleet's start, set-up included) by which 50, 90, 99 and 100 % of its robots
had finished, solved or not: a fleet's wall is its slowest robot's, and a robot that does not solve runs to its
time limit, so these show how much of the wall is the tail.
"""

from __future__ import annotations

import json
import os
import statistics
import time
from dataclasses import asdict, dataclass
from typing import Callable

from ..optim.planners import load
from ..fleet.solve import solve, solve_fleet
from ..scene.random import random_scene


@dataclass
class PlanRow:
    robots: int
    backend: str
    mode: str                 # "fleet" | "one-at-a-time"
    solved: int
    wall_s: float
    solved_per_s: float
    median_planning_s: float
    rollouts_per_s: float
    speedup: float | None     # fleet solved/s over one-at-a-time's (fleet rows)
    devices: int = 1          # local devices the fleet's robots were split over (the baseline: always 1)
    in_calls: float | None = None  # share of wall_s inside the batched rollout calls
    worlds_per_call: float | None = None   # real worlds (rollouts) a batched call, on average
    run_per_call: float | None = None      # worlds a call stepped, padding to its bucket included
    setup_s: float | None = None           # of wall_s: building the fleet before its first step (models, worlds)
    done_by_s: dict | None = None          # fleet rows: {"50": s, "90": s, "99": s, "100": s}, robots finished by then
    per_robot: list | None = None          # fleet rows, JSON only: each robot's scene seed, outcome and finish (s)
    world_noise: float = 0.0               # the Worlds' velocity-noise std (m/s); 0: a World is the planner's model
    seed: int = 0                          # the planners' (and the world noise's) seed; problem r is ch4 seed r
    settings: dict | None = None           # planner settings beyond the autonomous defaults (`rtc bench plan --set`)


def _timed(fn) -> tuple[float, object]:
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def run(robots=(1, 4, 16), backend: str = "native", time_limit: float = 60.0, preset: str = "ch4", seed: int = 0,
        baseline: bool = True, log: Callable[[str], None] = print, on_row: Callable | None = None,
        baseline_max: int | None = None, devices: int = 1, progress: bool = False, world_noise: float = 0.0,
        settings: dict | None = None) -> list[PlanRow]:
    """The rows of every fleet size (and its baseline); ``progress``: a bar of robots done on stderr per fleet.

    ``world_noise`` (m/s): the Worlds' velocity noise. With 0 a World steps the planner's own model, so on
    ``native`` a plan holds in it exactly, while a JAX backend's plans (float32) meet a small model error at
    every knot; a noisy World gives every backend a model error (benchmarks/RESULTS.md, Session 43)."""
    settings = dict(settings or {})   # e.g. restart_growth (`PlannerConfig`); the same for fleets and baselines
    cfg = load("autonomous", {**settings, "time_limit": time_limit})
    warm = load("autonomous", {**settings, "time_limit": time_limit, "max_iterations": 1})
    same = dict(backend=backend, seed=seed, world_noise=world_noise)   # every solve of the run: fleets, baselines, warm-ups
    rows: list[PlanRow] = []
    for R in robots:
        scenes = [random_scene(preset, s) for s in range(R)]
        solve_fleet(scenes, warm, devices=devices, **same)                 # compile this shape
        stats: dict = {}
        bar = _bar(progress, R, f"R={R} fleet")
        ends: dict[int, float] = {}   # robot → wall s from the fleet's start at which it finished

        def finished(robot, result, bar=bar):
            ends[int(robot)] = time.perf_counter() - t0
            if bar is not None:
                bar(robot, result)

        t0 = time.perf_counter()
        wall, res = _timed(lambda: solve_fleet(scenes, cfg, stats=stats, devices=devices, on_finish=finished, **same))
        fleet = _row(R, backend, "fleet", res, wall, stats["rollouts"], stats.get("call_s"), stats.get("calls"),
                     stats.get("worlds_run"))
        fleet.devices, fleet.setup_s, fleet.done_by_s = devices, stats.get("setup_s"), done_by(list(ends.values()), R)
        fleet.world_noise, fleet.seed, fleet.settings = world_noise, seed, settings or None
        # robot r plans the scene of seed r: which scenes make the tail, to rerun them alone or on another backend
        # replans: plans found anew after part of an earlier one ran (its rest no longer held in the World)
        fleet.per_robot = [{"seed": r, "success": bool(x.success), "failure": x.failure, "iterations": int(x.iterations),
                            "restarts": int(x.restarts), "replans": int(x.replanning_iterations),
                            "planning_time_s": float(x.planning_time_s), "execution_time_s": float(x.execution_time_s),
                            "done_s": ends.get(r)} for r, x in enumerate(res)]
        rows.append(fleet)
        log(f"R={R:5d} {backend:8s} fleet          {fleet.solved}/{R} solved in {wall:7.2f} s"
            + (f" (world noise {world_noise:g} m/s)" if world_noise else "")
            + (f" ({', '.join(f'{k}={v}' for k, v in settings.items())})" if settings else "")
            + f" ({stats.get('steps', 0)} fleet steps, {stats['rollouts']:,} rollouts, {stats.get('call_s', 0):.2f} s in calls,"
            f" {stats.get('setup_s', 0):.2f} s set-up)")
        if on_row is not None and baseline:   # a run killed during the baseline keeps the fleet's row
            on_row(rows)
        if baseline:
            solve(scenes[0], warm, **same)                 # compile the one-robot shape
            one_stats: dict = {"rollouts": 0, "call_s": 0.0, "calls": 0, "worlds_run": 0}

            subset = scenes[: baseline_max or R]

            def one_by_one():
                out = []
                for s in subset:
                    st: dict = {}
                    out.append(solve_fleet([s], cfg, stats=st, **same)[0])
                    one_stats["rollouts"] += st["rollouts"]
                    for k in ("call_s", "calls", "worlds_run"):
                        one_stats[k] += st[k]
                return out

            w1, res1 = _timed(one_by_one)
            single = _row(len(subset), backend, "one-at-a-time", res1, w1, one_stats["rollouts"], one_stats["call_s"],
                          one_stats["calls"], one_stats["worlds_run"])
            single.world_noise, single.seed, single.settings = world_noise, seed, settings or None
            fleet.speedup = fleet.solved_per_s / single.solved_per_s if single.solved_per_s > 0 else None
            rows.append(single)
            log(f"R={R:5d} {backend:8s} one-at-a-time  {single.solved}/{len(subset)} solved in {w1:7.2f} s")
        if on_row is not None:
            on_row(rows)
    return rows


def done_by(ends: list[float], total: int, shares=(50, 90, 99, 100)) -> dict | None:
    """{"50": s, …}: the wall second by which that percentage of ``total`` robots had finished (``ends``: each
    robot's finish, s); None for a share not reached (a robot that never reported)."""
    ends = sorted(ends)
    if not total:
        return None
    return {str(p): (ends[k - 1] if (k := max(1, -(-p * total // 100))) <= len(ends) else None) for p in shares}


def _bar(on: bool, total: int, desc: str):
    """An ``on_finish`` callback that moves a tqdm bar of robots done (stderr), or None when ``on`` is false."""
    if not on:
        return None
    import sys

    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="robot", file=sys.stderr)

    def done(robot, result):
        bar.update(1)
        if bar.n >= total:
            bar.close()
    return done


def _row(R, backend, mode, results, wall, rollouts, call_s=None, calls=None, worlds_run=None) -> PlanRow:
    solved = sum(bool(r.success) for r in results)
    def per(n):   # per batched call (None when not counted)
        return None if not calls or n is None else n / calls

    return PlanRow(R, backend, mode, solved, wall, solved / wall, statistics.median(r.planning_time_s for r in results),
                   rollouts / wall, None, in_calls=None if call_s is None else call_s / wall,
                   worlds_per_call=per(rollouts), run_per_call=per(worlds_run))


def table(rows: list[PlanRow]) -> str:
    lines = ["| problems | backend | devices | mode | solved | wall s | solved / s | median planning s | rollouts / s | "
             "in calls | set-up s | worlds / call (stepped) | robots done by s (50/90/99/100 %) | fleet ÷ one-at-a-time |",
             "|---:|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
    for r in rows:
        sp = "" if r.speedup is None else f"{r.speedup:.2f}×"
        ic = "" if r.in_calls is None else f"{100 * r.in_calls:.0f} %"
        su = "" if r.setup_s is None else f"{r.setup_s:.2f}"
        wc = "" if r.worlds_per_call is None else f"{r.worlds_per_call:,.0f} ({r.run_per_call:,.0f})"
        db = "" if not r.done_by_s else " / ".join("—" if v is None else f"{v:.1f}" for v in r.done_by_s.values())
        be = r.backend + (f", world noise {r.world_noise:g} m/s" if r.world_noise else "") \
            + "".join(f", {k}={v}" for k, v in (r.settings or {}).items())
        lines.append(f"| {r.robots} | {be} | {r.devices} | {r.mode} | {r.solved}/{r.robots} | {r.wall_s:.2f} | {r.solved_per_s:.2f} | "
                     f"{r.median_planning_s:.3f} | {r.rollouts_per_s:,.0f} | {ic} | {su} | {wc} | {db} | {sp} |")
    return "\n".join(lines)


def write_json(path, rows: list[PlanRow], hw: dict) -> None:
    """Rewrite ``path`` atomically with the rows so far (a killed run keeps its finished rows)."""
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump({"hardware": hw, "rows": [asdict(r) for r in rows]}, f, indent=1)
    os.replace(tmp, path)


__all__ = ["PlanRow", "done_by", "run", "table", "write_json"]
