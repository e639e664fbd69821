"""`build_model` compiles once and gives, field for field, the model of the spec that holds its keyframe."""

from __future__ import annotations

import numpy as np
import pytest

from rtcjax.scene.build import DEFAULT_SHAPES, DEFAULT_TIMESTEP, MJX_MAX_CONTACTS, _spec_with_start, build_model
from rtcjax.scene.indices import initial_qpos
from rtcjax.scene.layout import Layout
from rtcjax.scene.random import random_scene


def _arrays(m) -> dict:
    out = {}
    for k in dir(m):
        if not k.startswith("_"):
            v = getattr(m, k, None)
            if isinstance(v, np.ndarray):
                out[k] = v
    return out


@pytest.mark.parametrize("preset", ["ch4", "ch5", "ch3", "ch4-boxes"])
def test_one_compile_gives_the_keyframed_specs_model_field_for_field(preset):
    scenes = [random_scene(preset, s) for s in range(4)]
    layout = Layout.covering(scenes) if preset == "ch4-boxes" else Layout.of(scenes[0])
    for sc in scenes:
        got = build_model(sc, layout)
        want = _spec_with_start(sc, layout, DEFAULT_TIMESTEP, MJX_MAX_CONTACTS, DEFAULT_SHAPES).compile()
        a, b = _arrays(got), _arrays(want)
        assert a.keys() == b.keys() and len(a) > 100
        assert [k for k in a if not np.array_equal(a[k], b[k])] == []
        # the keyframe is the scene's start, not the model's qpos0
        np.testing.assert_array_equal(got.key_qpos[0], initial_qpos(got, sc, layout))
        assert not np.array_equal(got.key_qpos[0], got.qpos0)
