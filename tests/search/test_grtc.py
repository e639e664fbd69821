"""GRTC (thesis Algorithm 1): approach states (Fig. 3.3), a planned push, refused actions, the operator source."""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import numpy as np
import pytest

from rtcjax.dynamics.world import World
from rtcjax.human.simulated import SimulatedOperator
from rtcjax.optim.subgoal import HighLevelAction, validate_action
from rtcjax.scene.gripper import ee_point
from rtcjax.search import grtc, rrt
from rtcjax.search import problem as P
from rtcjax.search.space import Propagator, full_state, search_model

from .test_search import OPEN, WALLED, box, cyl, scene

SMALL = grtc.GRTCConfig(t_overall=60.0, t_pushing=30.0, reach=rrt.RRTConfig(batch=16, m=4, capacity=512, goal_bias=0.1),
                        push=rrt.RRTConfig(batch=16, m=4, capacity=512, goal_bias=0.5))


def test_approach_states_are_where_fig_3_3_puts_them():
    obj, r, target = np.array([1.50, 0.0]), 0.03, np.array([1.50, 0.20])       # push along +y
    side, forward = grtc.approach_states(obj, r, target, yaw_now=0.1)
    for pose in (side, forward):
        ee = ee_point(pose)
        assert np.hypot(*(ee - obj)) == pytest.approx(r + 0.055, abs=1e-9)     # 0.055 m from the enclosing circle
        assert np.allclose(ee, [1.50, -0.085], atol=1e-9)                      # behind the object, on the target line
    assert forward[2] == pytest.approx(math.pi / 2)                            # facing the push direction
    assert side[2] == pytest.approx(0.0)                                       # at 90°, the turn nearer the gripper's yaw
    assert grtc.approach_states(obj, r, target, yaw_now=3.0)[0][2] == pytest.approx(math.pi)


def test_approach_states_inside_a_wall_are_dropped():
    # objects near the left wall pushed toward the right wall: the forward state's base lies beyond the wall;
    # nearer the wall the sideways state's palm overlaps it too
    poses = grtc.approach_states((1.50, 0.10), 0.03, (1.50, -0.10), yaw_now=0.0)
    assert list(grtc.clear_of_walls(OPEN, poses)) == [True, False]
    poses = grtc.approach_states((1.50, 0.25), 0.03, (1.50, -0.10), yaw_now=0.0)
    assert list(grtc.clear_of_walls(OPEN, poses)) == [False, False]
    assert grtc.clear_of_walls(OPEN, grtc.approach_states((1.40, 0.0), 0.03, (1.60, 0.0))).all()


@dataclass
class Scripted:
    """An action source that plays a fixed list (here: the part of GRTC under test is the loop, not the source)."""

    actions: list
    label: str = "scripted"

    def next(self, scene, x, message):
        self.seen = getattr(self, "seen", []) + [message]
        return self.actions.pop(0), 0.5

    def report(self, action, outcome):
        self.outcomes = getattr(self, "outcomes", []) + [outcome]


def test_invalid_actions_are_refused_and_the_reach_follows():
    src = Scripted([HighLevelAction("o1", 2.5, 0.0), HighLevelAction("wall_left", 1.3, 0.0), HighLevelAction("goal")])
    out = grtc.solve_grtc(OPEN, src, SMALL, jax.random.key(0))
    assert out.actions == 3 and out.failed_actions == 2 and out.successful_actions == 0
    assert src.seen[0] is None and "outside the shelf" in src.seen[1] and "static obstacle" in src.seen[2]
    assert len(src.outcomes) == 2 and all(o.startswith("failed: rejected") for o in src.outcomes)
    assert out.guidance_time_s == pytest.approx(1.5)
    assert out.success and out.failure is None, out.log
    assert len(out.robot_poses) == len(out.controls) + 1 and out.execution_time_s == len(out.controls) * 1.0


def test_try_reach_asks_only_when_the_reach_alone_fails():
    # open shelf: the reach alone succeeds, nobody is asked (an empty script would raise if asked)
    cfg = grtc.GRTCConfig(**{**SMALL.__dict__, "try_reach_s": 30.0})
    src = Scripted([])
    out = grtc.solve_grtc(OPEN, src, cfg, jax.random.key(0))
    assert out.success and out.actions == 0 and out.searches == 1 and out.guidance_time_s == 0.0, out.log
    assert out.log[0].startswith("try-reach: solved")
    # goal walled off: the try fails within its budget, then GRTC asks and plans the reach each answer names.
    # (Whether a named reach ends by the time limit or by a full tree, which with try-reach asks again, depends
    # on the machine's speed; either way only a failed reach makes GRTC ask, and the first ask follows the try.)
    cfg = grtc.GRTCConfig(**{**SMALL.__dict__, "t_overall": 8.0, "try_reach_s": 1.0})
    src = Scripted([HighLevelAction("goal")] * 100)
    out = grtc.solve_grtc(WALLED, src, cfg, jax.random.key(0))
    # every answer is searched but one that arrives after T_overall (a slow machine's last ask)
    late = int("arrived after T_overall" in out.log[-1])
    assert not out.success and src.seen[0] is None and out.actions >= 1, out.log
    assert out.searches == out.actions + 1 - late, out.log
    assert out.log[0].startswith("try-reach: failed") and any(line.startswith("reach: failed") for line in out.log[1:])
    assert all("could not plan the reach" in m for m in src.seen[1:]), src.seen


