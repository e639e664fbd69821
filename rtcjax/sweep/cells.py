"""One cell of a sweep: a warehouse run or a solve, run into its folder; what every executor calls.

`run_cell` is a plain module-level function of one JSON-able task, so a process pool or a
Ray worker imports it by name. It holds the cell's lock while it runs (an orphaned worker of
a killed driver finishes before a new one starts the cell), returns an existing result
untouched, and otherwise logs its attempt, runs the cell and writes ``result.json``
atomically. A warehouse cell whose run folder an earlier attempt left (a killed worker)
continues it with the warehouse's resume: its finished orders are kept, never run again.
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

from .results import hardware_line
from .store import SCHEMA, RESULT, append_line, lock, read_result, write_atomic

ORDER_FIELDS = ("order", "robot", "success", "failure", "planning_time_s", "human_time_s", "queued_time_s",
                "execution_time_s", "total_time_s", "iterations", "first_help_iteration", "human_inputs")


def task(cell, folder: Path) -> dict:
    """The JSON-able task of ``cell`` (a `spec.Cell`) run into ``folder``."""
    return {"cell": cell.to_json(), "dir": str(folder)}


def run_cell(task: dict) -> dict:
    """Run ``task`` (see `task`) unless it is finished; returns its result (as in result.json)."""
    cell, folder = task["cell"], Path(task["dir"])
    folder.mkdir(parents=True, exist_ok=True)
    held = lock(folder / ".lock", wait=True, busy="")
    try:
        done = read_result(folder)
        if done is not None:
            return done
        attempts = folder / "attempts.jsonl"
        attempt = 1 + (sum(1 for _ in open(attempts)) if attempts.exists() else 0)
        append_line(attempts, {"attempt": attempt, "host": socket.gethostname(), "pid": os.getpid(), "started": time.time()})
        t = time.perf_counter()
        body = _warehouse(cell["config"], folder) if cell["kind"] == "warehouse" else _solve(cell["config"])
        result = {"schema": SCHEMA, "key": cell["key"], "kind": cell["kind"], "label": cell["label"], "config": cell["config"],
                  **body, "attempts": attempt, "wall_s_last_attempt": time.perf_counter() - t, "host": socket.gethostname(),
                  "pid": os.getpid(), "hardware": hardware_line()}
        write_atomic(folder / RESULT, json.dumps(result, indent=1))
        return result
    finally:
        held.close()


def _warehouse(config: dict, folder: Path) -> dict:
    from ..fleet.warehouse import EventLog, WarehouseConfig, run_warehouse

    cfg = WarehouseConfig(**config)
    run = folder / "run"
    summary = run_warehouse(cfg, run, resume=(run / "config.json").exists())
    outs = sorted((e for e in EventLog.read(run / "events.jsonl") if e["type"] == "outcome"), key=lambda e: e["order"])
    return {"summary": summary, "orders": [{k: e.get(k) for k in ORDER_FIELDS} for e in outs]}


def _solve(config: dict) -> dict:
    import hashlib

    from ..fleet.solve import solve
    from ..optim.planners import load
    from ..scene import load as load_scene
    from ..scene.random import random_scene

    if config["scene"] is not None:
        path = Path(config["scene"])
        if hashlib.sha256(path.read_bytes()).hexdigest() != config["scene_sha256"]:
            raise RuntimeError(f"{path} changed since the sweep was specified")
        scene = load_scene(path)
    else:
        scene = random_scene(config["preset"], config["seed"])
    cfg = load(config["planner"], {"time_limit": config["time_limit"], "help_after": config["help_after"]})
    operator = None
    if cfg.policy.answerer == "operator":
        from ..human.simulated import SimulatedOperator

        operator = SimulatedOperator(seed=config["seed"], backend="native")
    r = solve(scene, cfg, backend=config["backend"], seed=config["seed"], world_noise=config["world_noise"],
              world_real=config["world"], operator=operator)
    d = r.to_json()
    d.pop("controls")
    return {"solve": d, "orders": [{"order": 0, "robot": 0, **{k: d.get(k) for k in ORDER_FIELDS[2:]}}]}


__all__ = ["run_cell", "task", "ORDER_FIELDS"]
