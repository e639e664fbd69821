"""The fleet step: R robots advance together, and no robot's result depends on its batch-mates."""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.human import Answer, HighLevelAction
from rtcjax.optim import step as S
from rtcjax.optim.phases import PHASES, Phase
from rtcjax.optim.planners import PLANNERS, default_config, load
from rtcjax.fleet.solve import PlannerConfig, order_id, solve, solve_fleet
from rtcjax.scene.random import random_scene
from tests.optim.test_planner import BLOCKED, WALLED, cyl, box, scene, ticking


@pytest.fixture(scope="module")
def ch4_scenes():
    return [random_scene("ch4", s) for s in range(8)]


def test_eight_scenes_together_match_each_solved_alone_bit_for_bit(ch4_scenes):
    cfg = PlannerConfig(time_limit=60.0, max_iterations=40)
    # with world noise: 8 robots execute their first knots together, their worlds stepping on threads
    together = solve_fleet(ch4_scenes, cfg, backend="native", seed=5, clock=ticking(), world_noise=0.02)
    alone = [solve(s, cfg, backend="native", seed=5, clock=ticking(), world_noise=0.02) for s in ch4_scenes]
    assert sum(r.iterations for r in alone) > 0          # some scenes needed the optimiser
    for a, t in zip(alone, together):
        assert (a.success, a.failure, a.iterations, a.restarts) == (t.success, t.failure, t.iterations, t.restarts)
        np.testing.assert_array_equal(np.asarray(a.controls), np.asarray(t.controls))
        np.testing.assert_array_equal(np.asarray(a.robot_poses), np.asarray(t.robot_poses))
    # ... and in another order, with other batch-mates
    again = solve_fleet(ch4_scenes[5:1:-1], cfg, backend="native", seed=5, clock=ticking(), world_noise=0.02)
    for a, t in zip(alone[5:1:-1], again):
        assert a.iterations == t.iterations
        np.testing.assert_array_equal(np.asarray(a.controls), np.asarray(t.controls))


def test_the_seed_changes_the_plan(ch4_scenes):
    cfg = PlannerConfig(time_limit=60.0, max_iterations=40)
    s = next(sc for sc, r in zip(ch4_scenes, solve_fleet(ch4_scenes, cfg, backend="native", seed=5, clock=ticking()))
             if r.iterations > 0)
    a = solve(s, cfg, backend="native", seed=5, clock=ticking())
    b = solve(s, cfg, backend="native", seed=6, clock=ticking())
    assert a.controls != b.controls


def test_order_id_depends_on_the_scene_only(ch4_scenes):
    assert order_id(ch4_scenes[0]) == order_id(random_scene("ch4", 0))
    assert len({order_id(s) for s in ch4_scenes}) == len(ch4_scenes)


# a walled-in goal (never solvable) next to a shelf the robot can solve only by iterating
WALLED_2 = scene([cyl("goal", 0.55, 0.0), box("f", 0.47, 0.0, m=1000), box("l", 0.55, 0.11, m=1000), box("r", 0.55, -0.11, m=1000)])


def test_a_waiting_robot_does_not_stop_the_others_step_level():
    """Robot 0 asks and is never answered; robot 1 keeps iterating (its asks are answered at once)."""
    bm = make_batch_model([WALLED, WALLED_2])
    cfg = load("or-hitl-adaptive", {"time_limit": 1e6, "ask_min_iterations": 2})
    fleet = S.Fleet.make(bm, cfg, "native")
    fs = S.init(fleet, bm.initial_state(), [1, 2], 0)
    clock = ticking()
    waiting_since = None
    for _ in range(60):
        fs, eff = S.step(fleet, fs, clock)
        for e in eff:
            if isinstance(e, S.Ask) and e.robot == 0 and waiting_since is None:
                waiting_since = (int(fs.robots.iterations[0]), int(fs.robots.iterations[1]))
            elif isinstance(e, S.Ask) and e.robot == 1:
                fs, _ = S.answer(fleet, fs, 1, HighLevelAction("goal"), 1.0, 1)
        assert not any(isinstance(e, S.Execute) for e in eff)
    assert waiting_since is not None
    assert fs.robots.phase[0] == Phase.WAITING and fs.robots.iterations[0] == waiting_since[0]
    assert fs.robots.iterations[1] >= waiting_since[1] + 20
    assert fs.robots.inputs[1] >= 1 and fs.robots.inputs[0] == 0