def test_with_try_reach_a_full_reach_tree_asks_again_and_without_it_ends_the_run():
    # the goal is walled off and the reach trees are tiny, so every reach ends early with a full tree
    tiny = grtc.GRTCConfig(**{**SMALL.__dict__, "t_overall": 30.0, "max_actions": 3,
                              "reach": rrt.RRTConfig(batch=16, m=4, capacity=64, goal_bias=0.1)})
    out = grtc.solve_grtc(WALLED, Scripted([HighLevelAction("goal")]), tiny, jax.random.key(0))
    assert out.failure == "optimisation" and out.actions == 1 and out.searches == 1, out.log   # thesis: the run ends
    src = Scripted([HighLevelAction("goal")] * 3)
    cfg = grtc.GRTCConfig(**{**tiny.__dict__, "try_reach_s": 5.0})
    out = grtc.solve_grtc(WALLED, src, cfg, jax.random.key(0))
    assert not out.success and out.actions == 3 and out.failed_actions == 3 and out.searches == 4, out.log
    assert src.seen[0] is None and all("could not plan the reach" in m for m in src.seen[1:])
    assert src.outcomes == ["failed: could not plan the reach to the goal (the search tree filled)"] * 3
    assert out.planning_time_s < 30.0                    # it stopped at max_actions, not at T_overall
    assert out.failure == "optimisation" and "max_actions" in out.log[-1]   # said so, not called a timeout


def test_a_reach_limit_sends_a_reach_that_has_not_come_back_for_the_next_action():
    # the goal is walled off and the reach tree is large: without a limit the reach would search until T_overall
    cfg = grtc.GRTCConfig(**{**SMALL.__dict__, "t_overall": 60.0, "max_actions": 2, "try_reach_s": 0.5, "reach_s": 2.0,
                             "reach": rrt.RRTConfig(batch=16, m=4, capacity=65536, goal_bias=0.1)})
    src = Scripted([HighLevelAction("goal")] * 2)
    out = grtc.solve_grtc(WALLED, src, cfg, jax.random.key(0))
    assert not out.success and out.actions == 2 and out.failed_actions == 2 and out.searches == 3, out.log
    assert src.outcomes == ["failed: could not plan the reach to the goal within the reach limit (2 s)"] * 2, src.outcomes
    assert out.planning_time_s < 20.0                     # 0.5 + 2 × 2 s of search, not T_overall
    assert out.failure == "optimisation" and "max_actions" in out.log[-1]
    with pytest.raises(ValueError, match="reach_s"):
        from rtcjax.fleet.search_solve import search_config
        search_config("grtc-hitl", 60.0, reach_s=-1.0)


def test_a_reach_asked_again_from_the_same_state_goes_on_with_its_restart_schedule():
    # the goal is walled off: every reach ends unsolved at its limit, after several trees of Luby's schedule (unit 2)
    cfg = grtc.GRTCConfig(**{**SMALL.__dict__, "reach": rrt.RRTConfig(batch=16, m=4, capacity=512, goal_bias=0.1,
                                                                      restart=2)})
    # a clock of ticks, not the wall: each reading advances 10 ms, so the searches' lengths do not depend on the machine's load
    ticks = iter(range(10**9))
    run = grtc.Runner(WALLED, cfg, jax.random.key(0), clock=lambda: 0.01 * next(ticks))
    first = run.plan(P.reach_problem(run.prop, run.x), 0.5, "reach")
    assert not first.solved and first.restarts >= 2 and first.last_tree == 1 + first.restarts, first.summary()
    again = run.plan(P.reach_problem(run.prop, run.x), 0.5, "reach")
    assert again.last_tree - again.restarts == first.last_tree        # its first tree is the one the last search cut
    run.plan(P.reach_problem(run.prop, run.x), 0.3, "try-reach")        # another kind of search neither goes on nor resets
    third = run.plan(P.reach_problem(run.prop, run.x), 0.3, "reach")
    assert third.last_tree - third.restarts == again.last_tree
    run.execute(np.array([[0.02, 0.0, 0.0, 0.0]]))                       # the state changed: a new search, from j = 1
    fresh = run.plan(P.reach_problem(run.prop, run.x), 0.3, "reach")
    assert fresh.last_tree - fresh.restarts == 1


