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