class SlowForRobot0:
    """A person who takes ``delay_s`` (real seconds) to answer robot 0 and answers others at once."""

    simulated = False

    def __init__(self, delay_s):
        self.delay_s, self.asked = delay_s, []

    async def ask(self, request):
        t0 = time.monotonic()
        self.asked.append((request.robot, t0))
        if request.robot == 0:
            await asyncio.sleep(self.delay_s)
        return Answer(HighLevelAction("goal"), time.monotonic() - t0, "person")

    def report(self, robot, action, outcome):
        pass


def test_a_waiting_robot_does_not_stop_the_others_in_the_driver():
    op = SlowForRobot0(1.5)
    events = []   # (wall time, robot, phase) and (wall time, robot, "iter")
    cfg = load("or-hitl-adaptive", {"time_limit": 6.0, "ask_min_iterations": 2})
    solve_fleet([WALLED, WALLED_2], cfg, backend="native", operator=op, orders=[1, 2],
                log=lambda line: events.append((time.monotonic(), line)),
                on_update=lambda r, phase, sc, plan: events.append((time.monotonic(), f"robot {r} {phase}")))
    t_wait = next(t for t, e in events if e == "robot 0 waiting")
    t_back = next(t for t, e in events if t > t_wait and e.startswith("robot 0 ") and e != "robot 0 waiting")
    assert t_back - t_wait >= 1.4
    during = [e for t, e in events if t_wait < t < t_back and e.startswith("robot 1: iter")]
    assert len(during) >= 3


def test_registry_builds_every_planner_and_refuses_unknown_settings():
    assert set(PLANNERS) == {"autonomous", "ol-autonomous", "or-hitl-adaptive", "or-hitl-fixed", "adaptive-heuristic", "or-hitl-sampled", "or-hitl-early",
                             "pgf"}
    assert default_config("pgf").policy.ask == "gain"
    assert default_config("or-hitl-sampled").policy.ask == "sampled"
    assert default_config("or-hitl-early").policy.ask == "early"
    assert not default_config("ol-autonomous").policy.online
    assert default_config("or-hitl-fixed").policy.ask == "timeout"
    assert default_config("adaptive-heuristic").policy.answerer == "heuristic"
    assert load("autonomous", {"time_limit": 5.0}).time_limit == 5.0
    with pytest.raises(ValueError, match="unknown setting 'time_limt'"):
        load("autonomous", {"time_limt": 5.0})
    with pytest.raises(ValueError, match="unknown planner"):
        load("rrt")
    assert PHASES == ("planning", "executing", "backing-off", "waiting", "done", "failed")


def test_robots_that_end_early_leave_the_others_running():
    """A free shelf is done after its 8 knots; the blocked one keeps its own count of iterations."""
    from tests.optim.test_planner import FREE

    stats: dict = {}
    t = time.perf_counter()
    res = solve_fleet([FREE, BLOCKED], PlannerConfig(time_limit=30.0), backend="native", clock=ticking(), stats=stats)
    wall = time.perf_counter() - t
    assert res[0].success and res[0].iterations == 0 and res[0].execution_time_s == pytest.approx(3.0)
    assert res[1].success and res[1].iterations >= 1
    # what `rtc bench plan` reports as "in calls": the engine's share of the run, never more than the run
    assert stats["rollouts"] > 0 and stats["steps"] >= 8 and 0 < stats["call_s"] < wall
    assert 0 < stats["calls"] <= stats["rollouts"] == stats["worlds_run"]     # native pads nothing


def test_a_robot_whose_world_goes_unstable_fails_that_order_and_the_others_go_on():
    from tests.optim.test_planner import FREE

    bm = make_batch_model([FREE, FREE])
    fleet = S.Fleet.make(bm, PlannerConfig(time_limit=30.0), "native")
    fs = S.init(fleet, bm.initial_state(), [1, 2], 0)
    fs, eff = S.step(fleet, fs, ticking())
    ex = {e.robot: e for e in eff if isinstance(e, S.Execute)}
    assert set(ex) == {0, 1}
    from rtcjax.dynamics.world import World

    worlds = [World(bm, robot=r) for r in range(2)]
    reports = {r: worlds[r].step(ex[r].control) for r in (0, 1)}
    bad = reports[0]
    reports[0] = type(bad)(**{**bad.__dict__, "unstable": True})
    fs, eff = S.observe(fleet, fs, reports)
    assert [(e.robot, e.failure) for e in eff if isinstance(e, S.Finished)] == [(0, "unstable")]
    assert fs.robots.phase[0] == Phase.FAILED and fs.robots.phase[1] == Phase.PLANNING
    fs, eff = S.step(fleet, fs, ticking())
    assert [e.robot for e in eff if isinstance(e, S.Execute)] == [1]


