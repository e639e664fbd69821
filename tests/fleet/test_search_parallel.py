"""GRTC-HITL robots sharing one operator (thesis Table 3.2): a robot that asks while the operator
answers another waits for it, the wait counts in its time and is reported apart; alone it is zero.

Real engine (native), the small open-shelf scene of tests/search, a simulated operator with a
fixed response time (sigma 0) so the expected waits are exact."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from rtcjax.fleet.search_parallel import share_operator, solve_shared
from rtcjax.fleet.search_solve import solve_search
from rtcjax.human.simulated import SimulatedOperator
from rtcjax.search import grtc
from tests.search.test_cli_search import FIELDS

from ..search.test_search import OPEN

SLOW = 20.0   # s: the slow operator's every answer (simulated)


def slow_operator(seed: int = 0) -> SimulatedOperator:
    return SimulatedOperator(seed=seed, median_s=SLOW, sigma=0.0, accept=grtc.approachable)


@pytest.fixture(scope="module")
def pair():
    return solve_shared([OPEN, OPEN], slow_operator(), time_limit=60.0, seeds=[0, 1])


def test_two_robots_asking_at_once_one_waits_the_others_answer(pair):
    a, b = pair.results
    # both ask for their first action at t = 0; on the open shelf the operator says "reach" to each, once
    assert a.human_inputs == b.human_inputs == 1
    assert a.queued_time_s == 0.0
    assert b.queued_time_s == pytest.approx(SLOW, abs=1e-9)          # the whole of robot 0's answer
    assert a.guidance_time_s == b.guidance_time_s == pytest.approx(SLOW)
    assert pair.bookings == [(0.0, SLOW, 0), (SLOW, 2 * SLOW, 1)]    # the operator answered them one after the other
    for r in (a, b):                                                 # the wait is counted in the total, apart
        assert r.total_time_s == pytest.approx(r.planning_time_s + r.guidance_time_s + r.queued_time_s + r.execution_time_s)
    assert b.total_time_s > a.total_time_s + SLOW - 5.0
    assert a.success and b.success, (a.failure, b.failure)


def test_results_keep_the_rtc_solve_contract(pair):
    for r in pair.results:
        d = r.to_json()
        assert set(FIELDS) | {"queued_time_s"} <= set(d)
        assert d["planner"] == "grtc-hitl" and d["operator"] == "simulated" and d["backend"] == "native"
        assert d["failure"] is None and d["success"] is True and d["planning_time_s"] > 0


def test_individually_the_wait_is_zero_and_equals_rtc_solve():
    one = solve_shared([OPEN], slow_operator(), time_limit=60.0, seeds=[1]).results[0]
    ref = solve_search(OPEN, "grtc-hitl", time_limit=60.0, seed=1, operator=slow_operator())
    assert one.queued_time_s == 0.0 and ref.queued_time_s == 0.0
    assert one.success == ref.success and one.human_inputs == ref.human_inputs
    assert one.guidance_time_s == ref.guidance_time_s == pytest.approx(SLOW)
    assert one.controls == ref.controls                                # same key, same search, same plan


def test_a_wait_longer_than_the_limit_is_a_timeout():
    # the third robot in the queue would get its answer at 3·SLOW s, past a 50 s limit
    res = solve_shared([OPEN, OPEN, OPEN], slow_operator(), time_limit=50.0, seeds=[0, 1, 2]).results
    assert [r.queued_time_s for r in res] == pytest.approx([0.0, SLOW, 2 * SLOW])
    assert res[0].success and res[1].success
    assert not res[2].success and res[2].failure == "timeout" and res[2].execution_time_s == 0.0


# -- the scheduler alone: requests served in the order of their times on the common clock ------
@dataclass
class Req:
    t_s: float


def robot(ask_at: list[float], seen: list):
    """A robot that asks at the given times of its own timeline and records the replies."""
    for t in ask_at:
        reply = yield Req(t)
        seen.append(reply)
    return seen


def test_requests_are_served_by_time_not_by_who_computed_first():
    seen = [[], [], []]
    # robot 0 asks at 5 s; robot 1 (stepped after it) at 3 s; robot 2 at 20 s, after the operator is free again
    steps = [robot([5.0], seen[0]), robot([3.0], seen[1]), robot([20.0], seen[2])]
    out = share_operator(steps, lambda i, req: (f"a{i}", 4.0))
    assert out == seen
    assert seen[1][0].waited_s == 0.0                   # first in time: answered 3 → 7
    assert seen[0][0].waited_s == pytest.approx(2.0)    # asked at 5, operator free at 7
    assert seen[2][0].waited_s == 0.0                   # the operator was idle from 11
    assert [r[0].action for r in seen] == ["a0", "a1", "a2"] and all(r[0].took_s == 4.0 for r in seen)


def test_a_switch_cost_is_paid_only_when_the_operator_changes_robot():
    seen = [[], []]
    # robot 0 asks at 0 and again the instant its answer arrives (2 s); robot 1 asks at 1 s
    out = share_operator([robot([0.0, 2.0], seen[0]), robot([1.0], seen[1])], lambda i, req: (None, 2.0), switch_s=3.0)
    assert out == seen
    (r00, r01), (r10,) = seen
    assert (r00.took_s, r00.waited_s) == (2.0, 0.0)               # the first answer: no robot before it
    assert (r10.took_s, r10.waited_s) == (5.0, 1.0)               # 2 → 7, after switching from robot 0
    assert (r01.took_s, r01.waited_s) == (5.0, 5.0)               # 7 → 12, switching back


def test_a_request_from_the_past_is_refused():
    with pytest.raises(RuntimeError, match="before its clock"):
        share_operator([robot([0.0, 0.0], [])], lambda i, req: (None, 2.0))


def test_a_request_queued_past_its_robots_t_overall_expires_and_costs_the_operator_nothing():
    # three robots ask at t = 0 for a 20 s answer with 30 s each: the first is served, the second's answer is cut at
    # its limit (30 s), the third's request is still queued at 30 s and expires unbooked
    three = solve_shared([OPEN] * 3, slow_operator(), time_limit=30.0, seeds=[0, 1, 2])
    a, b, c = three.results
    assert a.success and not b.success and not c.success
    assert three.bookings == [(0.0, SLOW, 0), (SLOW, 30.0, 1)]
    assert b.guidance_time_s == pytest.approx(10.0) and c.guidance_time_s == 0.0 and c.queued_time_s == pytest.approx(30.0)
    assert max(r.total_time_s - r.execution_time_s for r in (b, c)) <= 30.0 + 1e-9
