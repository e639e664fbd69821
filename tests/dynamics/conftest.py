"""One probe batch, rolled out once per session on each backend.

MJX compiles slowly on a CPU, so the suite uses one model shape: R = 2 robots
(scene A with 3 objects, scene B with 2 objects padded to A's layout), K = 5
probe samples per robot, n = 3 knots. Each sample places the robot and the
objects through its own start state:

0 push     — drive +x into a cylinder lying on the path; another object is far.
1 wall     — drive +y into the left wall from inside the shelf.
2 in_hand  — open fingers, move forward so the goal ends between the fingers.
3 free     — free-space motion (vx, vy, omega) with every object far away.
4 unstable — a NaN in an object's velocity.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model, rollout
from rtcjax.scene import from_dict

SHELF = {"x_min": 0.20, "x_max": 0.595, "y_min": -0.405, "y_max": 0.405, "wall_thickness": 0.01, "wall_height": 0.31}


def cyl(name, x, y, r=0.03, m=1.0, mu=0.3):
    return {"name": name, "shape": "cylinder", "radius": r, "half_height": 0.05, "mass": m, "friction": mu, "x": x, "y": y, "yaw": 0.0}


def box(name, x, y, yaw=0.0, he=(0.04, 0.07, 0.05), m=2.0, mu=0.5):
    return {"name": name, "shape": "box", "half_extents": list(he), "mass": m, "friction": mu, "x": x, "y": y, "yaw": yaw}


SCENE_A = from_dict({"version": 1, "shelf": SHELF, "robot": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "goal": "goal",
                     "objects": [cyl("goal", 0.55, 0.0), cyl("o1", 0.36, 0.0), box("o2", 0.45, -0.28)]})
SCENE_B = from_dict({"version": 1, "shelf": SHELF, "robot": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "goal": "goal",
                     "objects": [cyl("goal", 0.52, 0.1, r=0.035, m=1.5, mu=0.4), box("b", 0.40, -0.25, yaw=0.4, he=(0.05, 0.06, 0.05), m=1.0)]})

K, N_KNOTS = 5, 3
PUSH, WALL, IN_HAND, FREE, UNSTABLE = range(K)
FAR = [(-1.0, 0.2), (-1.3, 0.2), (-1.6, 0.2)]   # parking spots used by the probes (m), between the wall lines


def probe_inputs(bm):
    """(R, K, nx) start states and (R, K, n, 4) controls of the probe batch."""
    x0 = np.repeat(bm.initial_state()[:, None], K, axis=1)
    u = np.zeros((bm.R, K, N_KNOTS, 4))
    idx = bm.idx
    for r in range(bm.R):
        goal, real = bm.goal_slot[r], np.nonzero(bm.mask[r])[0]
        others = [s for s in real if s != goal]

        def place(k, slot, x, y, yaw=0.0):
            x0[r, k, idx.obj_qpos[slot]] = [x, y, yaw]

        def robot(k, x, y, yaw=0.0):
            x0[r, k, idx.robot_qpos] = [x, y, yaw]

        # 0 push: first non-goal object on the path just ahead of the fingertips, goal at the back
        place(PUSH, others[0], 0.32 + bm.scenes[r].objects[list(bm.slots[r]).index(others[0])].size[0] + 0.01, 0.0)
        place(PUSH, goal, 0.55, 0.0 if bm.layout.kinds[others[0]] == "cylinder" else 0.2)
        for j, s in enumerate(others[1:]):
            place(PUSH, s, 0.45, -0.30)
        robot(PUSH, 0.10, 0.0)
        u[r, PUSH, :2, 0] = 0.15
        # 1 wall: everything away from the left wall
        for j, s in enumerate(real):
            place(WALL, s, 0.50, -0.30 + 0.13 * j)
        robot(WALL, 0.25, 0.25)
        u[r, WALL, :, 1] = 0.2
        # 2 in hand: goal ahead, fingers open, others parked far
        for j, s in enumerate(others):
            place(IN_HAND, s, *FAR[j])
        place(IN_HAND, goal, 0.52, 0.0)
        robot(IN_HAND, 0.20, 0.0)
        u[r, IN_HAND, :, 3] = 1.0
        u[r, IN_HAND, 1:, 0] = 0.2
        # 3 free motion: all objects far away
        for j, s in enumerate(real):
            place(FREE, s, *FAR[j])
        robot(FREE, 0.0, 0.0)
        u[r, FREE, :, :3] = [0.1, 0.05, 0.2]
        # 4 unstable: NaN velocity on one object
        x0[r, UNSTABLE, bm.nq + idx.obj_qvel[goal][0]] = np.nan
        u[r, UNSTABLE, :, 0] = 0.1
    return x0, u


@pytest.fixture(scope="session")
def probe_model():
    return make_batch_model([SCENE_A, SCENE_B])


@pytest.fixture(scope="session")
def probe_inputs_fx(probe_model):
    return probe_inputs(probe_model)


@pytest.fixture(scope="session")
def native_probe(probe_model, probe_inputs_fx):
    x0, u = probe_inputs_fx
    return rollout(probe_model, x0, u, backend="native")


@pytest.fixture(scope="session")
def mjx_probe(probe_model, probe_inputs_fx):
    x0, u = probe_inputs_fx
    return rollout(probe_model, x0, u, backend="mjx")


def require_warp():
    """Skip without warp-lang, unless RTCJAX_REQUIRE_WARP=1 (CI installs it): then fail."""
    from rtcjax.dynamics.mjx_backend import warp_available

    if not warp_available():
        if os.environ.get("RTCJAX_REQUIRE_WARP") == "1":
            pytest.fail("warp-lang is required here (RTCJAX_REQUIRE_WARP=1) but cannot be imported")
        pytest.skip("warp-lang is not installed (pip install 'rtcjax[warp]')")


@pytest.fixture(scope="session")
def mjx_warp_probe(probe_model, probe_inputs_fx):
    require_warp()
    x0, u = probe_inputs_fx
    return rollout(probe_model, x0, u, backend="mjx-warp")


@pytest.fixture(scope="session", params=["native", "mjx", "mjx_warp"])
def probe(request):
    """The probe rollout of each backend (the same assertions must hold on all)."""
    return request.param, request.getfixturevalue(f"{request.param}_probe")
