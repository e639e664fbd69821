#!/usr/bin/env python3
"""Does a world that differs from the planner's model make native's tail as long as mjx-warp's? (issue 10 §3; numbers, not a test)

Session 42's R = 1 024 fleet (`results/gpu_s42/plan_fleet_*.json`): 18 `ch4` scenes needed ≥ 20 iterations on
mjx-warp alone and 5 on native alone. On `native` the planner's model and the World are the same float64
MuJoCo C model, so with ``world_noise = 0`` a plan holds in the World to the last bit: the native fleet plans
with a perfect model. mjx-warp plans on float32 Warp physics and executes in that same World, so its plans
meet a (tiny) model error at every knot. This study gives the native planner the same kind of error and
counts its tail again: the same scenes and order ids, planned on `native`, executed in a World that is

* ``exact``: the planner's model (the fleet benchmark's setting);
* ``noise=S``: the thesis's velocity noise with std S m/s (thesis: 0.02), drawn per knot;
* ``mass=F``: every movable object's mass scaled by F.

Planning time is a simulated clock (``--clock`` s per batched call, `rtcjax.fleet.warehouse.call_clock`), so the
numbers depend on the seeds only, not on this machine's load; each robot stops after ``--max-iterations``.

Session 43 (2-core CPU; `benchmarks/cpu_tail_mismatch.md`): every World error but a 0.1 % mass error lengthens
native's tail (19 → 24–47 of 256), but with new robots, not the GPU's; across planner seeds native's tail over all
1 024 scenes is 16–21 robots, of which two seeds share 2–5, against mjx-warp's 32: a higher rate, not a set of scenes.

Printed: a table per condition (solved, execution failures, robots with ≥ 20 iterations, of them the GPU-only
and native-only tail scenes of Session 42), and the hardware.

  python benchmarks/tail_mismatch.py --conditions exact,noise=0.001,mass=1.001 [--control 219] [--json out.json]
  python benchmarks/tail_mismatch.py --range 512-1023 --conditions exact --seed 1    # another planner seed, unselected scenes
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GPU = ROOT / "results" / "gpu_s42"


def tails(min_iter: int = 20):
    """(gpu_only, native_only, both, native per-robot by seed, warp per-robot by seed) of Session 42's fleets."""
    nat = {p["seed"]: p for p in json.loads((GPU / "plan_fleet_native.json").read_text())["rows"][0]["per_robot"]}
    wrp = {p["seed"]: p for p in json.loads((GPU / "plan_fleet_mjx-warp.json").read_text())["rows"][0]["per_robot"]}
    slow = lambda p: p["iterations"] >= min_iter or not p["success"]   # noqa: E731
    g = sorted(s for s in nat if slow(wrp[s]) and not slow(nat[s]))
    n = sorted(s for s in nat if slow(nat[s]) and not slow(wrp[s]))
    b = sorted(s for s in nat if slow(nat[s]) and slow(wrp[s]))
    return g, n, b, nat, wrp


def parse(cond: str):
    from rtcjax.dynamics.world import Mismatch

    if cond == "exact":
        return 0.0, None
    key, _, val = cond.partition("=")
    if key == "noise":
        return float(val), None
    if key == "mass":
        return 0.0, Mismatch(mass_scale=float(val))
    if key == "friction":
        return 0.0, Mismatch(friction_scale=float(val))
    raise SystemExit(f"unknown condition {cond!r} (exact, noise=S, mass=F, friction=F)")


