"""The warehouse: robots take order after order, operators are booked in simulated time, kills resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model, rollout
from rtcjax.fleet.solve import WALL_PARTS, FleetRun, OperatorPool, fcfs
from rtcjax.fleet.report import phase_spans
from rtcjax.fleet.warehouse import (EventLog, WarehouseConfig, WarehouseError, order_scene, resume_slots, rohe,
                                    run_warehouse)
from rtcjax.human.simulated import SimulatedOperator
from rtcjax.optim import initial
from rtcjax.optim.phases import FAILURES
from rtcjax.optim.requests import final_attempts, request_endings
from rtcjax.optim.planners import load
from rtcjax.scene.random import random_scene
from tests.optim.test_planner import WALLED, ticking
from tests.test_cli import rtc

CFG = WarehouseConfig(robots=3, orders=6, preset="ch4", seed=3, planner="or-hitl-adaptive", backend="native")


def test_operator_pool_books_a_known_timeline():
    pool = OperatorPool(1)
    assert pool.serve(0.0, 5.0, robot=0) == 0.0          # free: served at once
    assert pool.serve(1.0, 5.0, robot=1) == 4.0          # queued until 5 s
    assert pool.serve(20.0, 2.0, robot=2) == 0.0         # free again by then
    assert pool.busy == [(0, 0.0, 5.0, 0), (0, 5.0, 10.0, 1), (0, 20.0, 22.0, 2)]
    two = OperatorPool(2)
    assert [two.serve(0.0, 5.0, r) for r in range(3)] == [0.0, 0.0, 5.0]
    assert fcfs([(4, 2.0, 9.0), (1, 3.5, 0.0), (2, 0.5, 1.0)]) == [2, 4, 1]
    with pytest.raises(ValueError):
        OperatorPool(0)


def test_a_request_still_queued_at_its_robots_time_limit_expires_unbooked():
    pool = OperatorPool(1)
    assert pool.serve_within(0.0, 5.0, robot=0, left=30.0) == (0.0, 5.0)
    assert pool.serve_within(1.0, 5.0, robot=1, left=3.0) == (3.0, 0.0)     # the operator is busy to 5 s: expired
    assert pool.serve_within(2.0, 5.0, robot=2, left=6.0) == (3.0, 3.0)     # helped from 5 s, cut at its limit (8 s)
    assert pool.busy == [(0, 0.0, 5.0, 0), (0, 5.0, 8.0, 2)]                # robot 1 cost the operator nothing


def test_in_a_fleet_no_order_outlasts_its_limit_waiting_for_a_busy_operator():
    # four walled-in robots get stuck together; one simulated operator (≈ 2.5 s an answer) cannot serve them all
    # within their 4 s: the late ones fail at their limit, unbooked, instead of being helped after it
    limit = 4.0
    cfg = load("or-hitl-adaptive", {"time_limit": limit, "ask_min_iterations": 3})
    pool, answers = OperatorPool(1), []
    run = FleetRun([WALLED] * 4, cfg, "native", seed=0, clock=ticking(0.05), operator=SimulatedOperator(seed=0, backend="native"),
                   orders=[1, 2, 3, 4], pool=pool)
    run.on_answer = lambda r, action, human_s, queued_s, *a: answers.append((r, action, human_s, queued_s))
    results = run.run()
    assert all(res.total_time_s <= limit + 0.4 for res in results)        # one knot or planning call past it at most
    assert any(action is None and human_s == 0.0 for _, action, human_s, _ in answers)   # expired in the queue
    for h, start, end, r in pool.busy:                                  # the operator never helped past a deadline
        assert end <= run.base_s[r] + limit + 1e-9
    assert {r for _, _, _, r in pool.busy} < {0, 1, 2, 3}


def test_rohe_is_successes_per_human_minute_plus_one():
    assert rohe(10, 0.0) == 10.0 and rohe(10, 60.0) == 5.0


def test_a_replaced_scene_rolls_out_as_a_fresh_model():
    scenes = [random_scene("ch4", s) for s in range(3)]
    bm = make_batch_model(scenes[:2])
    x0 = bm.initial_state()
    rng = np.random.default_rng(0)
    u = np.stack([[initial.reach(bm.robot_pose(x0[r]), bm.object_poses(x0[r])[bm.goal_slot[r], :2])
                   + rng.normal(0, 0.04, (8, 4)) * [1, 1, 1, 0] for _ in range(3)] for r in range(2)])
    before = rollout(bm, x0, u, backend="native")
    bm2 = bm.with_scenes({1: scenes[2]})
    x2 = bm2.initial_state()
    got = rollout(bm2, x2, u, backend="native")
    ref = rollout(make_batch_model([scenes[0], scenes[2]]), x2, u, backend="native")
    np.testing.assert_array_equal(got.objects, ref.objects)
    np.testing.assert_array_equal(got.objects[0], before.objects[0])      # robot 0 untouched
    assert bm2.scenes[1] is scenes[2] and bm.scenes[1] is scenes[1]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("wh") / "run"
    seen = []
    summary = run_warehouse(CFG, out, progress=seen.append)
    return out, summary, seen


def test_robots_take_order_after_order_and_every_order_ends_once(run):
    out, s, seen = run
    events = EventLog.read(out / "events.jsonl")
    outs = [e for e in events if e["type"] == "outcome"]
    assert sorted(e["order"] for e in outs) == list(range(CFG.orders))
    by_robot = {}
    for e in sorted(outs, key=lambda e: e["start_s"]):
        by_robot.setdefault(e["robot"], []).append(e)
    assert set(by_robot) == {0, 1, 2} and max(len(v) for v in by_robot.values()) >= 2
    for v in by_robot.values():      # each order starts where the robot's last one ended
        for a, b in zip(v, v[1:]):
            assert b["start_s"] == pytest.approx(a["end_s"])
            assert b["end_s"] - b["start_s"] == pytest.approx(b["total_time_s"])
    assert seen[-1]["orders"] == CFG.orders
    # the order's scene is the preset's for (seed, i), whichever robot ran it
    assert outs[0]["controls"] and order_scene("ch4", 3, 0).to_dict() == order_scene("ch4", 3, 0).to_dict()


def test_summary_report_and_event_log(run):
    out, s, _ = run
    d = json.loads((out / "summary.json").read_text())
    for k in ("orders", "successes", "human_time_s", "mean_total_time_s", "rohe", "operator_utilisation",
              "orders_per_sim_hour", "failures", "requests", "queued_time_s"):
        assert k in d
    assert d["orders"] == CFG.orders and d["operator_kind"] == "simulated"
    assert d["rohe"] == pytest.approx(rohe(d["successes"], d["human_time_s"]))
    # the part's warm-up and its rate after the first order: inside the part's wall time
    assert 0 < d["first_order_wall_s_last_part"] < d["wall_s_last_part"]
    rate = d["orders_per_wall_s_after_first_last_part"]
    assert rate is None or rate >= (d["orders_last_part"] - 1) / d["wall_s_last_part"]
    # the queue ran dry at a refill, after an order had finished and before the part ended
    assert d["first_order_wall_s_last_part"] <= d["queue_spent_wall_s_last_part"] < d["wall_s_last_part"]
    assert 0 < d["call_s_last_part"] < d["wall_s_last_part"] and d["calls_last_part"] >= d["fleet_steps_last_part"]
    assert d["worlds_run_last_part"] >= d["rollouts_last_part"]   # padding to a bucket counts as stepped
    assert d["warp_last_part"] is None and d["buckets_last_part"] is None   # native: no Warp pool, no buckets
    w = d["wall_s_by_part_last_part"]   # where the part's wall went: the loop's parts within it, the calls within the step
    assert set(WALL_PARTS) <= set(w) and min(w.values()) >= 0 and w["step"] > 0 and w["execute"] > 0
    assert w["calls"] == pytest.approx(d["call_s_last_part"], abs=1e-3) and w["calls"] <= w["step"] + 1e-3
    assert w["execute"] <= w["handle"] + 1e-3 and w["models"] <= w["refill"] + 1e-3
    assert w["execute_engine"] <= w["execute"] + 1e-3
    loop = sum(w[k] for k in ("refill", "step", "handle", "operators", "after"))
    assert loop <= d["wall_s_last_part"]
    report = (out / "report.md").read_text()
    assert "simulated" in report
    assert all(f"*{f}*" in report for f in FAILURES[1:]), "the report explains every failure kind"
    for png in ("timeline.png", "successes.png", "times.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    types = {e["type"] for e in EventLog.read(out / "events.jsonl")}
    assert {"iteration", "knot", "outcome"} <= types
    it = next(e for e in EventLog.read(out / "events.jsonl") if e["type"] == "iteration")
    assert {"reach", "push", "outside", "force", "static", "blocker", "total", "order", "robot", "task"} <= set(it)


def test_a_run_folder_is_never_overwritten_and_resume_checks_the_configuration(run, tmp_path):
    out, _, _ = run
    before = (out / "summary.json").read_text()
    with pytest.raises(WarehouseError, match="already holds a warehouse run"):
        run_warehouse(CFG, out)
    other = WarehouseConfig(**{**CFG.__dict__, "seed": 4})
    with pytest.raises(WarehouseError, match="belongs to another run .seed differ"):
        run_warehouse(other, out, resume=True)
    with pytest.raises(WarehouseError, match="no config.json"):
        run_warehouse(CFG, tmp_path / "empty", resume=True)
    assert (out / "summary.json").read_text() == before
    with pytest.raises(WarehouseError, match="--orders .2. must be at least --robots .3."):
        WarehouseConfig(robots=3, orders=2)


def test_a_killed_run_resumes_without_losing_or_repeating_an_order(run, tmp_path):
    _, uninterrupted, _ = run
    out = tmp_path / "killed"
    args = [sys.executable, "-m", "rtcjax.cli", "warehouse", "--robots", "3", "--orders", "6", "--preset", "ch4", "--seed", "3",
            "--planner", "or-hitl-adaptive", "--operator", "simulated", "--backend", "native", "--out", str(out)]
    p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    def logged():   # the complete lines written so far
        log = out / "events.jsonl"
        lines = log.read_text().split("\n")[:-1] if log.exists() else []
        return [json.loads(x) for x in lines if x.strip()]

    while time.monotonic() < deadline and p.poll() is None:
        ev = logged()
        ended = {e["order"] for e in ev if e["type"] == "outcome"}
        if len(ended) >= 2 and any(e.get("order") is not None and e["order"] not in ended for e in ev):
            break   # two orders done and another under way
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.wait(10)
    killed = EventLog.read(out / "events.jsonl")
    done = [e["order"] for e in killed if e["type"] == "outcome"]
    assert 2 <= len(done) < 6
    ends = {}
    for e in killed:
        if e["type"] == "outcome":
            ends[e["robot"]] = max(ends.get(e["robot"], 0.0), e["end_s"])
    # the orders under way: those with events (iterations, knots, requests) but no outcome
    under_way = {e["order"]: e["robot"] for e in killed if e.get("order") is not None and e["order"] not in done}
    r = rtc(*args[3:], "--resume", "--part-s", "0.000001", cwd=tmp_path)     # one more part: exit 3, resumable
    assert r.returncode == 3 and "--resume to continue" in r.stdout, (r.returncode, r.stdout, r.stderr)
    r = rtc(*args[3:], "--resume", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "queue spent at" in r.stdout   # the last part handed out the last orders
    events = EventLog.read(out / "events.jsonl")
    outs = [e for e in events if e["type"] == "outcome"]
    assert sorted(e["order"] for e in outs) == list(range(6))      # none lost, none repeated
    s = json.loads((out / "summary.json").read_text())
    assert s["successes"] == uninterrupted["successes"] and s["orders"] == 6 and s["resumed"] is True
    # an order under way at the kill ran again on its robot from the simulated time it began there: the resumed
    # run keeps the uninterrupted timeline (each robot's orders back to back from 0 s), not a new shift after it
    by_order = {e["order"]: e for e in final_attempts(events) if e["type"] == "outcome"}
    assert under_way
    for o, robot in under_way.items():
        assert by_order[o]["robot"] == robot and by_order[o]["start_s"] == pytest.approx(ends.get(robot, 0.0))
    for robot in {e["robot"] for e in outs}:
        mine = sorted((e for e in by_order.values() if e["robot"] == robot), key=lambda e: e["start_s"])
        assert mine[0]["start_s"] == 0.0
        assert all(b["start_s"] == pytest.approx(a["end_s"]) for a, b in zip(mine, mine[1:]))
    assert s["makespan_s"] <= uninterrupted["makespan_s"] + CFG.time_limit


def test_a_resume_gives_each_order_under_way_back_to_its_robot_from_where_it_began():
    """`resume_slots` on hand-written logs: robot ids, first orders and their simulated start s."""
    def out(o, r, end):
        return {"type": "outcome", "order": o, "robot": r, "end_s": end}

    def it(o, r):
        return {"type": "iteration", "order": o, "robot": r}

    op = {"type": "operator", "robot": 0, "operator": 0, "start_s": 1.0, "end_s": 2.0}   # names no order
    log = [out(0, 0, 4.0), out(1, 1, 3.0), it(2, 2), it(3, 1), it(4, 0), op]
    ids, first, base = resume_slots(3, 3, [2, 3, 4, 5], log)
    assert (ids, first, base.tolist()) == ([0, 1, 2], [4, 3, 2], [4.0, 3.0, 0.0])
    # fewer orders left than robots: the fleet is the robots under way, then those free earliest
    ids, first, base = resume_slots(3, 2, [2, 5], log[:3] + [out(3, 1, 5.0), out(4, 0, 9.0)])
    assert (ids, first, base.tolist()) == ([1, 2], [5, 2], [5.0, 0.0])
    # killed before a pending order logged anything: robots by the time they came free, not by id
    log = [out(0, 0, 5.0), out(1, 1, 2.0), out(2, 2, 7.0)]
    assert resume_slots(3, 1, [3], log)[0] == [1] and resume_slots(3, 1, [3], log)[2].tolist() == [2.0]
    # a fresh run: robots 0 … R−1 with the first orders at 0 s
    ids, first, base = resume_slots(4, 4, list(range(9)), [])
    assert (ids, first, base.tolist()) == ([0, 1, 2, 3], [0, 1, 2, 3], [0.0] * 4)


def test_a_run_in_parts_ends_like_one_run(run, tmp_path):
    """--part-s: each part stops at a step boundary with complete false; resumed parts finish every order once."""
    _, uninterrupted, _ = run
    out = tmp_path / "parts"
    first = run_warehouse(CFG, out, part_s=1e-9)          # stops after its first fleet step
    assert first["complete"] is False and first["orders"] < CFG.orders
    # each robot mid-order at the part's end says where it got to; the timeline draws those orders as unfinished
    events = EventLog.read(out / "events.jsonl")
    stopped = [e for e in events if e["type"] == "stopped"]
    done = {e["order"] for e in events if e["type"] == "outcome"}
    assert stopped and len({e["robot"] for e in stopped}) == len(stopped) <= CFG.robots
    assert all(e["order"] not in done and 0.0 <= e["start_s"] < e["t_s"] for e in stopped)
    spans = phase_spans(events)
    for e in stopped:
        assert (e["start_s"], e["t_s"], "unfinished") in spans[e["robot"]]
    assert (out / "timeline.png").stat().st_size > 0
    s = run_warehouse(CFG, out, resume=True)               # the last part runs to the end
    assert s["complete"] is True
    events = EventLog.read(out / "events.jsonl")
    outs = [e for e in events if e["type"] == "outcome"]
    assert sorted(e["order"] for e in outs) == list(range(CFG.orders))    # none lost, none repeated
    assert s["orders"] == CFG.orders and s["successes"] == uninterrupted["successes"]
    assert not any(p == "unfinished" for v in phase_spans(events).values() for _, _, p in v)   # all finished now
    # each part logs where it began; an order the resume restarted keeps its last attempt only (the first part's
    # knots of those orders are gone, the second part's kept) …
    parts = [i for i, e in enumerate(events) if e["type"] == "part"]
    assert [events[i]["part"] for i in parts] == [0, 1]
    restarted = {e["order"] for e in stopped}
    kept = final_attempts(events)
    aborted = [e for e in events[:parts[1]] if e.get("order") in restarted]
    assert any(e["type"] == "knot" for e in aborted) and not any(e is a for e in kept for a in aborted)
    assert [e for e in kept if e.get("order") in restarted] == [e for e in events[parts[1]:] if e.get("order") in restarted]
    its = [(e["order"], e["iteration"]) for e in kept if e["type"] == "iteration"]
    assert len(its) == len(set(its))
    # … and the metrics count its last attempt's requests only
    ends = request_endings(final_attempts(events))
    assert s["bids"] == len(ends)


def test_an_error_part_way_keeps_the_finished_orders_exits_4_and_resume_finishes(run, tmp_path, monkeypatch):
    """A GPU fault or an engine error mid-run (here the fleet step raises Warp's capture error at its 12th call)
    stops the run like a part: what was finished is summarised (complete false, stopped_by its first line), one
    line names it, exit 4; --resume then finishes every order once, with the uninterrupted run's successes."""
    from typer.testing import CliRunner

    from rtcjax.cli import app
    from rtcjax.optim import step as S

    _, uninterrupted, _ = run
    real, calls = S.step, [0]

    def failing(*a, **k):
        calls[0] += 1
        if calls[0] == 12:
            raise RuntimeError("UNKNOWN: FFI callback error: capturing stream has unjoined work\n  (traceback)")
        return real(*a, **k)

    out = tmp_path / "stopped"
    args = ["warehouse", "--robots", "3", "--orders", "6", "--preset", "ch4", "--seed", "3", "--planner", "or-hitl-adaptive",
            "--operator", "simulated", "--backend", "native", "--out", str(out)]
    monkeypatch.setattr(S, "step", failing)
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 4, r.output
    assert "the run stopped after" in r.output and "capturing stream has unjoined work" in r.output
    assert "--resume" in r.output and "Traceback" not in r.output
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and s["orders"] < 6
    assert s["stopped_by"] == "RuntimeError: UNKNOWN: FFI callback error: capturing stream has unjoined work"
    kept = sorted(e["order"] for e in EventLog.read(out / "events.jsonl") if e["type"] == "outcome")
    assert len(kept) == s["orders"] and (out / "report.md").exists()
    monkeypatch.setattr(S, "step", real)
    r = CliRunner().invoke(app, [*args, "--resume"])
    assert r.exit_code == 0, r.output
    outs = [e for e in EventLog.read(out / "events.jsonl") if e["type"] == "outcome"]
    assert sorted(e["order"] for e in outs) == list(range(6))          # none lost, none repeated
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is True and "stopped_by" not in s and s["successes"] == uninterrupted["successes"]


def test_an_archived_log_reads_the_same_resumes_and_a_damaged_one_is_a_clear_error(run, tmp_path):
    """`EventLog.archive` gzips a run's log (results kept in git); a resumed run restores and appends to it."""
    out, uninterrupted, _ = run
    part = tmp_path / "archived"
    run_warehouse(CFG, part, part_s=1e-9)
    before = EventLog.read(part / "events.jsonl")
    gz = EventLog.archive(part / "events.jsonl")
    assert gz.name == "events.jsonl.gz" and not (part / "events.jsonl").exists()
    assert EventLog.read(part / "events.jsonl") == before
    with pytest.raises(WarehouseError, match="archived already"):   # twice: a clear error, the archive kept
        EventLog.archive(part / "events.jsonl")
    with pytest.raises(WarehouseError, match="no event log to archive"):
        EventLog.archive(tmp_path / "no-such-run" / "events.jsonl")
    assert gz.exists() and not (tmp_path / "no-such-run").exists()
    (tmp_path / "fresh").mkdir()
    (tmp_path / "fresh" / "events.jsonl.gz").write_bytes(gz.read_bytes())
    with pytest.raises(WarehouseError, match="already holds a warehouse run"):   # an archive is a run too
        run_warehouse(CFG, tmp_path / "fresh")
    s = run_warehouse(CFG, part, resume=True)
    assert s["complete"] and s["successes"] == uninterrupted["successes"]
    assert (part / "events.jsonl").exists() and not gz.exists()
    assert EventLog.read(part / "events.jsonl")[: len(before)] == before
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "events.jsonl.gz").write_bytes(b"\x1f\x8b not gzip at all")
    with pytest.raises(WarehouseError, match="not a readable event log"):
        EventLog.read(tmp_path / "bad" / "events.jsonl")


