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


def test_robots_whose_models_differ_only_in_their_start_share_one_put_and_stack_as_separate_puts_do():
    """`MjxRollout._put_cached`: ch4 scenes of one layout differ only in where things start (the keyframe, not
    what an mjx.Model holds), so 3 robots cost one put; a heavier object is another model and another put; the
    stacked model equals the one stacked from a put per robot, leaf for leaf, shared fields and robot axes alike."""
    import dataclasses

    import jax
    import numpy as np

    from rtcjax.dynamics.mjx_backend import stack_models

    scenes = [random_scene("ch4", s) for s in range(3)]
    heavier = dataclasses.replace(scenes[2], objects=tuple(dataclasses.replace(o, mass=o.mass * 2.0) for o in scenes[2].objects))
    bm = make_batch_model(scenes[:2] + [heavier])
    assert not np.array_equal(bm.models[0].key_qpos, bm.models[1].key_qpos)
    rt = MjxRollout(bm)
    assert len(rt._puts) == 2                      # robots 0 and 1 share one; the heavier robot has its own
    ref, ref_axes = stack_models([rt._put(m) for m in bm.models])
    got, ref_l = jax.tree_util.tree_leaves(rt.mx), jax.tree_util.tree_leaves(ref)
    assert jax.tree_util.tree_structure(rt.mx) == jax.tree_util.tree_structure(ref)
    assert jax.tree_util.tree_leaves(rt.mx_axes, is_leaf=lambda a: a is None) == \
        jax.tree_util.tree_leaves(ref_axes, is_leaf=lambda a: a is None)
    assert any(a == 0 for a in jax.tree_util.tree_leaves(rt.mx_axes))      # the masses differ: a robot axis
    for a, b in zip(got, ref_l):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_a_model_s_key_leaves_out_its_keyframes_and_leaves_them_as_they_were():
    """`MjxRollout._model_key` zeroes the keyframes in the model itself for its save: two ch4 starts of one
    layout give one key, a heavier object another, and each model's keyframes are what they were before."""
    import dataclasses

    import numpy as np

    scenes = [random_scene("ch4", s) for s in range(2)]
    heavier = dataclasses.replace(scenes[1], objects=tuple(dataclasses.replace(o, mass=o.mass * 2.0) for o in scenes[1].objects))
    models = make_batch_model(scenes + [heavier]).models
    before = [(m.key_qpos.copy(), m.key_qvel.copy(), m.key_time.copy()) for m in models]
    keys = [MjxRollout._model_key(m) for m in models]
    assert keys[0] == keys[1] != keys[2]
    for m, (q, v, t) in zip(models, before):
        np.testing.assert_array_equal(m.key_qpos, q)
        np.testing.assert_array_equal(m.key_qvel, v)
        np.testing.assert_array_equal(m.key_time, t)
    assert not np.array_equal(models[0].key_qpos, models[1].key_qpos)


def test_replacing_robots_by_models_of_the_stack_reads_nothing_back_and_stacks_as_a_fresh_build():
    """`MjxRollout.replaced` with models the stack already holds (a preset's next order: the same model but for
    where things start) keeps the stacked model as it is; a model whose shared fields differ restacks; a robot
    given another robot's model on a robot axis takes that model's rows. Each time every robot's model in the
    stack equals, leaf for leaf, its model in a `MjxRollout` built afresh on the new batch model."""
    import dataclasses

    import jax
    import numpy as np

    from .conftest import SCENE_A, SCENE_B

    def moved(scene, dx):
        return dataclasses.replace(scene, objects=tuple(dataclasses.replace(o, x=o.x + dx) if o.name != "goal" else o
                                                        for o in scene.objects))

    def per_robot(rt, r):   # robot r's model as the stack holds it: its row of a robot axis, else the shared leaf
        axes = jax.tree_util.tree_leaves(rt.mx_axes, is_leaf=lambda a: a is None)
        return [np.asarray(leaf)[r] if ax == 0 else np.asarray(leaf) for leaf, ax in zip(jax.tree_util.tree_leaves(rt.mx), axes)]

    def same_as_fresh(rt, bm):
        fresh = MjxRollout(bm)
        for r in range(bm.R):
            for a, b in zip(per_robot(rt, r), per_robot(fresh, r)):
                np.testing.assert_array_equal(a, b)

    bm = make_batch_model([SCENE_A, SCENE_A])
    rt = MjxRollout(bm)
    mx0 = rt.mx
    assert not any(a == 0 for a in jax.tree_util.tree_leaves(rt.mx_axes))   # one model: no robot axis
    bm2 = bm.with_scenes({1: moved(SCENE_A, 0.03)})
    assert rt.replaced(bm2, [1]).mx is mx0 and rt.bm is bm2     # the same model: nothing read back, nothing set
    same_as_fresh(rt, bm2)
    heavier = dataclasses.replace(SCENE_A, objects=tuple(dataclasses.replace(o, mass=o.mass * 2.0) for o in SCENE_A.objects))
    bm3 = bm2.with_scenes({1: heavier})
    rt.replaced(bm3, [1])
    assert rt.mx is not mx0 and any(a == 0 for a in jax.tree_util.tree_leaves(rt.mx_axes))   # the masses: a robot axis
    same_as_fresh(rt, bm3)
    bm4 = make_batch_model([SCENE_A, SCENE_B])
    rt4 = MjxRollout(bm4)
    bm5 = bm4.with_scenes({0: moved(SCENE_B, -0.02)})   # robot 0 takes a model the stack holds (robot 1's)
    rt4.replaced(bm5, [0])
    same_as_fresh(rt4, bm5)
