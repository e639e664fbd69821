"""The optimiser and the online/open-loop planners on scenes they must solve or must fail.

All on the native engine (no compile); scenes are small and hand-made.
"""

from __future__ import annotations

import itertools

import jax
import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.optim import costs as C
from rtcjax.optim import initial
from rtcjax.optim import trajopt as T
from rtcjax.fleet.solve import PlannerConfig, solve
from rtcjax.scene import from_dict

SHELF = {"x_min": 0.20, "x_max": 0.595, "y_min": -0.405, "y_max": 0.405, "wall_thickness": 0.01, "wall_height": 0.31}


def cyl(n, x, y, m=1.0):
    return {"name": n, "shape": "cylinder", "radius": 0.03, "half_height": 0.05, "mass": m, "friction": 0.3, "x": x, "y": y, "yaw": 0.0}


def box(n, x, y, yaw=0.0, m=2.0):
    return {"name": n, "shape": "box", "half_extents": [0.04, 0.07, 0.05], "mass": m, "friction": 0.5, "x": x, "y": y, "yaw": yaw}


def scene(objs):
    return from_dict({"version": 1, "shelf": SHELF, "robot": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "goal": "goal", "objects": objs})


FREE = scene([cyl("goal", 0.50, 0.0), cyl("a", 0.30, 0.33), box("b", 0.45, -0.30)])
BLOCKED = scene([cyl("goal", 0.55, 0.0), cyl("a", 0.42, 0.0), box("b", 0.45, -0.30)])
# heavy boxes (1000 kg: support friction far beyond the gripper's 250 N) wall the goal in
WALLED = scene([cyl("goal", 0.55, 0.0), box("f", 0.47, 0.0, m=1000), box("l", 0.55, 0.11, m=1000), box("r", 0.55, -0.11, m=1000)])


def ticking(step=1e-3):
    """A deterministic planning clock: each reading advances ``step`` seconds."""
    c = itertools.count()
    return lambda: next(c) * step


def test_free_path_is_solved_by_the_initial_trajectory_alone():
    r = solve(FREE, PlannerConfig(time_limit=30), backend="native")
    assert r.success and r.failure is None
    assert r.iterations == 0
    assert r.execution_time_s == pytest.approx(3.0)
    assert r.cost["total"] <= 70.0


@pytest.mark.parametrize("update", ["greedy", "mppi"])
def test_optimiser_strictly_lowers_the_cost_with_one_blocker(update):
    from rtcjax.optim.batch import Core
    from rtcjax.optim.stall import stall_init

    bm = make_batch_model(BLOCKED)
    task = C.reach_task(bm)
    x0 = bm.initial_state()
    cfg = T.OptConfig(update=update)
    core = Core(bm, "native", C.CostConfig(), cfg)
    u0 = initial.reach(bm.robot_pose(x0[0]), bm.object_poses(x0[0])[bm.goal_slot[0], :2])[None]
    on, n = np.ones(1, bool), np.full(1, 8)
    bd, ok = core.evaluate(x0, u0, on, task, n)
    st = T.start(u0, bd, ok)
    assert not st.success[0] and st.cost[0] > 70.0        # the straight reach shoves the blocker into the goal
    c0 = float(st.cost[0])
    keys, stall = T.robot_keys(0, [0]), stall_init(st.mean_cost)
    history = [c0]
    for _ in range(8):
        st, stall, _, keys = core.iterate(x0, st, stall, keys, on, task, n)
        history.append(float(st.cost[0]))
    assert all(b <= a for a, b in zip(history, history[1:]))  # the best never gets worse
    assert history[-1] < c0
    assert int(st.iteration[0]) == 8