@pytest.mark.parametrize("args, message", [
    (["--robots", "0"], "--robots must be at least 1"),
    (["--part-s", "-1"], "--part-s must be a positive number"),
    (["--robots", "4", "--orders", "3"], "--orders (3) must be at least --robots (4)"),
    (["--preset", "ch9"], "unknown preset 'ch9'"),
    (["--planner", "rrt"], "unknown planner 'rrt'"),
    (["--planner", "pgf"], "--planner pgf needs --predictor DIR"),
    (["--allocator", "lottery"], "unknown allocator 'lottery'"),
    (["--operator", "person"], "unknown operator 'person'"),
    (["--operator", "console", "--operators", "2"], "one person at the console"),
    (["--planning-clock", "0"], "--planning-clock must be a positive number"),
    (["--sample-help", "2"], "--sample-help must be a probability"),
    (["--help-at", "0"], "--help-at must be an iteration"),
    (["--operator", "console", "--plan-while-queued"], "for simulated operators only"),
    (["--max-help", "-1"], "--max-help must be a whole number of human inputs"),
    (["--teams", "6by1"], "is not SIZExCOUNT"),
    (["--operators", "2", "--teams", "2x2"], "--teams: need 2 teams (one an operator) of at least one robot, 6 robots"),
])
def test_warehouse_bad_inputs_exit_2_with_one_line(tmp_path, args, message):
    r = rtc("warehouse", "--out", tmp_path / "w", *args, cwd=tmp_path)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "w").exists()


