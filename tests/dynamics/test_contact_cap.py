"""MJX keeps only the closest ``MJX_MAX_CONTACTS`` contacts a step.

The cap must cover every contact that touches at once in clutter: counted here
in the native engine (which generates at least as many contacts per pair as
MJX's collision functions: 8 for box-box against MJX's 4), over noisy
reach-and-sweep rollouts in the densest presets.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rtcjax.dynamics.types import to_ctrl
from rtcjax.scene import build
from rtcjax.scene.random import random_scene


def _max_touching(scene, rng, n_rollouts=8, knots=8, steps=50):
    m = build.build_model(scene)
    d = mujoco.MjData(m)
    goal = scene.objects[scene.goal_index]
    worst = 0
    for _ in range(n_rollouts):
        mujoco.mj_resetDataKeyframe(m, d, 0)
        v = np.array([goal.x - scene.robot.x - 0.18, goal.y - scene.robot.y]) / (knots * steps * m.opt.timestep)
        for _ in range(knots):
            u = np.r_[v + rng.normal(0, 0.08, 2), rng.normal(0, 0.3), float(rng.random() < 0.5)]
            d.ctrl[:] = to_ctrl(u[None])[0]
            for _ in range(steps):
                mujoco.mj_step(m, d)
                worst = max(worst, int((d.contact.dist[: d.ncon] <= 0.0).sum()))
    return worst


@pytest.mark.parametrize("preset", ["ch4-boxes", "ch5"])
def test_cap_covers_contacts_touching_at_once_in_clutter(preset):
    rng = np.random.default_rng(0)
    worst = max(_max_touching(random_scene(preset, seed), rng) for seed in range(3))
    assert worst > 3, "the probe rollouts should push through clutter"
    assert worst <= build.MJX_MAX_CONTACTS, worst


def test_cap_is_a_model_numeric_and_optional():
    scene = random_scene("ch4", 0)
    m = build.build_model(scene)
    assert m.numeric("max_contact_points").data[0] == build.MJX_MAX_CONTACTS
    assert build.build_model(scene, max_contacts=None).nnumeric == 0
    with pytest.raises(ValueError, match="max_contacts"):
        build.build_model(scene, max_contacts=0)


def test_parity_probe_model_exercises_the_cap():
    """The backends' parity test (test_backends.py) runs a model with more
    candidate contacts than the cap, so MJX's closest-K selection is in it."""
    from mujoco.mjx._src.collision_driver import make_condim

    from .conftest import SCENE_A

    assert len(make_condim(build.build_model(SCENE_A, max_contacts=None))) > build.MJX_MAX_CONTACTS
    assert len(make_condim(build.build_model(SCENE_A))) == build.MJX_MAX_CONTACTS
