"""rtcjax.search: the full-state propagator, the OMPL split, batched RRT and KPIECE (thesis ch. 3).

One layout for the module (a goal cylinder, another cylinder, a box) on the ch. 3 shelf, small
batches and capacities, short limits; every search runs on ``native``.
"""

from __future__ import annotations

import jax
import mujoco
import numpy as np
import pytest

from rtcjax.dynamics import rollout
from rtcjax.dynamics.world import World
from rtcjax.scene import from_dict
from rtcjax.search import kpiece, rrt
from rtcjax.search import problem as P
from rtcjax.search import tree as T
from rtcjax.search.expand import luby
from rtcjax.search.space import Propagator, Validity, full_state, read_state, search_model, write_state

SHELF = {"x_min": 1.19, "x_max": 1.78, "y_min": -0.29, "y_max": 0.29, "wall_thickness": 0.01, "wall_height": 0.31}
ROBOT = {"x": 0.99, "y": 0.0, "yaw": 0.0}


def cyl(name, x, y, m=10.0):
    return {"name": name, "shape": "cylinder", "radius": 0.03, "half_height": 0.05, "mass": m, "friction": 0.3, "x": x, "y": y, "yaw": 0.0}


def box(name, x, y, he, m):
    return {"name": name, "shape": "box", "half_extents": list(he), "mass": m, "friction": 0.5, "x": x, "y": y, "yaw": 0.0}


def scene(objects):
    return from_dict({"version": 1, "shelf": SHELF, "robot": ROBOT, "goal": "goal", "objects": objects})


# the goal near the open front, nothing in the way
OPEN = scene([cyl("goal", 1.30, 0.05), cyl("o1", 1.70, -0.20), box("b", 1.70, 0.20, (0.04, 0.07, 0.05), 10.0)])
# the goal behind a 1000 kg box spanning the shelf (5 mm gaps to the side walls)
WALLED = scene([cyl("goal", 1.65, 0.0), cyl("o1", 1.72, -0.20), box("b", 1.45, 0.0, (0.02, 0.285, 0.05), 1000.0)])

TERM = P.any_of(P.time_limit(60.0), P.solved())
RRT = rrt.RRTConfig(batch=16, m=4, capacity=512, goal_bias=0.1)
KP = kpiece.KPIECEConfig(batch=32, capacity=512)


@pytest.fixture(scope="module")
def open_bm():
    return search_model(OPEN)


@pytest.fixture(scope="module")
def prop(open_bm):
    return Propagator(open_bm)


def test_search_model_holds_a_control_one_second(open_bm):
    assert open_bm.knot_dt == 1.0 and open_bm.steps_per_knot * open_bm.timestep == pytest.approx(1.0, abs=1e-12)
    assert open_bm.timestep <= 0.0075


def test_a_state_set_into_the_model_reads_back_exactly(open_bm):
    rng = np.random.default_rng(3)
    x = full_state(open_bm, robot=[1.05, -0.07, 0.31], objects=open_bm.object_poses(open_bm.initial_state()[0]) + 0.01,
                   robot_vel=rng.normal(0, 0.05, 3), object_vel=rng.normal(0, 0.02, (open_bm.N, 3)), fingers=[0.01, 0.012])
    d = mujoco.MjData(open_bm.model)
    write_state(open_bm, d, x)
    assert np.array_equal(read_state(open_bm, d), x)
    # and the model's own sensors see the poses that were set
    idx = open_bm.idx
    assert np.allclose(d.sensordata[idx.sens_robot_pose], x[idx.robot_qpos], atol=1e-9)
    assert np.allclose(d.sensordata[idx.sens_obj_pose], x[idx.obj_qpos], atol=1e-9)