class Person:
    """A person (not simulated) who answers every request with "reach now" after a short real wait."""

    simulated = False

    def __init__(self):
        self.asked, self.shown = [], []

    async def ask(self, request):
        import asyncio

        from rtcjax.human import Answer, HighLevelAction

        self.asked.append(request.robot)
        await asyncio.sleep(0.2)
        return Answer(HighLevelAction(request.scene.goal), 0.2, "person")

    def report(self, robot, action, outcome):
        pass

    def update(self, robot, phase, scene, plan):
        self.shown.append((robot, phase))


def test_a_person_answers_the_warehouse_and_the_report_says_so(tmp_path):
    cfg = WarehouseConfig(robots=2, orders=2, preset="heavy-corner", seed=0, planner="or-hitl-adaptive", operator="console",
                          time_limit=8.0, backend="native")
    p = Person()
    s = run_warehouse(cfg, tmp_path / "w", person=p)
    assert s["operator_kind"] == "person" and s["orders"] == 2
    assert p.asked and s["requests"] >= len(p.asked) and s["human_time_s"] > 0
    assert {ph for _, ph in p.shown} >= {"planning", "waiting"}
    assert "a person at the console" in (tmp_path / "w" / "report.md").read_text()
    with pytest.raises(WarehouseError, match="needs the console"):
        run_warehouse(cfg, tmp_path / "w2")


