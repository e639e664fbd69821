"""OR-HITL planners with a simulated operator and the straight-line heuristic, on the native engine."""

from __future__ import annotations

import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.human import HighLevelAction
from rtcjax.human.simulated import SimulatedOperator
from rtcjax.optim.heuristic import first_blocker, straight_line_action, swept_volume
from rtcjax.fleet.solve import PlannerConfig, solve
from rtcjax.scene.geometry import overlaps
from rtcjax.scene.random import random_scene
from tests.optim.test_planner import BLOCKED, FREE, WALLED, ticking

import numpy as np


class ScriptedOperator:
    """A person's answers, given in advance (a real `Operator`: ask/report/simulated)."""

    simulated = True

    def __init__(self, answers):
        self.answers = list(answers)
        self.asked = []
        self.reports = []

    async def ask(self, request):
        from rtcjax.human import Answer

        self.asked.append(request)
        return Answer(self.answers[min(len(self.asked), len(self.answers)) - 1], 1.0, "simulated")

    def report(self, robot, action, outcome):
        self.reports.append((action, outcome))


def test_heuristic_finds_the_blocker_and_a_place_outside_the_swept_volume():
    bm = make_batch_model(BLOCKED)
    x0 = bm.initial_state()[0]
    assert BLOCKED.objects[first_blocker(bm, x0)].name == "a"
    act = straight_line_action(BLOCKED, bm, x0, np.random.default_rng(0))
    assert act.object == "a"
    moved = BLOCKED.objects[1].footprint(x=act.x, y=act.y)
    goal = BLOCKED.objects[0]
    assert not any(overlaps(moved, r) for r in swept_volume(BLOCKED, bm.robot_pose(x0), (goal.x, goal.y)))
    assert abs(act.x - 0.42) <= 0.30 + 1e-9 and abs(act.y) <= 0.30 + 1e-9
    # a free path has no blocker: the heuristic says reach now
    bmf = make_batch_model(FREE)
    assert first_blocker(bmf, bmf.initial_state()[0]) is None
    assert straight_line_action(FREE, bmf, bmf.initial_state()[0], np.random.default_rng(0)).is_reach(FREE)


def test_an_action_makes_a_stalled_planner_succeed():
    s = random_scene("ch4", 55)           # the first ch4 scene (of seeds 0, 1, …) where autonomous is stuck after 12 iterations
                                          # and the simulated operator's help solves it within the same 12
    bm = make_batch_model(s)
    lines = []
    auto = solve(s, PlannerConfig(time_limit=120, max_iterations=12), backend="native", bm=bm, log=lines.append)
    assert not auto.success and auto.failure == "optimisation"
    assert any("local-min" in l for l in lines)
    op = SimulatedOperator(seed=0)
    hitl = solve(s, PlannerConfig(planner="or-hitl-adaptive", time_limit=120, max_iterations=12, ask_min_iterations=2),
                 backend="native", bm=bm, operator=op)
    assert hitl.success, hitl.failure
    assert hitl.human_inputs >= 1 and hitl.operator == "simulated"
    assert hitl.human_time_s > 0 and hitl.first_help_iteration is not None


def test_adaptive_asks_on_an_unsolvable_scene_and_never_on_a_free_path():
    op = SimulatedOperator({0: make_batch_model(WALLED)}, seed=0)
    r = solve(WALLED, PlannerConfig(planner="or-hitl-adaptive", time_limit=6.0), backend="native", operator=op, clock=ticking(0.05))
    assert not r.success and r.human_inputs >= 1
    op2 = SimulatedOperator({0: make_batch_model(FREE)}, seed=0)
    r2 = solve(FREE, PlannerConfig(planner="or-hitl-adaptive", time_limit=30.0), backend="native", operator=op2)
    assert r2.success and r2.human_inputs == 0 and r2.human_time_s == 0.0 and r2.first_help_iteration is None


def test_a_push_that_cannot_be_done_is_reported_failed_and_the_operator_asked_again():
    # 'f' weighs 1000 kg: no push can move it, so the push phase stalls
    op = ScriptedOperator([HighLevelAction("f", 0.35, 0.25)])
    r = solve(WALLED, PlannerConfig(planner="or-hitl-adaptive", time_limit=8.0), backend="native", operator=op, clock=ticking(0.05))
    assert not r.success
    assert len(op.asked) >= 2
    assert any(o.startswith("failed") for _, o in op.reports)
    assert op.asked[1].message == "push of f failed"
    assert r.failed_inputs >= 1 and r.human_inputs == len(op.asked)


