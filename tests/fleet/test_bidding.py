"""PGF's bidding windows in simulated time (thesis Algorithm 8) and the sampled-help planner of the φ_human data."""

from __future__ import annotations

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.fleet.bidding import Bidding
from rtcjax.fleet.solve import FleetRun
from rtcjax.human.simulated import SimulatedOperator
from rtcjax.optim import step as S
from rtcjax.optim.planners import load
from tests.optim.test_planner import WALLED, ticking


def test_the_highest_bid_inside_the_window_wins_and_the_others_waited_for_its_close():
    b = Bidding(2.0)
    b.bid(0, 10.0, 5.0)
    b.bid(1, 11.0, 40.0)
    b.bid(2, 11.9, 7.0)
    assert b.due(11.99) == []                       # a robot could still join before 12 s
    (w,) = b.due(12.0)
    assert (w.winner, w.losers, w.close_s) == (1, (0, 2), 12.0)
    assert w.waits == pytest.approx({0: 2.0, 1: 1.0, 2: 0.1})
    assert b.windows == []


def test_a_bid_after_the_window_closed_is_not_in_it():
    b = Bidding(2.0)
    b.bid(0, 0.0, 5.0)
    b.bid(1, 2.5, 900.0)                           # after 0 + 2 s: a window of its own
    first, second = b.due(float("inf"))
    assert (first.winner, first.losers, first.close_s) == (0, (), 2.0)
    assert (second.winner, second.close_s) == (1, 4.5)


def test_a_lone_local_minimum_robot_is_served():
    b = Bidding(2.0)
    b.bid(3, 7.0, -50.0)                           # a local minimum bids whatever its gain
    (w,) = b.due(float("inf"))
    assert w.winner == 3 and w.losers == () and w.waits[3] == pytest.approx(2.0)


def test_in_the_fleet_the_window_gives_the_operator_to_the_highest_gain_and_the_others_plan_on():
    # the fake predictor: when all four are ready (their 3rd iteration; rows in robot order) robot k's gain is
    # gains[k], later 0; robot 3 never bids but could: the window waits for it
    cfg = load("pgf", {"time_limit": 4.0, "ask_min_iterations": 1000})
    scenes = [WALLED] * 4
    windows, answered = [], []
    run = FleetRun(scenes, cfg, "native", seed=0, clock=ticking(0.05), operator=SimulatedOperator(seed=0, backend="native"),
                   orders=[1, 2, 3, 4], gain=lambda x: np.asarray([30.0, 50.0, 10.0, 0.5]) if len(x) == 4 else np.zeros(len(x)))
    run.on_window = windows.append
    run.on_answer = lambda r, *a: answered.append(r)
    results = run.run()
    first = windows[0]
    assert (first.winner, first.losers) == (1, (0, 2))          # the three bid together at their 3rd iteration
    assert first.waits == pytest.approx({0: 2.0, 1: 2.0, 2: 2.0})
    assert answered[0] == 1
    # the refused robots planned on (more iterations) and were charged the wait; every answer went to a winner
    assert all(results[r].queued_time_s >= 2.0 for r in (0, 2))
    assert set(answered) <= {w.winner for w in windows} and 3 not in answered
    assert results[1].first_help_iteration == 3 < min(results[r].first_help_iteration or 99 for r in (0, 2))


def _asks(p, steps=12):
    bm = make_batch_model([WALLED])
    fleet = S.Fleet.make(bm, load("or-hitl-sampled", {"time_limit": 1e6, "sample_help": p, "ask_min_iterations": 1000}),
                         "native")
    fs = S.init(fleet, bm.initial_state(), [5], 0)
    for _ in range(steps):
        fs, eff = S.step(fleet, fs, ticking())
        asks = [e for e in eff if isinstance(e, S.Ask)]
        if asks:
            return asks
    return []


def test_the_sampled_planner_asks_at_a_sampled_iteration_not_only_at_local_minima():
    (a,) = _asks(1.0)
    assert (a.reason, a.iteration) == ("sampled", 3)             # the first iteration with a feature row
    assert _asks(0.0) == []                                       # no draws, no local minimum allowed: no ask


def test_a_refused_bid_shows_on_the_timeline_as_waiting_for_its_window():
    from rtcjax.fleet.report import phase_spans

    ev = [{"v": 1, "type": "refused", "robot": 2, "order": 1, "iteration": 4, "waited_s": 1.5, "close_s": 10.0}]
    assert phase_spans(ev)[2] == [(8.5, 10.0, "waiting")]


def test_with_no_robot_left_to_join_a_window_closes_at_its_last_bid():
    b = Bidding(2.0)
    b.bid(0, 5.0, 3.0)
    b.bid(1, 5.5, 9.0)
    (w,) = b.due(float("inf"), alone=True)
    assert (w.winner, w.close_s) == (1, 5.5) and w.waits == pytest.approx({0: 0.5, 1: 0.0})


def test_with_no_robot_left_to_join_a_window_closes_once_every_bidder_has_reached_its_last_bid():
    # bidders that plan on through their window hear its outcome on their own timelines: not before the last bid
    b = Bidding(2.0)
    b.bid(0, 5.0, 3.0)
    b.bid(1, 5.5, 9.0)
    assert b.due(5.4, alone=True) == []             # robot 0's time is still before robot 1's bid
    (w,) = b.due(5.6, alone=True)                    # long before the span's close at 7.0
    assert (w.winner, w.close_s) == (1, 5.5) and w.waits == pytest.approx({0: 0.5, 1: 0.0})


