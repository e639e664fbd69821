"""The engine timestep: the default (0.0075 s) is stable and agrees with the
thesis's 0.0015 s; the next candidate that divides a knot with contact
stiffness to spare (0.0125 s) is not stable against walls."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model, rollout
from rtcjax.dynamics.calibration import planar_push, push_cases
from rtcjax.scene import build, from_dict, physics
from rtcjax.scene.random import random_scene

from .conftest import SHELF, cyl


def test_pushes_agree_with_thesis_timestep():
    cases = push_cases()
    ref = [planar_push(c, physics.THESIS_TIMESTEP) for c in cases]
    got = [planar_push(c, physics.DEFAULT_TIMESTEP) for c in cases]
    pos = np.array([np.hypot(*(a[:2] - b[:2])) for a, b in zip(ref, got)])
    yaw = np.array([abs(a[2] - b[2]) for a, b in zip(ref, got)])
    assert pos.mean() < 0.003 and pos.max() < 0.02, pos.round(4)
    assert yaw.mean() < 0.02, yaw.round(3)


def _clutter(dt, seed):
    scene = random_scene("ch4", seed)
    rng = np.random.default_rng(seed)
    u = np.zeros((16, 8, 4))
    u[..., 0] = 0.11
    u[..., :3] += rng.normal(0, 0.05, (16, 8, 3))
    bm = make_batch_model(scene, timestep=dt)
    return rollout(bm, bm.initial_state(), u[None], backend="native")


@pytest.mark.parametrize("seed", [5, 7])
def test_clutter_reaches_agree_with_thesis_timestep(seed):
    """16 noisy reaches straight through a ch4 scene: object poses at every knot."""
    a, b = _clutter(physics.THESIS_TIMESTEP, seed), _clutter(physics.DEFAULT_TIMESTEP, seed)
    assert not a.unstable.any() and not b.unstable.any()
    assert np.abs(a.objects[..., -1, :, :2] - a.objects[..., 0, :, :2]).max() > 0.01, "the probe must push something"
    err = np.hypot(*(a.objects[..., :2] - b.objects[..., :2]).reshape(-1, 2).T)
    assert err.mean() < 0.001 and np.percentile(err, 95) < 0.0025, (err.mean(), np.percentile(err, 95))
    assert 0.8 < b.contact_force.max() / a.contact_force.max() < 1.25


def _wall_spikes(dt, trials=40):
    """Drive the gripper into walls from random poses; count velocity spikes > 1 m/s."""
    scene = from_dict({"version": 1, "shelf": SHELF, "robot": {"x": 0.25, "y": 0.0, "yaw": 0.0}, "goal": "goal",
                       "objects": [cyl("goal", 0.30, 0.30)]})
    m = build.build_model(scene, timestep=dt)
    spikes = 0
    for t in range(trials):
        rng = np.random.default_rng(t)
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qpos[:3] = [0.25, rng.uniform(-0.15, 0.15), rng.uniform(-0.6, 0.6)]
        v, a = rng.uniform(0.05, 0.25), rng.uniform(-1.2, 1.2)
        d.ctrl[:] = [v * np.cos(a), v * np.sin(a), rng.uniform(-0.5, 0.5), 0, 0]
        vmax = 0.0
        for _ in range(int(9.0 / dt)):
            mujoco.mj_step(m, d)
            vmax = max(vmax, np.abs(d.qvel).max())
        spikes += vmax > 1.0
    return spikes


def test_default_timestep_is_stable_against_walls():
    assert _wall_spikes(physics.DEFAULT_TIMESTEP) == 0


def test_next_larger_timestep_is_not():
    assert _wall_spikes(0.0125) >= 5
