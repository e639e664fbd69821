"""Scenes of one layout share one compiled MJX rollout (a new scene costs no new compile)."""

from rtcjax.dynamics import make_batch_model
from rtcjax.dynamics.mjx_backend import MjxRollout
from rtcjax.scene.random import random_scene


def test_same_layout_shares_the_compiled_function_other_layouts_do_not():
    a = make_batch_model(random_scene("ch4", 0))
    b = make_batch_model(random_scene("ch4", 1))
    assert a.layout.kinds == b.layout.kinds
    fa, fb = MjxRollout(a), MjxRollout(b)
    assert fa._fn() is fb._fn()
    c = make_batch_model(random_scene("ch4", 0, n_objects=6))
    assert MjxRollout(c)._fn() is not fa._fn()


def test_warp_scenes_of_one_layout_share_the_compiled_function():
    from .conftest import require_warp

    require_warp()
    a = make_batch_model(random_scene("ch4", 0))
    b = make_batch_model(random_scene("ch4", 1))
    assert MjxRollout(a, impl="warp")._fn() is MjxRollout(b, impl="warp")._fn()
    assert MjxRollout(a, impl="warp")._fn() is not MjxRollout(a)._fn()


def test_a_replaced_robot_rolls_out_as_a_freshly_built_model(probe_model, probe_inputs_fx):
    """`MjxRollout.replaced` (a robot's next order) updates only that robot's fields, in one batched write, and
    rolls out exactly as a rollout built from scratch on the new model; the compiled function is kept."""
    import dataclasses

    import numpy as np

    from .conftest import SCENE_A, SCENE_B

    x0, u = probe_inputs_fx
    base = make_batch_model([SCENE_A, SCENE_B])     # not the session's probe_model: with_scenes moves its cache
    rt = MjxRollout(base)
    fn = rt._fn()
    heavier = dataclasses.replace(SCENE_B, objects=tuple(dataclasses.replace(o, mass=o.mass * 3.0, friction=0.7)
                                                         for o in SCENE_B.objects))
    bm2 = base.with_scenes({1: heavier})
    moved = rt.replaced(bm2, [1])
    fresh = MjxRollout(bm2)
    assert moved._fn() is fn and fresh._fn() is fn
    a, b = moved(x0, u), fresh(x0, u)
    for name in ("objects", "robot", "contact_force"):
        np.testing.assert_array_equal(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)))
    before = MjxRollout(probe_model)(x0, u)
    np.testing.assert_array_equal(np.asarray(a.objects)[0], np.asarray(before.objects)[0])    # robot 0 untouched
    assert not np.array_equal(np.asarray(a.objects)[1], np.asarray(before.objects)[1])        # robot 1 is heavier