def test_two_processes_cannot_run_one_warehouse_folder(tmp_path):
    from rtcjax.fleet.warehouse import _lock

    out = tmp_path / "w"
    out.mkdir()
    held = subprocess.Popen([sys.executable, "-c", "import fcntl, sys, time; f = open(sys.argv[1], 'a'); "
                             "fcntl.flock(f, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(30)", str(out / ".lock")],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert held.stdout.readline().strip() == "locked"
        with pytest.raises(WarehouseError, match="another process is running this warehouse"):
            _lock(out)
        (out / "events.jsonl").write_text("{}\n")   # nor can its log be archived while it runs (it still appends)
        with pytest.raises(WarehouseError, match="another process is running this warehouse"):
            EventLog.archive(out / "events.jsonl")
        assert (out / "events.jsonl").exists() and not (out / "events.jsonl.gz").exists()
    finally:
        held.kill()
        held.wait(10)
    _lock(out).close()      # free again


def test_the_timeline_of_a_large_fleet_shows_its_first_robots_and_says_so(tmp_path):
    """A 1 000-robot fleet's log (tens of thousands of knots) draws its first 40 robots and 10 operators;
    before, every span was its own bar and a 7 000-order log kept the report from finishing in minutes."""
    from rtcjax.fleet.report import MAX_OPERATOR_ROWS, MAX_ROBOT_ROWS, timeline

    rng = np.random.default_rng(0)
    events = []
    for r in range(1000):
        t = 0.0
        for o in range(3):
            n = int(rng.integers(5, 15))
            for k in range(n):
                events.append({"type": "knot", "robot": r, "t_s": t + 0.5 * k})
            events.append({"type": "outcome", "robot": r, "order": 3 * r + o, "start_s": t, "end_s": t + 0.5 * n + 1,
                           "success": bool(o)})
            t += 0.5 * n + 1
    for h in range(30):
        events.append({"type": "operator", "operator": h, "robot": h, "start_s": 1.0 * h, "end_s": 1.0 * h + 2})
    robots, ops = timeline(events, tmp_path / "t.png", 30)
    assert robots == list(range(MAX_ROBOT_ROWS)) and ops == MAX_OPERATOR_ROWS
    assert (tmp_path / "t.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    small = [e for e in events if e.get("robot", 99) < 3 and (e["type"] != "operator" or e["operator"] < 2)]
    assert timeline(small, tmp_path / "s.png", 2) == ([0, 1, 2], 2)   # a small fleet: every row


@pytest.mark.parametrize("backend_rule", ["native", "mjx-warp", "mjx-warp-beside"])
def test_a_worker_gets_the_waits_that_run_no_python_and_never_a_warp_call(backend_rule, monkeypatch):
    """`FleetRun.on_wait`: True before and False after each wait of the main thread in a call that runs no Python,
    strictly alternating: the engine's call inside the robots' batched knots always (never the Python around it,
    whose per-world GIL releases a busy worker would stall), the planner's step only where its calls run no Python
    callbacks (not mjx-warp's Warp FFI: `STEP_RUNS_PYTHON`). The fleet here is native; the rule for an mjx-warp
    fleet is checked by naming its backend to the driver; ``-beside``: a run under a short switch interval
    (``wait_beside_callbacks``, RTC_SWITCH_INTERVAL_S) gives the worker the Warp calls too."""
    from mujoco import batch as mjbatch

    from tests.optim.test_planner import FREE

    run = FleetRun([FREE] * 9, load("autonomous", {"time_limit": 30}), "native", seed=0, clock=ticking(0.01))
    run.backend = backend_rule.removesuffix("-beside")
    run.wait_beside_callbacks = backend_rule.endswith("-beside")
    calls = []
    batched, rollout, get_data = run._world_batch.step, mjbatch.Batch.rollout, mjbatch.Batch.get_data
    inside = []   # per batched knot: (waiting as it starts, waiting in its engine call, waiting in its get_data)

    def now() -> bool:   # is the main thread inside a wait?
        return bool(calls) and calls[-1]

    def counted(worlds, controls, engine=None):
        inside.append([now(), None, None])
        return batched(worlds, controls, engine=engine)

    def engine_call(self, *a, **k):
        if inside and inside[-1][1] is None:
            inside[-1][1] = now()
        return rollout(self, *a, **k)

    def copy_back(self, *a, **k):
        if inside and inside[-1][2] is None:
            inside[-1][2] = now()
        return get_data(self, *a, **k)

    run._world_batch.step = counted
    monkeypatch.setattr(mjbatch.Batch, "rollout", engine_call)
    monkeypatch.setattr(mjbatch.Batch, "get_data", copy_back)
    run.on_wait = calls.append
    results = run.run()
    assert all(r.success for r in results)
    assert calls[::2] == [True] * (len(calls) // 2) and calls[1::2] == [False] * (len(calls) // 2)
    executes = len(inside)
    assert executes >= 8 and all(w == [False, True, False] for w in inside)   # a wait around the engine's call only
    steps = run.steps
    assert len(calls) // 2 == executes + (steps if backend_rule != "mjx-warp" else 0)
    w = run.work()["wall_s"]   # the batched knots' engine calls, booked within the execution
    assert 0 < w["execute_engine"] <= w["execute"]


def test_a_short_switch_interval_is_set_for_the_run_only_and_a_bad_one_is_refused(monkeypatch, tmp_path):
    """RTC_SWITCH_INTERVAL_S: Python's switch interval for the run (the summary records it), the interpreter's own
    again after it; a value that is no number of seconds in (0, 0.1] is one line before anything is written."""
    import sys

    old = sys.getswitchinterval()
    for bad in ("0", "-1", "fast", "1"):
        monkeypatch.setenv("RTC_SWITCH_INTERVAL_S", bad)
        with pytest.raises(WarehouseError, match="RTC_SWITCH_INTERVAL_S"):
            run_warehouse(WarehouseConfig(robots=1, orders=1, backend="native"), tmp_path / bad)
        assert not (tmp_path / bad).exists()
    seen = []
    monkeypatch.setenv("RTC_SWITCH_INTERVAL_S", "0.0005")
    s = run_warehouse(WarehouseConfig(robots=2, orders=2, preset="ch4", seed=3, planner="autonomous", backend="native",
                                      time_limit=5.0), tmp_path / "short", progress=lambda c: seen.append(sys.getswitchinterval()))
    assert s["switch_interval_s_last_part"] == 0.0005 and s["orders"] == 2
    assert seen and all(abs(x - 0.0005) < 1e-9 for x in seen[:-1])   # during the run (the last report comes after it)
    assert sys.getswitchinterval() == old


def test_orders_built_in_worker_processes_give_the_run_built_in_this_one(monkeypatch, tmp_path):
    """RTC_BUILD_PROCS: the next orders' scenes and models come from a spawned process (the summary records how
    many processes and how many orders were built here all the same); on a fixed planning clock every event of the
    run is what the run building everything itself logs. A bad value is one line before anything is written."""
    cfg = WarehouseConfig(robots=2, orders=5, preset="ch4", seed=4, planner="autonomous", backend="native",
                          time_limit=5.0, planning_clock_s=0.05)
    runs = {}
    for n in ("0", "1"):
        monkeypatch.setenv("RTC_BUILD_PROCS", n)
        s = run_warehouse(cfg, tmp_path / n)
        runs[n] = s, [{k: v for k, v in e.items() if k != "wall_s"} for e in EventLog.read(tmp_path / n / "events.jsonl")]
    (s0, ev0), (s1, ev1) = runs["0"], runs["1"]
    assert (s0["build_procs_last_part"], s1["build_procs_last_part"]) == (0, 1)
    assert s0["built_in_place_last_part"] == 5 and 0 <= s1["built_in_place_last_part"] <= 5   # 2 first orders, 3 refills
    assert s0["orders"] == s1["orders"] == 5 and ev0 == ev1
    # unset, the default counts the orders a resume still has to build, not the run's: none left here, no spawn
    monkeypatch.delenv("RTC_BUILD_PROCS")
    monkeypatch.setattr("rtcjax.fleet.prefetch.os.cpu_count", lambda: 16)
    monkeypatch.setattr("rtcjax.fleet.prefetch.MIN_ORDERS_FOR_PROCS", 5)   # so the run's 5 orders alone would spawn
    again = run_warehouse(cfg, tmp_path / "1", resume=True)
    assert again["build_procs_last_part"] == 0 and again["queue_spent_wall_s_last_part"] is None   # nothing left
    monkeypatch.setenv("RTC_BUILD_PROCS", "two")
    with pytest.raises(WarehouseError, match="RTC_BUILD_PROCS"):
        run_warehouse(cfg, tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


def test_max_help_reaches_the_planner_and_the_run_folder(tmp_path, monkeypatch):
    """--max-help: the warehouse's planners get the cap (`rtcjax.optim.step`'s tests show what it does) and the run
    folder records it, so a resume with another cap is refused."""
    import rtcjax.fleet.warehouse as W

    got = []
    real = W.load
    monkeypatch.setattr(W, "load", lambda name, over: got.append(real(name, over)) or got[-1])
    cfg = WarehouseConfig(robots=1, orders=1, preset="ch4", seed=3, planner="or-hitl-adaptive", backend="native",
                          max_help=2)
    s = run_warehouse(cfg, tmp_path / "w")
    assert got and got[0].max_help == 2 and s["config"]["max_help"] == 2
    assert json.loads((tmp_path / "w" / "config.json").read_text())["max_help"] == 2
    with pytest.raises(WarehouseError, match="max_help differ"):
        run_warehouse(WarehouseConfig(**{**cfg.__dict__, "max_help": 3}), tmp_path / "w", resume=True)
