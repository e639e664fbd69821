"""The planar model's walls are half-planes (each wall's inner face); inside
the shelf every contact with them is the contact with the wall slab. Native
engine, planes against slabs, same scenes and controls."""

from __future__ import annotations

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model, rollout
from rtcjax.scene import from_dict
from rtcjax.scene.shapes import DEFAULT_SHAPES, Shapes
from rtcjax.scene.random import random_scene

from .conftest import SHELF, cyl

SLABS = Shapes(walls="box")


def _both(scene, u, x0_edit=None):
    """Native rollouts of controls u (K, n, 4) on the plane-wall and the slab model."""
    out = []
    for shapes in (DEFAULT_SHAPES, SLABS):
        bm = make_batch_model(scene, shapes=shapes)
        x0 = bm.initial_state()
        if x0_edit is not None:
            x0_edit(bm, x0)
        out.append(rollout(bm, np.repeat(x0[:, None], u.shape[0], 1), u[None], backend="native"))
    return out


def test_default_walls_are_planes():
    assert DEFAULT_SHAPES.walls == "plane"


def test_gripper_stops_at_a_side_wall_alike():
    scene = from_dict({"version": 1, "shelf": SHELF, "robot": {"x": 0.25, "y": 0.0, "yaw": 0.0}, "goal": "goal",
                       "objects": [cyl("goal", 0.55, -0.3)]})
    u = np.zeros((2, 6, 4))
    u[0, :, 1] = 0.2                       # straight into the left wall
    u[1, :, 1], u[1, :, 2] = -0.2, 0.3     # into the right wall, turning
    planes, slabs = _both(scene, u)
    for r in (planes, slabs):
        assert r.robot_static_contact[0, :, -1].all()
        assert abs(r.robot[0, 0, -1, 1] - (SHELF["y_max"] - 0.065)) < 0.01   # palm half-width 0.065 m
    np.testing.assert_allclose(planes.robot, slabs.robot, atol=1e-3)


def test_object_thrown_into_side_wall_alike():
    scene = from_dict({"version": 1, "shelf": SHELF, "robot": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "goal": "goal",
                       "objects": [cyl("goal", 0.45, 0.368), cyl("o1", 0.45, -0.3)]})

    def throw(bm, x0):
        x0[0, bm.nq + bm.idx.obj_qvel[bm.slots[0][0], 1]] = 0.6     # goal at 0.6 m/s towards the left wall

    planes, slabs = _both(scene, np.zeros((1, 2, 4)), throw)
    for r in (planes, slabs):
        assert r.contact_force[0, 0, 0, 0] > 1.0                                  # it hit the wall
        assert r.objects[0, 0, -1, 0, 1] <= SHELF["y_max"] - 0.03 + 1e-3          # and did not pass it
    np.testing.assert_allclose(planes.objects, slabs.objects, atol=1e-3)
    np.testing.assert_allclose(planes.contact_force, slabs.contact_force, rtol=0.1, atol=1.0)


@pytest.mark.parametrize("seed", [1, 2])
def test_clutter_pushes_alike(seed):
    scene = random_scene("ch4", seed)
    rng = np.random.default_rng(seed)
    u = np.zeros((6, 8, 4))
    u[..., 0] = 0.12
    u[..., :3] += rng.normal(0, 0.05, (6, 8, 3))
    planes, slabs = _both(scene, u)
    moved = np.abs(slabs.objects[..., -1, :, :2] - slabs.objects[..., 0, :, :2]).max()
    assert moved > 0.02
    err = np.abs(planes.objects[..., :2] - slabs.objects[..., :2])
    assert np.median(err) < 1e-4 and np.percentile(err, 95) < 5e-3, (np.median(err), np.percentile(err, 95), err.max())