def seeds_table(folder: Path) -> int:
    """The R = 1 024 tail by planner seed: Session 42's native and mjx-warp fleets (seed 0) and the native
    ``--range`` runs of other seeds in ``folder`` that together cover seeds 0 … 1 023; how many tail robots each
    pair of runs shares."""
    import re

    _, _, _, nat, wrp = tails()
    runs = {"native, seed 0 (Session 42, 16-core host)": nat, "mjx-warp, seed 0 (Session 42, H200)": wrp}
    found: dict[int, dict] = {}
    for f in sorted(folder.glob("seed*_*-*.json")):
        m = re.fullmatch(r"seed(\d+)_(\d+)-(\d+)\.json", f.name)
        if m:
            per = json.loads(f.read_text())["conditions"]["exact"]["per_robot"]
            found.setdefault(int(m[1]), {}).update({int(k): v for k, v in per.items()})
    for sd, per in sorted(found.items()):
        if set(per) == set(nat):
            runs[f"native, seed {sd} (this CPU, exact World)"] = per
    slow = {k: {s for s, p in d.items() if p["iterations"] >= 20 or not p["success"]} for k, d in runs.items()}
    print("| planner run | solved | ≥ 20 iterations or failed | ≥ 10 iterations or failed | tail shared with: "
          + " / ".join(f"#{i + 1}" for i in range(len(runs))) + " |")
    print("|---|---:|---:|---:|---|")
    for i, (k, d) in enumerate(runs.items()):
        ten = sum(p["iterations"] >= 10 or not p["success"] for p in d.values())
        print(f"| #{i + 1} {k} | {sum(p['success'] for p in d.values())}/{len(d)} | {len(slow[k])} | {ten} | "
              + " / ".join(str(len(slow[k] & slow[j])) for j in runs) + " |")
    return 0


def _p(p: float) -> str:
    return f"{p:.3f}" if p >= 0.001 else "< 0.001"


def compare(specs: list[str]) -> int:
    """Planner variants side by side: ``LABEL=FILE`` (a ``--json`` output), the first the reference. For every World
    condition the files share: per variant the robots solved, failed, with ≥ 20 iterations or failed, the iterations
    and restarts in all, and against the reference, robot by robot on the same scenes, the orders only one solved
    (exact McNemar p). Conditions are pooled in a last row per variant."""
    from rtcjax.sweep.results import exact_mcnemar

    runs = []
    for spec in specs:
        label, eq, path = spec.partition("=")
        if not eq:
            raise SystemExit(f"--compare: {spec!r} is not LABEL=FILE")
        runs.append((label, json.loads(Path(path).read_text())["conditions"]))
    print("| World | variant | solved | failed | ≥ 20 iterations or failed | iterations | restarts | only it : only the "
          "reference solved (p) |")
    print("|---|---|---:|---:|---:|---:|---:|---|")
    ref_label, ref = runs[0]
    pooled: dict[str, list] = {label: [0, 0, 0, 0, 0, 0, 0, 0] for label, _ in runs}
    counted = {label: True for label, _ in runs}   # every condition recorded restarts
    for cond in ref:
        for label, conds in runs:
            if cond not in conds:
                continue
            per, base = conds[cond]["per_robot"], ref[cond]["per_robot"]
            if set(per) != set(base):
                raise SystemExit(f"--compare: {label} and {ref_label} planned other scenes in {cond}")
            solved = sum(p["success"] for p in per.values())
            slow = sum(p["iterations"] >= 20 or not p["success"] for p in per.values())
            its, rst = sum(p["iterations"] for p in per.values()), sum(p.get("restarts", 0) for p in per.values())
            rst_cell = str(rst) if all("restarts" in p for p in per.values()) else "—"   # Session 43's first runs
            only = sum(per[k]["success"] and not base[k]["success"] for k in per)
            only_ref = sum(base[k]["success"] and not per[k]["success"] for k in per)
            for i, v in enumerate((len(per), solved, len(per) - solved, slow, its, rst, only, only_ref)):
                pooled[label][i] += v
            counted[label] &= rst_cell != "—"
            vs = "—" if label == ref_label else f"{only} : {only_ref} ({_p(exact_mcnemar(only, only_ref))})"
            print(f"| {cond} | {label} | {solved}/{len(per)} | {len(per) - solved} | {slow} | {its} | {rst_cell} | {vs} |")
    for label, (n, solved, failed, slow, its, rst, only, only_ref) in pooled.items():
        vs = "—" if label == ref_label else f"{only} : {only_ref} ({_p(exact_mcnemar(only, only_ref))})"
        print(f"| all | {label} | {solved}/{n} | {failed} | {slow} | {its} | {rst if counted[label] else '—'} | {vs} |")
    return 0


