"""plan_while_queued: a robot whose request waits for a busy operator plans on, and withdraws it if it solves first."""

from __future__ import annotations

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.fleet.solve import FleetRun, OperatorPool
from rtcjax.fleet.warehouse import WarehouseConfig, WarehouseError, summarise
from rtcjax.human.simulated import SimulatedOperator
from rtcjax.optim import step as S
from rtcjax.optim.phases import Phase
from rtcjax.optim.planners import load
from rtcjax.optim.requests import request_endings
from tests.optim.test_planner import WALLED, box, cyl, scene, ticking

# a 2 kg box in front of the goal: autonomous needs 40–80 iterations to push past it (20–60 restarting from its best)
BOXED = scene([cyl("goal", 0.55, 0.0), box("a", 0.44, 0.0, m=2.0)])


def _stepped(scene, planner, settings, steps):
    """A lone robot stepped ``steps`` times without anyone serving it: (fleet, state, every effect)."""
    bm = make_batch_model([scene])
    fleet = S.Fleet.make(bm, load(planner, {"time_limit": 1e6, "plan_while_queued": True, **settings}), "native")
    fs, effects = S.init(fleet, bm.initial_state(), [5], 0), []
    for _ in range(steps):
        fs, eff = S.step(fleet, fs, ticking())
        effects += eff
        if any(isinstance(e, S.Withdraw) for e in eff):
            break
    return fleet, fs, effects


def test_a_queued_robot_plans_on_restarts_asks_once_and_is_served_with_its_current_plan():
    fleet, fs, eff = _stepped(WALLED, "or-hitl-adaptive", {"ask_min_iterations": 3}, 30)
    asks = [e for e in eff if isinstance(e, S.Ask)]
    assert len(asks) == 1 and asks[0].reason == "local-minimum"          # one request, however long it queues
    rb = fs.robots
    assert rb.phase[0] == Phase.PLANNING and rb.asking[0]
    assert rb.iterations[0] > asks[0].iteration + 10                       # it kept optimising meanwhile
    assert rb.restarts[0] >= 1                                             # as autonomous does (OR-HITL alone never)
    fs2, effects, ask = S.serve(fleet, fs, 0, queued_s=4.0)
    assert fs2.robots.phase[0] == Phase.WAITING and not fs2.robots.asking[0]
    assert ask.iteration == rb.iterations[0] and fs2.robots.queued_planning_s[0] == 4.0
    assert fs2.robots.elapsed()[0] == pytest.approx(rb.elapsed()[0])      # the queue is inside its planning time
    with pytest.raises(ValueError, match="no queued request"):
        S.serve(fleet, fs2, 0)


def test_a_robot_that_finds_a_plan_before_an_operator_takes_its_request_withdraws_it():
    # or-hitl-fixed asking after ~0 s of planning: it asks at its first iteration, then solves BOXED on its own
    fleet, fs, eff = _stepped(BOXED, "or-hitl-fixed", {"help_after": 1e-9}, 300)   # restarts from the line: ~140
    kinds = [type(e).__name__ for e in eff]
    assert "Ask" in kinds and "Withdraw" in kinds and kinds.index("Ask") < kinds.index("Withdraw")
    (w,) = [e for e in eff if isinstance(e, S.Withdraw)]
    assert w.reason == "solved" and not fs.robots.asking[0]
    assert fs.robots.phase[0] in (Phase.EXECUTING, Phase.DONE)


def _two_walled(plan_while_queued):
    cfg = load("or-hitl-adaptive", {"time_limit": 8.0, "ask_min_iterations": 3, "plan_while_queued": plan_while_queued})
    pool, answers = OperatorPool(1), []
    run = FleetRun([WALLED] * 3, cfg, "native", seed=0, clock=ticking(0.05), operator=SimulatedOperator(seed=0, backend="native"),
                   orders=[1, 2, 3], pool=pool)
    run.on_answer = lambda r, action, human_s, queued_s, *a: answers.append((r, queued_s))
    return run.run(), pool, answers


def test_with_one_operator_the_queued_robots_plan_on_and_are_served_first_come_first_served():
    before, _, _ = _two_walled(False)
    after, pool, answers = _two_walled(True)
    # the thesis's protocol: the robots that asked while the operator was busy stood still, charged the queue
    assert max(r.queued_time_s for r in before) > 0.5
    # planning on: no order is charged a queue, the robots behind the first planned through theirs
    assert all(r.queued_time_s == 0.0 for r in after) and all(q == 0.0 for _, q in answers)
    assert max(r.queued_planning_s for r in after) > 0.5
    assert sum(r.iterations for r in after) > sum(r.iterations for r in before)
    # one operator: bookings never overlap, and none runs past its robot's limit
    spans = sorted((s, e) for _, s, e, _ in pool.busy)
    assert all(e0 <= s1 + 1e-9 for (_, e0), (s1, _) in zip(spans, spans[1:]))
    assert all(end <= 8.0 + 1e-9 for _, _, end, _ in pool.busy)