def test_proposals_respect_limits_and_keep_the_current_trajectory():
    mean = np.zeros((2, 8, 4))
    mean[..., 0] = 0.249
    mean[..., 3] = 1.0
    st = T.OptState(jax.numpy.asarray(mean, "float32"), *([None] * 6))
    keys = T.robot_keys(1, [0, 1])
    cand, new_keys = T.ask(keys, st, T.OptConfig(k=15), np.array([True, False]))
    cand = np.asarray(cand)
    assert cand.shape == (2, 15, 8, 4)
    assert np.abs(cand[..., :2]).max() <= 0.25 + 1e-6 and np.abs(cand[..., 2]).max() <= 1.0
    np.testing.assert_allclose(cand[:, 0], mean, atol=1e-7)
    np.testing.assert_array_equal(cand[..., 3], 1.0)             # the gripper channel is not perturbed
    assert np.std(cand[:, 1:, :, 1]) == pytest.approx(0.04, rel=0.2)
    # only the active robot's key advances; each robot's draws come from its own key
    assert not np.array_equal(new_keys[0], keys[0]) and np.array_equal(new_keys[1], keys[1])
    alone, _ = T.ask(keys[1:], T.OptState(st.mean[1:], *([None] * 6)), T.OptConfig(k=15), np.array([True]))
    np.testing.assert_array_equal(np.asarray(alone)[0], cand[1])


def test_walled_in_goal_fails_with_timeout_inside_its_limit():
    r = solve(WALLED, PlannerConfig(time_limit=3.0), backend="native")
    assert not r.success and r.failure == "timeout"
    assert r.total_time_s <= 3.0 + 1.0       # stops at the first check past the limit
    assert r.iterations > 0


def test_max_iterations_gives_an_optimisation_failure():
    r = solve(WALLED, PlannerConfig(time_limit=60.0, max_iterations=3), backend="native")
    assert r.failure == "optimisation" and r.iterations == 3


def test_same_seed_same_result():
    kw = dict(backend="native", seed=3, world_noise=0.05, clock=ticking())
    a = solve(BLOCKED, PlannerConfig(time_limit=20), **kw)
    kw["clock"] = ticking()
    b = solve(BLOCKED, PlannerConfig(time_limit=20), **kw)
    assert a.success == b.success and a.iterations == b.iterations
    np.testing.assert_array_equal(np.asarray(a.controls), np.asarray(b.controls))


def test_bad_planner_config_is_rejected():
    with pytest.raises(ValueError, match="unknown planner"):
        PlannerConfig(planner="rrt")
    with pytest.raises(ValueError, match="time limit"):
        PlannerConfig(time_limit=-1)
    with pytest.raises(ValueError, match="n_knots must be at least 2"):   # a 1-knot push divided by zero
        PlannerConfig(n_knots=1)


@pytest.mark.slow
def test_online_replanning_succeeds_where_open_loop_fails_under_seeded_noise():
    """ch4-boxes scene 42, world noise 0.1 m/s, seed 42: the first such case of a search over seeds 0, 1, …
    (the converged line search of session 9 moved the earlier cases: chaotic contact).

    The planning clock ticks 0.1 s per reading, so the time limit binds at the
    same iteration on any machine.
    """
    from rtcjax.scene.random import random_scene

    s = random_scene("ch4-boxes", 42)
    kw = dict(backend="native", seed=42, world_noise=0.1)
    online = solve(s, PlannerConfig(planner="autonomous", time_limit=18.0), clock=ticking(0.1), **kw)
    assert online.success, online.failure
    assert online.replanning_iterations >= 1          # the noise broke the plan and it was repaired
    ol = solve(s, PlannerConfig(planner="ol-autonomous", time_limit=18.0), clock=ticking(0.1), **kw)
    assert not ol.success and ol.failure == "execution"


@pytest.mark.slow
def test_solve_on_the_mjx_backend_agrees_with_native():
    """The planner runs unchanged on MJX (one K = 1 compile on the CPU): same verdict, same controls, close costs."""
    nat = solve(FREE, PlannerConfig(time_limit=60), backend="native")
    mjx = solve(FREE, PlannerConfig(time_limit=60), backend="mjx")
    assert mjx.backend == "mjx" and mjx.success and mjx.iterations == nat.iterations == 0
    np.testing.assert_allclose(np.asarray(mjx.controls), np.asarray(nat.controls))
    assert mjx.cost["total"] == pytest.approx(nat.cost["total"], abs=5.0)