def main() -> int:
    from rtcjax.bench.rollout import hardware
    from rtcjax.fleet.solve import solve_fleet
    from rtcjax.fleet.warehouse import call_clock
    from rtcjax.optim.planners import load, parse_settings
    from rtcjax.scene.random import random_scene

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--conditions", default="exact,noise=0.001,mass=1.001")
    ap.add_argument("--control", type=int, default=219, help="tail-free scenes added (the lowest seeds not in a tail)")
    ap.add_argument("--range", default=None, metavar="A-B",
                    help="instead: every ch4 seed A … B (unselected), e.g. to count the tail of another planner seed")
    ap.add_argument("--max-iterations", type=int, default=100)
    ap.add_argument("--clock", type=float, default=0.2, help="simulated s per batched planning call")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a planner setting beyond the autonomous defaults (repeatable; e.g. restart_growth=1.5)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--seeds-table", type=Path, default=None, metavar="DIR",
                    help="print the tail of every planner seed from DIR's seed<S>_<A>-<B>.json (--range runs) beside "
                         "Session 42's fleets, and stop")
    ap.add_argument("--compare", nargs="+", default=None, metavar="LABEL=FILE",
                    help="print planner variants' --json results side by side, the first the reference, and stop")
    a = ap.parse_args()
    if a.seeds_table:
        return seeds_table(a.seeds_table)
    if a.compare:
        return compare(a.compare)

    g, n, b, nat, wrp = tails()
    tail = set(g) | set(n) | set(b)
    if a.range:
        lo, _, hi = a.range.partition("-")
        seeds = list(range(int(lo), int(hi) + 1))
        control = [s for s in seeds if s not in tail]
    else:
        control = [s for s in sorted(nat) if s not in tail][: a.control]
        seeds = sorted(tail | set(control))
    scenes = [random_scene("ch4", s) for s in seeds]
    settings = parse_settings(a.set)
    cfg = load("autonomous", {**settings, "time_limit": a.time_limit, "max_iterations": a.max_iterations})
    g, n, b = ([x for x in group if x in seeds] for group in (g, n, b))
    print(f"{len(seeds)} ch4 scenes: {len(g)} GPU-only tail, {len(n)} native-only tail, {len(b)} both, "
          f"{len(control)} {'others' if a.range else 'control'} (no tail on either); planner seed {a.seed}; native planner, {a.max_iterations} iterations at most, "
          f"{a.clock} s a planning call (simulated clock), {a.time_limit} s limit"
          + "".join(f", {k}={v}" for k, v in settings.items()), flush=True)

    out: dict = {"settings": settings, "seeds": seeds, "gpu_only": g, "native_only": n, "both": b, "conditions": {}}
    for cond in a.conditions.split(","):
        noise, mm = parse(cond)
        t = time.perf_counter()
        res = solve_fleet(scenes, cfg, backend="native", seed=a.seed, world_noise=noise, mismatch=mm,
                          clock=call_clock(a.clock))
        wall = time.perf_counter() - t
        per = {s: {"success": bool(r.success), "failure": r.failure, "iterations": int(r.iterations),
                   "restarts": int(r.restarts), "replans": int(r.replanning_iterations)} for s, r in zip(seeds, res)}
        out["conditions"][cond] = {"per_robot": per, "wall_s": wall}
        print(f"  {cond}: {wall:.0f} s", flush=True)

    slow = lambda p: p["iterations"] >= 20 or not p["success"]   # noqa: E731
    print("\n| world | solved | execution failures | ≥ 20 iterations or failed | of GPU-only tail | of native-only tail | "
          "of both | of the others | same iterations as Session 42's native (planner seed 0) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for label, per in [("Session 42 native (16-core host)", {s: nat[s] for s in seeds}),
                       ("Session 42 mjx-warp (H200)", {s: wrp[s] for s in seeds})] + \
            [(f"native, {c}", v["per_robot"]) for c, v in out["conditions"].items()]:
        sl = {s for s, p in per.items() if slow(p)}
        same = sum(per[s]["iterations"] == nat[s]["iterations"] for s in seeds)
        print(f"| {label} | {sum(p['success'] for p in per.values())}/{len(seeds)} | "
              f"{sum(p['failure'] == 'execution' for p in per.values())} | {len(sl)} | {len(sl & set(g))}/{len(g)} | "
              f"{len(sl & set(n))}/{len(n)} | {len(sl & set(b))}/{len(b)} | {len(sl & set(control))}/{len(control)} | "
              f"{same}/{len(seeds)} |")
    hw = out["hardware"] = hardware()
    print(f"\nhardware: {hw['cpu']} ({hw['cores']} cores); mujoco {hw['mujoco']}")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
