"""On MJX one optimiser iteration for every robot is one jit-compiled call, compiled once per shape.

Uses the suite's one MJX model shape (tests/dynamics/conftest.py: R = 2, n = 3
knots) with K = 5 samples.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.optim import costs as C
from rtcjax.optim import initial
from rtcjax.optim import trajopt as T
from rtcjax.optim.batch import TRACES, Core
from rtcjax.optim.stall import stall_init
from rtcjax.scene import from_dict
from tests.dynamics.conftest import SCENE_A, SCENE_B

OPT = T.OptConfig(k=5)


def _moved(scene, dx):
    d = scene.to_dict()
    for o in d["objects"][1:]:
        o["x"] += dx
    return from_dict(d)


def _start(core, bm):
    x0 = bm.initial_state()
    task = C.reach_task(bm)
    u = np.stack([initial.reach(bm.robot_pose(x0[r]), bm.object_poses(x0[r])[bm.goal_slot[r], :2], 3, bm.knot_dt)
                  for r in range(bm.R)])
    on, h = np.ones(bm.R, bool), np.full(bm.R, 3)
    bd, ok = core.evaluate(x0, u, on, task, h)
    st = T.start(u, bd, ok)
    return x0, task, st, stall_init(st.mean_cost), T.robot_keys(0, [1, 2]), on, h


@pytest.mark.slow
def test_one_iteration_compiles_once_per_shape_and_serves_new_scenes_of_that_layout(monkeypatch):
    from rtcjax.optim import batch

    monkeypatch.setattr(batch, "_JIT", {})   # none of the programs other tests compiled: this test counts its own
    bm = make_batch_model([SCENE_A, SCENE_B])
    core = Core(bm, "mjx", C.CostConfig(), OPT)
    before = TRACES["iterate"]
    x0, task, st, stall, keys, on, h = _start(core, bm)
    st1, stall, stuck, keys = core.iterate(x0, st, stall, keys, on, task, h)
    st2, stall, stuck, keys = core.iterate(x0, st1, stall, keys, np.array([True, False]), task, h)
    assert TRACES["iterate"] == before + 1
    assert int(st2.iteration[0]) == 2 and int(st2.iteration[1]) == 1      # robot 1 sat the second one out
    np.testing.assert_array_equal(np.asarray(st2.mean[1]), np.asarray(st1.mean[1]))
    assert float(st2.cost[0]) <= float(st1.cost[0]) <= float(st.cost[0])
    # new scenes of the same layout: a new model, the same compiled iteration
    bm2 = make_batch_model([_moved(SCENE_A, -0.02), _moved(SCENE_B, 0.01)], layout=bm.layout)
    core2 = Core(bm2, "mjx", C.CostConfig(), OPT)
    x0, task, st, stall, keys, on, h = _start(core2, bm2)
    core2.iterate(x0, st, stall, keys, on, task, h)
    assert TRACES["iterate"] == before + 1
    # another sample count is another shape: one more compile
    core3 = Core(bm2, "mjx", C.CostConfig(), dataclasses.replace(OPT, k=4))
    core3.iterate(x0, st, stall, keys, on, task, h)
    assert TRACES["iterate"] == before + 2


@pytest.mark.slow
def test_an_mjx_iteration_prices_the_samples_as_native_does():
    bm = make_batch_model([SCENE_A, SCENE_B])
    out = {}
    for backend in ("native", "mjx"):
        core = Core(bm, backend, C.CostConfig(), OPT)
        x0, task, st, stall, keys, on, h = _start(core, bm)
        out[backend] = (st, core.iterate(x0, st, stall, keys, on, task, h))
    (n0, (n1, _, _, nk)), (m0, (m1, _, _, mk)) = out["native"], out["mjx"]
    np.testing.assert_array_equal(np.asarray(nk), np.asarray(mk))           # the same draws
    np.testing.assert_allclose(np.asarray(m0.cost), np.asarray(n0.cost), rtol=0.05, atol=5.0)
    np.testing.assert_allclose(np.asarray(m1.cost), np.asarray(n1.cost), rtol=0.05, atol=5.0)
