"""The OMPL peer (benchmarks/ompl_peer.py): OMPL 2.0's planners on the batched planners' problem.

Skipped only when the optional ``ompl`` package (extra ``peer``) is missing; with
RTCJAX_REQUIRE_OMPL=1 (CI installs the extra) a missing ``ompl`` fails instead.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

try:
    import ompl  # noqa: F401
except ImportError:
    if os.environ.get("RTCJAX_REQUIRE_OMPL") == "1":
        raise
    pytest.skip("the optional 'ompl' package (extra 'peer') is not installed", allow_module_level=True)

import ompl_peer as P  # noqa: E402

from rtcjax.scene.catalog import HEAVY_CYLINDER  # noqa: E402
from rtcjax.scene.random import CH3_ROBOT, CH3_SHELF  # noqa: E402
from rtcjax.scene.spec import Scene, SceneObject  # noqa: E402
from rtcjax.search.problem import reach_problem  # noqa: E402
from rtcjax.search.space import Propagator, search_model  # noqa: E402


def _cyl(name, x, y):
    k = HEAVY_CYLINDER
    return SceneObject(name, k.shape, k.size, k.mass, k.friction, x, y)


@pytest.fixture(scope="module")
def problem():
    """An open chapter-3 shelf: the goal 0.15 m ahead of the end effector, one object far to the side."""
    scene = Scene((_cyl("goal", CH3_ROBOT.x + 0.33, 0.0), _cyl("o1", 1.65, 0.2)), "goal", CH3_SHELF, CH3_ROBOT)
    bm = search_model(scene)
    return reach_problem(Propagator(bm), bm.initial_state()[0])


@pytest.fixture(scope="module")
def peer(problem):
    P.quiet_ompl()
    P.seed_ompl(7)
    return P.OmplProblem(problem)


def test_layout_round_trip_is_exact(problem, peer):
    rng = np.random.default_rng(0)
    x = problem.start + rng.normal(0.0, 0.01, problem.bm.nx)
    s = peer.si.allocState()
    peer.layout.write(x, s)
    assert np.array_equal(peer.layout.read(s), x)
    assert sorted(np.concatenate(peer.layout.parts).tolist()) == list(range(problem.bm.nx))


def test_mj_step_propagator_is_the_batched_native_propagator(problem, peer):
    """Bit for bit the states and validity of `rtcjax.search.space.Propagator` on native; a push into the wall is invalid."""
    rng = np.random.default_rng(1)
    B = 4
    x = np.repeat(problem.start[None], B, axis=0)
    u = np.concatenate([rng.uniform(-0.05, 0.05, (B, 3)), np.ones((B, 1))], axis=1)
    # from a pose beside the left wall, drive into it at full speed
    x[3, problem.bm.idx.robot_qpos] = [CH3_SHELF.x_min + 0.05, CH3_SHELF.y_max - 0.08, 0.0]
    u[3] = [0.0, 0.25, 0.0, 1.0]
    out = problem.propagator(x, u)
    for i in range(B):
        xn, ok = peer.prop.step(x[i], u[i])
        assert np.array_equal(xn, out.states[i])
        assert ok == bool(out.valid[i])
    assert not out.valid[3] and out.static_contact[3]
    assert out.valid[:3].all()


def test_goal_test_is_the_problems(problem, peer):
    """The per-state goal test and distance are ReachGoal's batched ones, on states in and out of the goal."""
    bm, goal = problem.bm, problem.goal
    r0, o0 = problem.robot_objects(problem.start)
    feats = goal.sample(__import__("jax").random.PRNGKey(3), 8, r0, o0)
    xs = np.repeat(problem.start[None], 9, axis=0)
    xs[1:, bm.idx.robot_qpos] = feats[:, :3]
    r, o = problem.robot_objects(xs)
    want_ok, want_d = np.asarray(goal.satisfied(r, o)), np.asarray(goal.distance(r, o))
    assert want_ok[1:].any() and not want_ok[0]
    for i, x in enumerate(xs):
        assert peer.satisfied(x) == bool(want_ok[i])
        assert peer.distance(x) == pytest.approx(float(want_d[i]), abs=1e-6)


@pytest.mark.parametrize("planner", ["rrt", "kpiece"])
def test_ompl_solves_an_open_reach_and_the_plan_replays(problem, peer, planner):
    """OMPL finds a plan in the time limit; its controls, replayed through the batched propagator, reach the goal."""
    r = peer.solve(planner, 120.0)
    assert r.solved, r
    assert r.propagations > 0 and r.tree_size > 1 and r.planning_time_s > 0.0
    assert r.controls.shape == (len(r.states) - 1, 4)
    assert np.all(np.abs(r.controls[:, :3]) <= 0.05 + 1e-12) and np.all(r.controls[:, 3] == 1.0)
    x = problem.start[None]
    for u in r.controls:
        out = problem.propagator(x, u[None])
        assert out.valid[0]
        x = out.states
    assert np.array_equal(x[0], r.states[-1])
    assert problem.goal.satisfied(out.robot, out.objects)[0]


def test_benchmark_refuses_bad_input_with_exit_2(capsys, tmp_path):
    import kinodynamic_peer as K

    out = tmp_path / "r.json"
    assert K.main(["--planners", "ompl-rrt,dijkstra", "--json", str(out)]) == 2
    assert capsys.readouterr().err.startswith("rtc: error: --planners")
    assert K.main(["--time-limit", "-1", "--json", str(out)]) == 2
    assert not out.exists()
