"""Diagnosis for results/ch5_fleet_R1000.md (Session 41), not a library feature: is PGF's edge over autonomous at
1 000 robots (41:20 orders solved by one only) its schedule of restarts? The autonomous cell again, with
``restart_patience`` (local minima in a row before a restart; default 4) set to PATIENCE: 1 000 robots, 1 000 `ch5`
orders (seed 500) of 30 s, 0.2 s planning clock, BACKEND, for at most PART_S s of wall time (a part; `complete`
says whether it finished). Writes OUT/summary.json and OUT/outcomes.jsonl
(Session 41 ran it without the main guard: each spawned order builder re-ran the script and stopped at the run
folder's lock, so the orders were built in the main process instead; the run itself is unaffected).

    python results/ch5_restart_diag/patience.py OUT PATIENCE [BACKEND [PART_S [ROBOTS]]]
"""
import json, sys, time
from pathlib import Path
import rtcjax.fleet.warehouse as W



def main() -> None:
    out, patience = Path(sys.argv[1]), int(sys.argv[2])
    backend = sys.argv[3] if len(sys.argv) > 3 else "mjx-warp"
    part_s = float(sys.argv[4]) if len(sys.argv) > 4 else None
    R = int(sys.argv[5]) if len(sys.argv) > 5 else 1000
    cfg = W.WarehouseConfig(robots=R, orders=R, preset="ch5", seed=500, planner="autonomous", operators=1, time_limit=30.0,
                            backend=backend, planning_clock_s=0.2)
    t = time.perf_counter()
    run = out / f"autonomous-p{patience}"
    s = W.run_warehouse(cfg, run, resume=(run / "config.json").exists(), part_s=part_s,
                        planner_settings={"restart_patience": patience})
    outs = [e for e in W.EventLog.read(run / "events.jsonl") if e["type"] == "outcome"]
    (out / "outcomes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in outs))
    (out / "summary.json").write_text(json.dumps(s, indent=1, default=str))
    print("patience", patience, s["successes"], "/", s["orders"], "complete", s.get("complete"),
          {k: v for k, v in s["failures"].items() if v}, "restarts", sum(e["restarts"] for e in outs),
          f"{time.perf_counter() - t:.0f} s", flush=True)


if __name__ == "__main__":   # the order builders are spawned processes: they import this file, not run it
    main()