@pytest.mark.parametrize("queued", [False, True], ids=["waits", "plans-while-queued"])
def test_a_lone_pgf_robot_waits_for_no_window(queued):
    cfg = load("pgf", {"time_limit": 3.0, "ask_min_iterations": 1000, "plan_while_queued": queued})
    run = FleetRun([WALLED], cfg, "native", seed=0, clock=ticking(0.05), operator=SimulatedOperator(seed=0, backend="native"),
                   orders=[1], gain=lambda x: np.full(len(x), 30.0))
    windows, seen = [], []
    run.on_window = lambda w: (windows.append(w), seen.append(run.now_s(0)))
    (res,) = run.run()
    assert windows and all(w.waits == {0: 0.0} for w in windows)
    assert res.human_inputs >= 1 and res.queued_time_s == 0.0
    # planning on or not, nobody can join its window: it is served at its bid, not 2 s of planning later
    assert all(t - w.close_s < 0.5 for w, t in zip(windows, seen)) and res.queued_planning_s < 0.5


def test_a_push_in_progress_draws_no_sampled_request_and_its_iterations_are_tagged_push():
    """φ_human's sampled help (and PGF's bids) are about the goal task: a robot planning a push asks again only
    after three iterations of the goal task (or at a local minimum, disabled here)."""
    from rtcjax.optim.subgoal import HighLevelAction

    bm = make_batch_model([WALLED])
    fleet = S.Fleet.make(bm, load("or-hitl-sampled", {"time_limit": 1e6, "sample_help": 1.0, "ask_min_iterations": 1000}),
                         "native")
    fs = S.init(fleet, bm.initial_state(), [5], 0)
    while True:
        fs, eff = S.step(fleet, fs, ticking())
        if any(isinstance(e, S.Ask) for e in eff):
            break
    fs, _ = S.answer(fleet, fs, 0, HighLevelAction("l", 0.55, 0.25), 1.0, 1)
    tasks, goal_since = [], 0
    for _ in range(10):
        fs, eff = S.step(fleet, fs, ticking())
        for e in eff:
            if isinstance(e, S.Iterated):
                tasks.append(e.task)
                goal_since = goal_since + 1 if e.task == "goal" else 0
            if isinstance(e, S.Ask):
                assert e.reason == "sampled" and goal_since >= 3, (e, tasks)
                fs, _ = S.answer(fleet, fs, 0, HighLevelAction("l", 0.55, 0.25), 1.0, 1)
    assert tasks[0] == "push"


def test_a_pgf_robot_stuck_in_a_push_that_wins_its_window_reports_the_push_failed():
    # the lone robot bids at a local minimum, is told to push a 1000 kg box, gets stuck again in that push and bids
    # again: winning that window is the verdict on the push (a refused bid would have planned on with it)
    from rtcjax.human import HighLevelAction
    from tests.human.test_hitl import ScriptedOperator

    op = ScriptedOperator([HighLevelAction("f", 0.40, 0.10)])
    cfg = load("pgf", {"time_limit": 6.0, "ask_min_iterations": 3})
    run = FleetRun([WALLED], cfg, "native", seed=0, clock=ticking(0.05), operator=op, orders=[1],
                   gain=lambda x: np.zeros(len(x)))
    (res,) = run.run()
    assert len(op.asked) >= 2
    assert ("failed: the push could not be planned" in [o for _, o in op.reports]) and res.failed_inputs >= 1
    assert op.asked[1].message == "push of f failed"


def _walled_asks(settings, gain, steps=40):
    """(reasons of the asks, restarts) of a lone walled-in PGF robot over ``steps`` fleet steps."""
    bm = make_batch_model([WALLED])
    fleet = S.Fleet.make(bm, load("pgf", {"time_limit": 1e6, "ask_min_iterations": 3, **settings}), "native",
                         gain=lambda x: np.full(len(x), gain))
    fs = S.init(fleet, bm.initial_state(), [5], 0)
    reasons = []
    for _ in range(steps):
        fs, eff = S.step(fleet, fs, ticking())
        reasons += [e.reason for e in eff if isinstance(e, S.Ask)]
        if reasons:
            break
    return reasons, int(fs.robots.restarts[0])


def test_gated_minima_restart_instead_of_bidding_unless_the_gain_clears_the_threshold():
    assert _walled_asks({}, gain=0.0)[0] == ["local-minimum"]                 # the thesis's PGF: a minimum bids
    reasons, restarts = _walled_asks({"gate_minima": True}, gain=0.0)
    assert reasons == [] and restarts >= 1                                      # gated: no bid, restarts instead
    assert _walled_asks({"gate_minima": True}, gain=5.0)[0] == ["gain"]        # a gain above the threshold still bids


def test_the_early_planner_asks_once_at_its_iteration_and_not_again_after_the_help():
    """or-hitl-early (beyond the thesis): one request at goal-task iteration ``help_at`` of an order, then only at
    local minima (disabled here), however long the goal task goes on after the answer (its iteration count restarts)."""
    asks, goal = [], []

    def hear(run_, e):
        if isinstance(e, S.Ask):
            asks.append((e.reason, e.iteration))
        elif isinstance(e, S.Iterated) and e.task == "goal":
            goal.append(e.iteration)

    cfg = load("or-hitl-early", {"time_limit": 60.0, "help_at": 3, "max_iterations": 30, "ask_min_iterations": 1000})
    run = FleetRun([WALLED], cfg, "native", seed=0, clock=ticking(0.05), operator=SimulatedOperator(seed=0, backend="native"),
                   orders=[1], on_effect=hear)
    (res,) = run.run()
    assert not res.success and len(goal) >= 20                   # walled in: the goal task went on long after the help
    assert asks == [("early", 3)]
    with pytest.raises(ValueError, match="help_at"):
        load("or-hitl-early", {"help_at": 0})