def test_propagator_agrees_with_rollout(open_bm, prop):
    """Two chained propagations = a 2-knot rollout of the same controls; one batched call for all pairs."""
    x0 = open_bm.initial_state()[0]
    rng = np.random.default_rng(0)
    u = rng.uniform(-0.1, 0.1, (6, 2, 4))
    u[..., 0] = np.abs(u[..., 0]) * 2.5     # toward the goal: contact in some of them
    u[..., 3] = 0.0
    ro = rollout(open_bm, x0, u[None], backend="native")
    calls = prop.calls
    a = prop(np.repeat(x0[None], 6, 0), u[:, 0])
    assert prop.calls == calls + 1 and prop.count >= 6
    b = prop(a.states, u[:, 1])
    assert np.array_equal(a.states, rollout(open_bm, x0, u[None, :, :1], backend="native").final_state[0])
    assert np.allclose(b.robot, ro.robot[0, :, 2], atol=1e-4)
    assert np.allclose(b.objects, ro.objects[0, :, 2], atol=1e-4)


def test_validity_walls_and_shelf(open_bm, prop):
    x_wall = full_state(open_bm, robot=[1.35, 0.21, 0.0])           # fingers a few cm from the left wall
    x_out = full_state(open_bm, objects=np.array([[1.30, 0.05, 0], [1.15, -0.2, 0], [1.70, 0.20, 0]]))  # o1 out front
    out = prop(np.stack([x_wall, x_wall, x_out]), np.array([[0, 0.1, 0, 0], [0, -0.05, 0, 0], [0, 0, 0, 0]], float))
    assert out.static_contact[0] and not out.valid[0]
    assert out.valid[1] and not out.static_contact[1]
    assert out.outside[2] and not out.valid[2]
    assert not prop.check(x_out[None])[0] and prop.check(x_wall[None])[0]


def test_the_contact_force_limit_is_an_optional_validity_test(open_bm, prop):
    x = full_state(open_bm, robot=[1.30 - 0.03 - 0.215 - 0.005, 0.05, 0.0])   # closed finger tips 5 mm behind the goal
    u = np.array([[0.1, 0.0, 0.0, 0.0]])
    free, limited = prop(x[None], u), Propagator(open_bm, validity=Validity(force_limit=5.0))(x[None], u)
    assert free.max_force[0] > 5.0 and free.valid[0]                          # it pushed the 10 kg goal
    assert not limited.valid[0] and np.array_equal(free.states, limited.states)


def test_termination_conditions_compose():
    t = P.any_of(P.time_limit(5.0), P.solved())
    assert not t(P.Status(1.0, False, 3)) and t(P.Status(5.0, False, 3)) and t(P.Status(0.1, True, 0))
    assert P.iterations(2)(P.Status(0.0, False, 2))
    with pytest.raises(ValueError):
        P.time_limit(0.0)


def test_directed_sampler_and_goals(open_bm, prop):
    cs = P.ControlSpace.reach()
    u = P.DirectedControlSampler(cs, m=5).candidates(jax.random.key(0), 3)
    assert u.shape == (3, 5, 4) and np.abs(u[..., :3]).max() <= 0.05 and np.all(u[..., 3] == 1.0)
    x0 = open_bm.initial_state()[0]
    g = P.ReachGoal(int(open_bm.goal_slot[0]))
    r, o = x0[open_bm.idx.robot_qpos], x0[open_bm.idx.obj_qpos]
    s = g.sample(jax.random.key(1), 8, r, o)
    assert np.asarray(g.satisfied(s[:, :3], np.repeat(o[None], 8, 0))).all()      # goal samples lie in the goal region
    assert not g.satisfied(r[None], o[None])[0] and g.distance(r[None], o[None])[0] > 0.05
    pg = P.PoseGoal(((1.0, 0.0, 0.0), (1.2, 0.1, 0.5)), tol_xy=0.02)
    assert list(pg.satisfied(np.array([[1.01, 0.0, 0.05], [1.2, 0.1, 0.0], [1.19, 0.1, 0.45]]), None)) == [True, False, True]


