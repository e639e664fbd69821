"""Diagnosis for results/ch5_fleet_R1000.md (Session 40, 2-core CPU), not a library feature: the 24 `ch5` orders
(seed 500) where the H200's PGF and OR-HITL runs differed (chosen.json: the 18 whose success differed, then 6 that
differed without help), as one fleet of 24 robots on `native` (bit-identical by test), with one simulated operator
patched to a median response of 1e5 s: the first robot it takes waits out its order, and every other request stays
queued, as with one operator for 1 000 robots. --plan-while-queued, 30 s orders, 0.2 s planning clock.

    python results/ch5_fleet_R1000_native_diag/never_answered.py /tmp/r24 pgf,or-hitl-adaptive,autonomous
    python results/ch5_fleet_R1000_native_diag/compare.py /tmp/r24 pgf,or-hitl-adaptive,autonomous

orders_0_23/: the same with orders 0–23 (unselected) in place of chosen.json's: CH = list(range(24)).
"""
import dataclasses, json, os, sys, time
from pathlib import Path
os.environ["RTC_BUILD_PROCS"] = "0"
import rtcjax.human.simulated as hs
import rtcjax.fleet.warehouse as W

@dataclasses.dataclass
class Never(hs.SimulatedOperator):
    median_s: float = 1e5
hs.SimulatedOperator = Never
CH = json.load(open(Path(__file__).with_name("chosen.json")))
orig = W.order_scene
W.order_scene = lambda preset, seed, i: orig(preset, seed, CH[i])
R = len(CH); out = Path(sys.argv[1])
for pl in sys.argv[2].split(","):
    cfg = W.WarehouseConfig(robots=R, orders=R, preset="ch5", seed=500, planner=pl, operators=1, time_limit=30.0,
                          backend="native", planning_clock_s=0.2, plan_while_queued=True,
                          predictor=str(Path(__file__).parents[1] / "ch5_predictor_gpu" / "ckpt") if pl == "pgf" else None)
    t = time.perf_counter()
    s = W.run_warehouse(cfg, out / pl)
    print(pl, s["successes"], s["orders"], s.get("failures"), f"{time.perf_counter()-t:.0f} s", flush=True)
