"""The executing World: exact replay without noise, seeded noise, mismatch, the 3-D world."""

from __future__ import annotations

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model, rollout
from rtcjax.dynamics.world import Mismatch, World
from rtcjax.scene.random import random_scene


@pytest.fixture(scope="module")
def bm():
    return make_batch_model(random_scene("ch4", 3))


@pytest.fixture(scope="module")
def reach():
    u = np.zeros((8, 4))
    u[:, 0] = 0.12
    return u


def _execute(world, u):
    reps = [world.step(uk) for uk in u]
    return reps


def test_noiseless_planar_world_replays_the_rollout(bm, reach):
    r = rollout(bm, bm.initial_state(), reach[None, None], backend="native")
    reps = _execute(World(bm), reach)
    for k, rep in enumerate(reps):
        np.testing.assert_allclose(bm.object_poses(rep.x), r.objects[0, 0, k + 1], atol=1e-9)
        np.testing.assert_allclose(bm.robot_pose(rep.x), r.robot[0, 0, k + 1], atol=1e-9)
        assert rep.robot_static_contact == r.robot_static_contact[0, 0, k]
        np.testing.assert_allclose(rep.contact_force, r.contact_force[0, 0, k], rtol=0.05, atol=0.5)
    assert reps[-1].time == pytest.approx(8 * bm.knot_dt)
    assert np.abs(r.objects[0, 0, -1] - r.objects[0, 0, 0]).max() > 0.01, "the reach must push something"


def test_noise_is_seeded_and_only_touches_moving_objects(bm, reach):
    a = _execute(World(bm, noise_std=0.02, seed=1), reach)[-1].x
    b = _execute(World(bm, noise_std=0.02, seed=1), reach)[-1].x
    c = _execute(World(bm, noise_std=0.02, seed=2), reach)[-1].x
    clean = _execute(World(bm), reach)[-1].x
    np.testing.assert_array_equal(a, b)
    assert np.abs(bm.object_poses(a) - bm.object_poses(c)).max() > 1e-4
    assert np.abs(bm.object_poses(a) - bm.object_poses(clean)).max() > 1e-4
    p0 = bm.object_poses(bm.initial_state()[0])
    untouched = np.abs(bm.object_poses(clean) - p0).max(axis=1) < 1e-9
    assert untouched.any()
    np.testing.assert_array_equal(bm.object_poses(a)[untouched], p0[untouched])


def test_mass_mismatch_changes_the_outcome(bm, reach):
    clean = bm.object_poses(_execute(World(bm), reach)[-1].x)
    heavy = bm.object_poses(_execute(World(bm, mismatch=Mismatch(mass_scale=5.0, friction_scale=2.0)), reach)[-1].x)
    assert np.abs(clean - heavy).max() > 1e-3


def test_3d_world_observes_planar_state_and_pushes_alike(bm, reach):
    w = World(bm, real="3d")
    x0 = w.observe()
    np.testing.assert_allclose(bm.object_poses(x0), bm.object_poses(bm.initial_state()[0]), atol=2e-3)
    last = _execute(w, reach)[-1]
    clean = _execute(World(bm), reach)[-1]
    assert not last.unstable
    err = np.hypot(*(bm.object_poses(last.x) - bm.object_poses(clean.x))[:, :2].T)
    assert err.max() < 0.03, err.round(3)
    snap = w.snapshot()
    assert snap.names == bm.scenes[0].names
    assert snap.robot.x == pytest.approx(bm.robot_pose(last.x)[0])


def test_bad_controls_and_options_raise(bm):
    w = World(bm)
    with pytest.raises(ValueError, match="4 finite numbers"):
        w.step([0.1, 0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="4 finite numbers"):
        w.step([0.1, 0.0])
    with pytest.raises(ValueError, match="world model"):
        World(bm, real="lunar")
    with pytest.raises(ValueError, match="non-negative"):
        World(bm, noise_std=-1)