def test_pgf_bidders_plan_on_through_their_window_and_losers_are_charged_nothing():
    cfg = load("pgf", {"time_limit": 4.0, "ask_min_iterations": 1000, "plan_while_queued": True})
    windows = []
    run = FleetRun([WALLED] * 4, cfg, "native", seed=0, clock=ticking(0.05), operator=SimulatedOperator(seed=0, backend="native"),
                   orders=[1, 2, 3, 4], pool=OperatorPool(1),
                   gain=lambda x: np.asarray([30.0, 50.0, 10.0, 0.5]) if len(x) == 4 else np.zeros(len(x)))
    seen = []   # each bidder's own simulated time when it hears its window's outcome
    run.on_window = lambda w: (windows.append(w), seen.append({r: run.now_s(r) for r in w.waits}))
    results = run.run()
    assert (windows[0].winner, windows[0].losers) == (1, (0, 2))
    assert all(t >= w.close_s - 1e-9 for w, times in zip(windows, seen) for t in times.values())
    assert all(r.queued_time_s == 0.0 for r in results)
    assert results[1].queued_planning_s >= 2.0 - 1e-9     # the winner planned on until its window closed


def test_queueing_in_simulated_time_is_refused_for_a_person():
    class Person:
        simulated = False

    with pytest.raises(ValueError, match="simulated operators only"):
        FleetRun([WALLED], load("or-hitl-adaptive", {"plan_while_queued": True}), "native", operator=Person())
    with pytest.raises(WarehouseError, match="simulated operators only"):
        WarehouseConfig(operator="console", plan_while_queued=True)


def test_withdrawn_requests_are_not_counted_as_requests_an_operator_took():
    cfg = WarehouseConfig(robots=1, orders=1, plan_while_queued=True)
    out = {"v": 1, "type": "outcome", "order": 0, "robot": 0, "success": True, "failure": None, "planning_time_s": 3.0,
           "human_time_s": 0.0, "total_time_s": 4.0, "end_s": 4.0, "queued_planning_s": 1.5, "first_help_iteration": None}
    ev = [{"v": 1, "type": "request", "robot": 0, "order": 0, "iteration": 4, "t_s": 1.0},
          {"v": 1, "type": "withdrawn", "robot": 0, "order": 0, "iteration": 4, "reason": "solved", "t_s": 2.5}, out]
    s = summarise(cfg, ev, 1.0)
    assert (s["requests"], s["bids"], s["withdrawn"], s["queued_planning_s"]) == (0, 1, 1, 1.5)


def test_each_request_ends_once_whatever_iteration_its_ending_names():
    """A PGF robot plans on while it bids: its refusal comes iterations later (logs before the fix named that
    iteration); a granted bid is answered or withdrawn; a request open at the log's end is not answered."""
    cfg = WarehouseConfig(robots=1, orders=1, plan_while_queued=True)
    out = {"v": 1, "type": "outcome", "order": 0, "robot": 0, "success": False, "failure": "timeout",
           "planning_time_s": 3.0, "human_time_s": 2.0, "total_time_s": 9.0, "end_s": 9.0, "queued_planning_s": 4.0,
           "first_help_iteration": 14}
    req = lambda i: {"v": 1, "type": "request", "robot": 0, "order": 0, "iteration": i, "t_s": i / 5}  # noqa: E731
    ev = [req(10), {"v": 1, "type": "refused", "robot": 0, "order": 0, "iteration": 11, "waited_s": 2.0},
          req(14), {"v": 1, "type": "granted", "robot": 0, "order": 0, "iteration": 16},
          {"v": 1, "type": "answer", "robot": 0, "order": 0, "human_s": 2.0, "queued_s": 0.0, "t_s": 5.0},
          req(20), {"v": 1, "type": "withdrawn", "robot": 0, "order": 0, "iteration": 20, "reason": "solved"},
          req(30), out]
    assert [end for _, end in request_endings(ev)] == ["refused", "answered", "withdrawn", "open"]
    s = summarise(cfg, ev, 1.0)
    assert (s["bids"], s["requests"], s["withdrawn"], s["request_iteration_mean"]) == (4, 1, 1, 14.0)
