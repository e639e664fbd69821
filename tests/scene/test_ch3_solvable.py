"""The ``ch3`` preset is reachable: the gripper starts just in front of the shelf, as in the thesis."""

from __future__ import annotations

import numpy as np

from rtcjax.fleet.solve import solve
from rtcjax.optim.planners import PlannerConfig
from rtcjax.scene.random import random_scene


def test_ch3_scene_is_solved():
    """The autonomous planner solves ch3 seed 1 (52 iterations, about 5 s on one CPU core), pushing objects aside.

    Heavy 10 kg objects make some ch3 scenes hard (seeds 3 and 6 take 200+ iterations); seed 1 is one the
    planner solves with a wide margin under the 60 s limit, so the test is not flaky. Before the gripper was
    moved, the shelf started 1.19 m away, out of reach of 8 knots × 0.375 s × 0.25 m/s + 0.18 m = 0.93 m.
    """
    scene = random_scene("ch3", 1)
    res = solve(scene, PlannerConfig(time_limit=60), backend="native")
    assert res.success, res.failure
    op = np.asarray(res.object_poses)
    assert np.hypot(*(op[-1, :, :2] - op[0, :, :2]).T).max() > 0.01  # it had to push a 10 kg object