@pytest.mark.parametrize("planner", ["rrt", "kpiece"])
def test_planner_solves_an_open_shelf_reach_and_the_world_replays_it(open_bm, prop, planner):
    pr = P.reach_problem(prop, open_bm.initial_state()[0])
    mod, cfg = (rrt, RRT) if planner == "rrt" else (kpiece, KP)
    res = mod.plan(pr, cfg, jax.random.key(0), TERM)
    assert res.solved and res.failure is None, res.summary()
    assert res.propagations >= res.tree_size - 1 and len(res.controls) == len(res.states) - 1 >= 2
    assert np.abs(res.controls[:, :3]).max() <= 0.05 + 1e-12
    w = World(open_bm)
    for u in res.controls:
        rep = w.step(u)
    r, o = open_bm.robot_pose(rep.x), open_bm.object_poses(rep.x)
    assert np.allclose(rep.x[: open_bm.nq], res.states[-1][: open_bm.nq], atol=1e-3)
    assert pr.goal.satisfied(r[None], o[None])[0]


@pytest.mark.parametrize("planner", ["rrt", "kpiece"])
def test_planner_fails_within_its_limit_on_a_walled_off_goal(planner):
    bm = search_model(WALLED)
    pr = P.reach_problem(Propagator(bm), bm.initial_state()[0])
    mod, cfg = (rrt, RRT) if planner == "rrt" else (kpiece, KP)
    cfg = type(cfg)(**{**cfg.__dict__, "capacity": 8192})     # room for the whole time limit
    res = mod.plan(pr, cfg, jax.random.key(0), P.any_of(P.time_limit(3.0), P.solved()))
    assert not res.solved and res.failure == "time", res.summary()
    assert 3.0 <= res.planning_time_s < 3.0 + 10.0
    assert res.goal_distance > 0.1


@pytest.mark.parametrize("planner", ["rrt", "kpiece"])
def test_a_full_tree_ends_the_search_with_a_clear_failure(open_bm, prop, planner):
    pr = P.reach_problem(prop, open_bm.initial_state()[0], cost=P.C.CostConfig(reach_tol=1e-6))  # a goal it cannot meet
    if planner == "rrt":
        res = rrt.plan(pr, rrt.RRTConfig(batch=16, m=2, capacity=40), jax.random.key(1), TERM)
    else:
        res = kpiece.plan(pr, kpiece.KPIECEConfig(batch=32, capacity=40), jax.random.key(1), TERM)
    assert not res.solved and res.failure == "tree-full" and res.tree_size == 40


@pytest.mark.parametrize("planner", ["rrt", "kpiece"])
def test_identical_seeds_give_identical_trees(open_bm, prop, planner):
    pr = P.reach_problem(prop, open_bm.initial_state()[0], cost=P.C.CostConfig(reach_tol=1e-6))
    mod, cfg = (rrt, RRT) if planner == "rrt" else (kpiece, KP)
    trees = [mod.plan(pr, cfg, jax.random.key(k), P.iterations(2)).tree for k in (5, 5, 6)]
    a, b, c = trees
    assert a.size == b.size and np.array_equal(a.states, b.states) and np.array_equal(a.parent, b.parent)
    assert np.array_equal(a.control, b.control)
    assert not np.array_equal(a.control[: a.size], c.control[: c.size])


def test_luby_sequence():
    assert [luby(i) for i in range(1, 16)] == [1, 1, 2, 1, 1, 2, 4, 1, 1, 2, 1, 1, 2, 4, 8]
    with pytest.raises(ValueError, match="at least 1"):
        luby(0)