def test_an_invalid_answer_is_refused_and_asked_again():
    op = ScriptedOperator([HighLevelAction("wall_left", 0.3, 0.0), HighLevelAction("goal")])
    r = solve(WALLED, PlannerConfig(planner="or-hitl-adaptive", time_limit=4.0), backend="native", operator=op, clock=ticking(0.05))
    assert op.reports[0][1].startswith("rejected: 'wall_left' is a static obstacle")
    assert r.failed_inputs >= 1


def test_fixed_asks_after_z_seconds_without_success():
    op = ScriptedOperator([HighLevelAction("goal")])
    r = solve(WALLED, PlannerConfig(planner="or-hitl-fixed", help_after=1.0, time_limit=4.0), backend="native", operator=op, clock=ticking(0.05))
    assert len(op.asked) >= 2 and all(q.reason == "timeout" for q in op.asked)
    # iterations between asks: 1 s of ticking clock at ≈ 0.1 s per iteration
    assert r.first_help_iteration is not None and r.first_help_iteration >= 5


def test_or_hitl_needs_an_operator():
    with pytest.raises(ValueError, match="needs an operator"):
        solve(FREE, PlannerConfig(planner="or-hitl-adaptive"), backend="native")


def test_simulated_operator_is_reproducible_and_can_be_poor():
    bm = make_batch_model(BLOCKED)
    from rtcjax.human.operator import HelpRequest

    a = SimulatedOperator({0: bm}, seed=4).choose(HelpRequest(0, BLOCKED))
    b = SimulatedOperator({0: bm}, seed=4).choose(HelpRequest(0, BLOCKED))
    assert a == b and a.object == "a"
    poor = SimulatedOperator({0: bm}, seed=1, poor=1.0)
    choices = {poor.choose(HelpRequest(0, BLOCKED)).object for _ in range(6)}
    assert choices <= {"a", "b"} and len(choices) >= 1
    with pytest.raises(ValueError):
        SimulatedOperator({0: bm}, poor=1.5)


def test_simulated_operator_that_gives_up_drops_an_object_after_failed_pushes():
    """give_up=2: two failed pushes of the blocker (no action done since) and it reaches instead; a done action
    or a new problem forgets the count; without give_up it proposes the same blocker whatever it hears."""
    bm = make_batch_model(BLOCKED)
    from rtcjax.human.operator import HelpRequest

    ask = lambda op, order=0: op.choose(HelpRequest(0, BLOCKED, order=order))
    stubborn = SimulatedOperator({0: bm}, seed=4)
    heeds = SimulatedOperator({0: bm}, seed=4, give_up=2)
    for op in (stubborn, heeds):
        first = ask(op)
        assert first.object == "a"
        op.report(0, first, "failed: could not plan the push of a")
        assert ask(op).object == "a"          # one failure is not enough
        op.report(0, first, "failed: could not plan the push of a")
    assert ask(stubborn).object == "a"
    assert ask(heeds).is_reach(BLOCKED) and heeds.dropped(0) == {"a"}
    heeds.report(0, HighLevelAction("b", 0.0, 0.0), "done")     # any done action: the state is new
    assert heeds.dropped(0) == set() and ask(heeds).object == "a"
    for _ in range(2):
        heeds.report(0, first, "failed: could not plan the push of a")
    assert heeds.dropped(0) == {"a"}
    assert ask(heeds, order=1).object == "a" and heeds.dropped(0) == set()   # another problem: counts reset
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="give_up"):
            SimulatedOperator({0: bm}, give_up=bad)
    assert SimulatedOperator({0: bm}, give_up=0).give_up is None   # 0, as `--operator-give-up 0`: never


def test_simulated_operator_that_gives_up_pushes_after_failed_reaches_while_a_push_is_left():
    bm = make_batch_model(BLOCKED)
    from rtcjax.human.operator import HelpRequest

    op = SimulatedOperator({0: bm}, seed=4, give_up=2)
    op.score = lambda bm, scene, x0, acts: np.array([0.0 if a.is_reach(scene) else 1.0 for a in acts])  # reach first
    ask = lambda: op.choose(HelpRequest(0, BLOCKED))
    reach = ask()
    assert reach.is_reach(BLOCKED)
    op.report(0, reach, "failed: could not plan the reach to the goal within the reach limit (20 s)")
    assert ask().is_reach(BLOCKED)                        # one failure is not enough
    op.report(0, reach, "failed: could not plan the reach to the goal within the reach limit (20 s)")
    push = ask()
    assert not push.is_reach(BLOCKED) and push.object == "a"
    for _ in range(2):
        op.report(0, push, "failed: could not plan the push of a")
    assert ask().is_reach(BLOCKED)                        # no push left: at worst the reach
