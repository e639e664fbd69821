"""Diagnosis for results/ch5_fleet_R1000.md (Session 41, 2-core CPU), not a library feature: does OR-HITL's help cost
successes on `ch5` because of the operator's time, or because of the pushes? 24 orders (seed 500) that the H200's
1000:100 OR-HITL run helped (chosen.json: "lost", the first 24 it failed and autonomous solved; "helped", 24 drawn
at random from the 250 it helped), as one fleet of 24 robots with 24 simulated operators (no queue) on `native`,
--plan-while-queued, 30 s orders, 0.2 s planning clock; the operator's median response MEDIAN s (the default 2.5,
or ~0 to take its time away and leave its pushes); a third field caps the human inputs an order gets
(`max_help`, added after the first runs).

    python results/ch5_fleet_R1000_help_diag/answer_time.py OUT lost|helped or-hitl-adaptive:2.5,or-hitl-adaptive:0.001,autonomous:0
    python results/ch5_fleet_R1000_help_diag/answer_time.py OUT lost|helped or-hitl-adaptive:2.5:2
"""
import dataclasses, json, os, sys, time
from pathlib import Path
os.environ["RTC_BUILD_PROCS"] = "0"
import rtcjax.human.simulated as hs
import rtcjax.fleet.warehouse as W

CH = json.load(open(Path(__file__).with_name("chosen.json")))[sys.argv[2]]
orig, base = W.order_scene, hs.SimulatedOperator
W.order_scene = lambda preset, seed, i: orig(preset, seed, CH[i])
R = len(CH); out = Path(sys.argv[1])
for spec in sys.argv[3].split(","):
    pl, median, *cap = spec.split(":")
    hs.SimulatedOperator = dataclasses.make_dataclass("Timed", [("median_s", float, float(median))], bases=(base,))
    cfg = W.WarehouseConfig(robots=R, orders=R, preset="ch5", seed=500, planner=pl, operators=R, time_limit=30.0,
                            backend="native", planning_clock_s=0.2, plan_while_queued=True,
                            max_help=int(cap[0]) if cap else None)
    t = time.perf_counter()
    s = W.run_warehouse(cfg, out / "-".join([pl, median, *cap]))
    print(pl, median, *[f"max_help {c}" for c in cap], s["successes"], s["orders"], {k: v for k, v in s["failures"].items() if v}, "answers", s["requests"],
          f"human {s['human_time_s']:.0f} s", f"{time.perf_counter() - t:.0f} s", flush=True)