@pytest.mark.parametrize("planner", ["rrt", "kpiece"])
def test_restarts_grow_fresh_trees_on_luby_s_schedule(open_bm, prop, planner):
    """restart = 2: trees of 2, 2, 4, 2 iterations (Luby ×2), so 10 iterations make 4 restarts and leave a fresh
    tree; a tree that fills restarts too instead of ending the search; same seeds, same search."""
    pr = P.reach_problem(prop, open_bm.initial_state()[0], cost=P.C.CostConfig(reach_tol=1e-6))  # a goal it cannot meet
    mod, cfg = (rrt, RRT) if planner == "rrt" else (kpiece, KP)
    cfg = type(cfg)(**{**cfg.__dict__, "restart": 2})
    a, b = (mod.plan(pr, cfg, jax.random.key(4), P.iterations(10)) for _ in range(2))
    assert not a.solved and a.failure == "iterations" and a.iterations == 10 and a.restarts == 4, a.summary()
    assert a.tree_size == 1                                          # the fifth tree was just started
    assert a.goal_distance < pr.goal.distance(*map(lambda v: v[None], pr.robot_objects(pr.start)))[0]   # best of the trees
    assert len(a.controls) >= 1 and np.array_equal(a.controls, b.controls) and a.propagations == b.propagations
    one = mod.plan(pr, type(cfg)(**{**cfg.__dict__, "restart": 0}), jax.random.key(4), P.iterations(10))
    assert one.restarts == 0 and one.tree_size > 1 + 4 * (cfg.batch // 2)
    small = type(cfg)(**{**cfg.__dict__, "capacity": 40, "restart": 100})
    full = mod.plan(pr, small, jax.random.key(1), P.iterations(12))
    assert full.failure == "iterations" and full.restarts >= 1 and full.iterations == 12   # not "tree-full"
    with pytest.raises(ValueError, match="restart"):
        type(cfg)(**{**cfg.__dict__, "restart": -1})
    assert a.last_tree == 5
    # going on with the schedule at j = 7 (luby 4, 4: a tree of 8 iterations, then 2): 2 restarts in 10, last j 9
    c = mod.plan(pr, cfg, jax.random.key(4), P.iterations(10), first_tree=7)
    assert c.iterations == 10 and c.restarts == 2 and c.last_tree == 9 and c.tree_size == 1, c.summary()
    with pytest.raises(ValueError, match="first_tree"):
        mod.plan(pr, cfg, jax.random.key(4), P.iterations(1), first_tree=0)


def test_a_candidate_in_the_goal_region_wins_its_row(open_bm, prop):
    """Of the m controls tried from a node, one that lands in the goal region is kept even when another is nearer
    the node's target (OMPL's directed sampler keeps the nearest and tests only that one)."""
    from rtcjax.search.expand import expand

    x0 = open_bm.initial_state()[0]
    g = P.ReachGoal(int(open_bm.goal_slot[0]))
    r, o = x0[open_bm.idx.robot_qpos], x0[open_bm.idx.obj_qpos]
    pose = g.sample(jax.random.key(1), 1, r, o)[0, :3]
    start = x0.copy()
    start[open_bm.idx.robot_qpos] = pose - [0.06 * np.cos(pose[2]), 0.06 * np.sin(pose[2]), 0.0]   # 6 cm behind it
    pr = P.reach_problem(prop, start)
    assert not pr.goal.satisfied(*map(lambda v: v[None], pr.robot_objects(start)))[0]
    tree = T.empty(64, start, pr.metric.features(open_bm, start), 1.0)
    far = pr.metric.features(open_bm, start)[None].copy()
    far[0, 0] -= 0.5                                                   # a target half a metre behind the gripper
    tree, ex = expand(pr, tree, jax.random.key(2), np.zeros(1, np.int64), far, m=32)
    assert ex.solved_node == 1 and pr.goal.satisfied(*map(lambda v: v[None], pr.robot_objects(tree.states[1])))[0]


def test_nearest_neighbour_matches_brute_force():
    rng = np.random.default_rng(0)
    t = T.empty(64, np.zeros(4), np.zeros(5), 0.0)
    feats = rng.uniform(-1, 1, (40, 5))
    t, _, _ = T.add(t, np.zeros((40, 4)), np.zeros(40, int), np.zeros((40, 4)), feats, np.zeros(40), np.ones(40, bool))
    q = rng.uniform(-1, 1, (7, 5))
    m = P.Metric(w_yaw=0.3, w_obj=0.5)
    d = np.asarray(m.distance(q[:, None], t.features[None, : t.size], np))
    assert np.array_equal(T.nearest(t, q, m), d.argmin(1))