class NeverAnswers:
    """An operator who closed the console: the request never comes back."""

    simulated = False

    async def ask(self, request):
        await asyncio.Event().wait()

    def report(self, robot, action, outcome):
        pass


def test_an_operator_who_never_answers_costs_the_robot_its_time_limit_not_the_fleet_its_progress():
    from tests.optim.test_planner import FREE

    t0 = time.monotonic()
    cfg = load("or-hitl-adaptive", {"time_limit": 3.0, "ask_min_iterations": 2})
    walled, free = solve_fleet([WALLED, FREE], cfg, backend="native", operator=NeverAnswers())
    assert free.success and not walled.success and walled.failure == "timeout"
    assert walled.first_help_iteration is not None and walled.human_time_s > 0
    assert walled.total_time_s == pytest.approx(3.0, abs=0.5)
    assert time.monotonic() - t0 < 30


def _asks_and_restarts(cfg, answer, steps=120):
    """WALLED (never solvable) on its own: every Ask answered at once with ``answer``; (asks, restarts, reports)."""
    bm = make_batch_model([WALLED])
    fleet = S.Fleet.make(bm, cfg, "native")
    fs = S.init(fleet, bm.initial_state(), [1], 0)
    clock, asks, reports = ticking(), 0, []
    for _ in range(steps):
        fs, eff = S.step(fleet, fs, clock)
        for e in eff:
            if isinstance(e, S.Ask):
                asks += 1
                fs, more = S.answer(fleet, fs, 0, answer, 1.0, 1)
                eff = eff + more
        reports += [e for e in eff if isinstance(e, S.Report)]
        assert fs.robots.phase[0] in (Phase.PLANNING, Phase.WAITING)   # walled in: no plan to execute, ever
    return fs, asks, reports


def test_an_order_with_its_help_spent_asks_no_more_and_restarts_as_autonomous():
    """max_help: after that many answered inputs the robot plans on as autonomous does (restarts at repeated local
    minima); without the cap the same robot keeps asking."""
    base = {"time_limit": 1e6, "ask_min_iterations": 2}
    goal = HighLevelAction("goal")
    _, uncapped, _ = _asks_and_restarts(load("or-hitl-adaptive", base), goal)
    fs, capped, _ = _asks_and_restarts(load("or-hitl-adaptive", {**base, "max_help": 2}), goal)
    assert uncapped > 4 and capped == 2
    assert fs.robots.inputs[0] == 2 and fs.robots.restarts[0] >= 2 and fs.robots.phase[0] == Phase.PLANNING
    _, none, _ = _asks_and_restarts(load("or-hitl-adaptive", {**base, "max_help": 0}), goal)
    assert none == 0


def test_a_push_the_robot_is_stuck_on_after_its_last_input_is_given_up_for_the_goal():
    """The last input is a push of a 1000 kg box it cannot move: at its next local minimum the push is reported
    failed and the robot goes back to its goal (the reach), asking no one."""
    base = {"time_limit": 1e6, "ask_min_iterations": 2, "max_help": 1}
    fs, asks, reports = _asks_and_restarts(load("or-hitl-adaptive", base), HighLevelAction("f", 0.30, 0.0))
    assert asks == 1 and fs.robots.inputs[0] == 1
    assert [r.outcome for r in reports][:1] == ["failed: the push could not be planned"]
    assert fs.actions[0] is None and fs.robots.failed_inputs[0] == 1


def test_max_help_must_be_a_whole_number_of_inputs():
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="max_help must be a whole number"):
            PlannerConfig(max_help=bad)


def test_planner_settings_from_text_take_their_fields_types_and_refuse_what_they_cannot_be():
    from rtcjax.optim.planners import parse_settings

    got = parse_settings(["restart_growth=1.5", "restart_fresh_every=2", "gate_minima=TRUE", "max_help=3",
                          "max_iterations=none", " bid_window = 0.5 "])
    assert got == {"restart_growth": 1.5, "restart_fresh_every": 2, "gate_minima": True, "max_help": 3,
                   "max_iterations": None, "bid_window": 0.5}
    assert type(got["restart_fresh_every"]) is int and type(got["max_help"]) is int
    assert load("pgf", got).restart_growth == 1.5
    for bad, words in [(["cost=1"], "unknown planner setting 'cost'"), (["=1"], "not KEY=VALUE"),
                       (["help_at=2.5"], "not a int"), (["plan_while_queued=1"], "not a bool")]:
        with pytest.raises(ValueError, match=words):
            parse_settings(bad)
