"""Cost terms on hand-made states whose right answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from rtcjax.dynamics.types import Rollout, in_hand
from rtcjax.optim import costs as C
from rtcjax.scene import gripper as G
from rtcjax.scene.gripper import ee_point

N = 3              # slots: 0 goal, 1 blocker, 2 parked padding
CFG = C.CostConfig()
REGION = (0.20, 0.58, -0.38, 0.38)


def make(robot, objects, force=None, static=None, unstable=None):
    """Rollout of K hand-made trajectories, R = 1: robot (K, n+1, 3), objects (K, n+1, N, 3)."""
    robot = np.asarray(robot, float)[None]
    objects = np.asarray(objects, float)[None]
    K, n1 = robot.shape[1:3]
    n = n1 - 1
    force = np.zeros((1, K, n, N)) if force is None else np.asarray(force, float)[None]
    static = np.zeros((1, K, n), bool) if static is None else np.asarray(static, bool)[None]
    unstable = np.zeros((1, K), bool) if unstable is None else np.asarray(unstable, bool)[None]
    return Rollout(robot, objects, ee_point(robot), force, static, in_hand(robot, objects), unstable, np.zeros((1, K, 1)))


def task(push_slot=-1, target=(0.0, 0.0), tol=0.10):
    return C.Task(np.array([0]), np.array([push_slot]), np.array([target], float), np.array([tol]),
                  np.array([REGION]), np.array([[True, True, False]]))


def scene_objects(goal=(0.50, 0.0), blocker=(0.30, 0.30), n=2):
    """(n+1, N, 3) objects that stay put: goal, blocker, and a parked slot far outside the shelf."""
    o = np.array([[*goal, 0.0], [*blocker, 0.0], [-3.0, -3.0, 0.0]])
    return np.repeat(o[None], n + 1, axis=0)


def robot_at_goal(goal=(0.50, 0.0), n=2, short=0.0):
    """Base poses ending with the ee ``short`` before the goal, facing +x."""
    r = np.array([[0.0, 0.0, 0.0]] * n + [[goal[0] - G.EE_OFFSET - short, goal[1], 0.0]])
    return r


def test_reach_term_is_zero_at_the_goal_and_grows_with_distance():
    objs = scene_objects()
    ro = make([robot_at_goal(short=0.0), robot_at_goal(short=0.02), robot_at_goal(short=0.10)], [objs] * 3)
    bd = C.breakdown(ro, task(), CFG)
    assert bd.reach[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert bd.reach[0, 1] == pytest.approx(2000 * 0.02, rel=1e-6)
    # 0.10 m ≥ reach_tol: heading term added, but the robot faces the goal → still 2000·0.10
    assert bd.reach[0, 2] == pytest.approx(2000 * 0.10, rel=1e-6)
    ok = C.success(ro, task(), bd, CFG)
    assert ok[0].tolist() == [True, True, False]


def test_heading_error_is_penalised_only_when_far():
    objs = scene_objects()
    far = robot_at_goal(short=0.10)
    far_turned = far.copy()
    # rotate the base about the goal direction by 0.5 rad keeping the ee 0.10 m short: heading error 0.5 rad
    far_turned[-1, 2] = 0.5
    ro = make([far, far_turned], [objs] * 2)
    bd = C.breakdown(ro, task(), CFG)
    assert bd.reach[0, 1] > bd.reach[0, 0] + 2000 * 0.09 * 0.4


def test_object_pushed_hard_against_a_wall_costs_force_per_knot():
    objs = scene_objects()
    f = np.zeros((2, 2, N))
    f[0, :, 1] = [80.0, 30.0]         # one knot over 60 N
    f[1, :, 1] = [59.0, 59.9]         # just under
    f[1, :, 2] = 500.0                # parked padding is never costed
    ro = make([robot_at_goal()] * 2, [objs] * 2, force=f)
    bd = C.breakdown(ro, task(), CFG)
    assert bd.force[0].tolist() == [50.0, 0.0]


def test_object_outside_the_shelf_costs_per_object_per_knot():
    objs = scene_objects()
    out = objs.copy()
    out[1:, 1, :2] = [0.40, 0.395]    # y beyond 0.38 for both knots after the start
    ro = make([robot_at_goal()] * 2, [objs, out])
    bd = C.breakdown(ro, task(), CFG)
    assert bd.outside[0].tolist() == [0.0, 600.0]
    assert bd.total[0, 1] == pytest.approx(bd.reach[0, 1] + 600.0)


def test_gripper_touching_a_wall_costs_per_knot():
    objs = scene_objects()
    st = np.array([[False, False], [True, True]])
    ro = make([robot_at_goal()] * 2, [objs] * 2, static=st)
    bd = C.breakdown(ro, task(), CFG)
    assert bd.static[0].tolist() == [0.0, 600.0]
    assert not C.success(ro, task(), bd, CFG)[0, 1]


def test_blocker_in_hand_costs_in_ch5_only():
    # goal far away, blocker between the fingers at the final knot
    objs = scene_objects(goal=(0.55, 0.3), blocker=(0.50, 0.0))
    ro = make([robot_at_goal(goal=(0.50, 0.0))], [objs])
    assert ro.in_hand[0, 0, -1].tolist() == [False, True, False]
    assert C.breakdown(ro, task(), CFG).blocker[0, 0] == 0.0
    ch5 = C.CostConfig.preset("ch5")
    assert C.breakdown(ro, task(), ch5).blocker[0, 0] == 450.0
    # the goal itself in the hand is not a blocker
    objs2 = scene_objects(goal=(0.50, 0.0), blocker=(0.30, 0.3))
    assert C.breakdown(make([robot_at_goal()], [objs2]), task(), ch5).blocker[0, 0] == 0.0


def test_push_term_replaces_reach_and_succeeds_inside_tolerance():
    objs = scene_objects(blocker=(0.35, 0.20))
    near = objs.copy()
    near[-1, 1, :2] = [0.35, 0.25]       # 0.05 m from target (0.35, 0.30)
    far = objs.copy()
    far[-1, 1, :2] = [0.35, 0.10]        # 0.20 m away
    t = task(push_slot=1, target=(0.35, 0.30), tol=0.10)
    ro = make([robot_at_goal(short=0.2)] * 2, [near, far])
    bd = C.breakdown(ro, t, CFG)
    assert bd.reach[0].tolist() == [0.0, 0.0]
    assert bd.push[0] == pytest.approx([100.0, 400.0])
    assert C.success(ro, t, bd, CFG)[0].tolist() == [True, False]


def test_unstable_rollout_costs_infinity():
    objs = scene_objects()
    ro = make([robot_at_goal()] * 2, [objs] * 2, unstable=[False, True])
    bd = C.breakdown(ro, task(), CFG)
    assert np.isfinite(bd.total[0, 0]) and np.isinf(bd.total[0, 1])
    assert not C.success(ro, task(), bd, CFG)[0, 1]


def test_costs_jit_and_match_eager():
    import jax
    import jax.numpy as jnp

    objs = scene_objects()
    out = objs.copy()
    out[1:, 1, :2] = [0.40, 0.395]
    f = np.zeros((2, 2, N))
    f[1, 0, 0] = 90.0
    ro = make([robot_at_goal(short=0.03), robot_at_goal(short=0.2)], [objs, out], force=f)
    t = task()
    ref = C.breakdown(ro, t, CFG)
    got = jax.jit(lambda r, tk: C.breakdown(r, tk, CFG))(jax.tree_util.tree_map(jnp.asarray, ro), jax.tree_util.tree_map(jnp.asarray, t))
    for a, b in zip(ref, got):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-6, atol=1e-5)


def test_horizon_judges_costs_at_that_knot_and_counts_only_earlier_knots():
    """The robot is at the goal at knot 1 and walks off; a wall touch and a hard push come after knot 1."""
    n = 3
    objs = scene_objects(n=n)
    at = robot_at_goal(n=n)[-1]
    robot = np.array([[0.0, 0.0, 0.0], at, at - [0.2, 0.0, 0.0], at - [0.3, 0.0, 0.0]])
    f = np.zeros((1, n, N))
    f[0, 2, 1] = 90.0                      # interval 2 (knots 2→3): a hard contact
    st = np.zeros((1, n), bool)
    st[0, 1] = True                        # interval 1: the gripper touches a wall
    ro = make([robot], [objs], force=f, static=st)
    full = C.breakdown(ro, task(), CFG)
    assert full.reach[0, 0] > 100.0 and full.static[0, 0] == 300.0 and full.force[0, 0] == 50.0
    h1 = C.breakdown(ro, task(), CFG, horizon=np.array([1]))
    assert float(h1.reach[0, 0]) == pytest.approx(0.0, abs=1e-6)
    assert float(h1.static[0, 0]) == 0.0 and float(h1.force[0, 0]) == 0.0
    assert bool(C.success(ro, task(), h1, CFG, horizon=np.array([1]))[0, 0])
    assert not bool(C.success(ro, task(), full, CFG)[0, 0])
    h2 = C.breakdown(ro, task(), CFG, horizon=np.array([2]))
    assert float(h2.static[0, 0]) == 300.0 and float(h2.force[0, 0]) == 0.0


def test_unknown_preset_is_an_error():
    with pytest.raises(ValueError, match="ch4 or ch5"):
        C.CostConfig.preset("ch9")