def test_the_heuristic_and_namo_propose_no_push_that_grtc_would_refuse_unplanned():
    from rtcjax.dynamics import make_batch_model
    from rtcjax.optim.heuristic import straight_line_action

    # the blocker hugs the left wall on the way to the goal: every placement the plain heuristic draws for it
    # puts both approach states in the wall (GRTC-Heuristic used to propose such pushes 1 000 times in a row)
    corner = scene([cyl("goal", 1.62, 0.25), cyl("o1", 1.45, 0.25), box("b", 1.70, -0.05, (0.04, 0.07, 0.05), 10.0)])
    bm = make_batch_model(corner)
    x0 = bm.initial_state()[0]
    ok = lambda a: a.is_reach(corner) or grtc.approachable(corner, a)   # noqa: E731
    plain = [straight_line_action(corner, bm, x0, np.random.default_rng(i)) for i in range(10)]
    assert not any(map(ok, plain))
    src = grtc.HeuristicSource(np.random.default_rng(0))
    got = [src.next(corner, x0, "failed")[0] for _ in range(20)]
    assert all(map(ok, got)) and any(not a.is_reach(corner) for a in got)   # pushes it where it can, else reaches
    first = straight_line_action(corner, bm, x0, np.random.default_rng(3), accept=lambda s, a: True)
    assert first == plain[3]                              # accepting everything draws as the plain heuristic
    from rtcjax.search.namo import namo_plan
    r = corner.robot
    plans = [namo_plan(corner, (r.x, r.y, r.yaw), np.random.default_rng(i)) for i in range(5)]
    assert all(p is None or all(map(ok, p)) for p in plans)   # NAMO too: no place GRTC cannot push to (none here)


def test_a_push_plan_moves_the_named_object_into_its_region():
    sc = scene([cyl("goal", 1.72, 0.20), cyl("o1", 1.40, -0.05), box("b", 1.70, -0.20, (0.04, 0.07, 0.05), 10.0)])
    bm = search_model(sc)
    target = (1.40, 0.12)
    poses = grtc.approach_states((1.40, -0.05), 0.03, target, yaw_now=0.0)
    slot = int(bm.slots[0][1])
    start = full_state(bm, robot=poses[1])                                   # at the forward approach state
    pr = P.push_problem(Propagator(bm), start, slot, target, tol=0.1)
    res = rrt.plan(pr, SMALL.push, jax.random.key(2), P.any_of(P.time_limit(60.0), P.solved()))
    assert res.solved, res.summary()
    w = World(bm)
    w.data.qpos[:] = start[: bm.nq]
    for u in res.controls:
        rep = w.step(u)
    o = bm.object_poses(rep.x)[slot]
    assert np.hypot(o[0] - target[0], o[1] - target[1]) <= 0.1
    assert np.hypot(o[0] - 1.40, o[1] + 0.05) > 0.05                        # it moved
    assert np.abs(res.controls[:, :3]).max() <= 0.1 + 1e-12 and np.all(res.controls[:, 3] == 0.0)


def test_the_operator_source_asks_as_or_hitl_does():
    op = SimulatedOperator(seed=1)
    src = grtc.OperatorSource(op, order=7)
    bm = search_model(OPEN)
    act, took = src.next(OPEN, bm.initial_state()[0], None)
    assert src.label == "simulated" and took > 0
    assert validate_action(OPEN, act) == act
    assert act.is_reach(OPEN)                                                 # nothing blocks the straight reach here
    src.report(act, "done")
    assert op.log == [(0, act, "done")]


def test_namo_plans_the_blocker_out_of_the_swept_volume():
    from rtcjax.optim.heuristic import swept_volume
    from rtcjax.scene.geometry import overlaps
    from rtcjax.search.namo import namo_plan

    r = OPEN.robot
    assert namo_plan(OPEN, (r.x, r.y, r.yaw), np.random.default_rng(0)) == []      # nothing in the way: reach at once
    blocked = scene([cyl("goal", 1.62, 0.0), cyl("o1", 1.42, 0.0), box("b", 1.70, 0.20, (0.04, 0.07, 0.05), 10.0)])
    plan = namo_plan(blocked, (r.x, r.y, r.yaw), np.random.default_rng(0))
    assert [a.object for a in plan] == ["o1"]
    validate_action(blocked, plan[0])
    moved = blocked.objects[1].footprint(x=plan[0].x, y=plan[0].y)
    assert not any(overlaps(moved, v) for v in swept_volume(blocked, (r.x, r.y, r.yaw), (1.62, 0.0)))
    assert namo_plan(blocked, (r.x, r.y, r.yaw), np.random.default_rng(0), max_pops=0) is None


def test_the_simulated_operator_considers_only_accepted_pushes():
    from rtcjax.human.operator import HelpRequest

    blocked = scene([cyl("goal", 1.62, 0.0), cyl("o1", 1.42, 0.0), box("b", 1.70, 0.20, (0.04, 0.07, 0.05), 10.0)])
    req = HelpRequest(0, blocked)
    assert not SimulatedOperator(seed=0).choose(req).is_reach(blocked)            # it would push the blocker
    assert SimulatedOperator(seed=0, accept=lambda s, a: False).choose(req).is_reach(blocked)
    got = SimulatedOperator(seed=0, accept=grtc.approachable).choose(req)
    assert got.is_reach(blocked) or grtc.approachable(blocked, got)
