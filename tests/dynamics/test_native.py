"""Native backend details: chunking, input shapes, multi-robot models."""

from __future__ import annotations

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model, rollout
from rtcjax.dynamics.native import NativeRollout

from .conftest import probe_inputs


def test_chunked_calls_equal_one_call(probe_model, native_probe, probe_inputs_fx):
    x0, u = probe_inputs_fx
    chunked = NativeRollout(probe_model, chunk=3)(x0, u)
    for a, b in zip(native_probe, chunked):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_each_robot_runs_its_own_scene(probe_model, probe_inputs_fx):
    """Robot 1's scene rolled out alone equals robot 1 inside the 2-robot batch."""
    x0, u = probe_inputs_fx
    both = rollout(probe_model, x0, u, backend="native")
    alone_bm = make_batch_model([probe_model.scenes[1]], layout=probe_model.layout)
    alone = rollout(alone_bm, x0[1:], u[1:], backend="native")
    ok = ~both.unstable[1]
    np.testing.assert_allclose(alone.objects[0][ok], both.objects[1][ok], atol=1e-12)


def test_input_shapes_are_checked(probe_model):
    bm = probe_model
    with pytest.raises(ValueError, match="controls"):
        rollout(bm, bm.initial_state(), np.zeros((2, 3, 3, 3)), backend="native")
    with pytest.raises(ValueError, match="R = 1"):
        rollout(bm, bm.initial_state(), np.zeros((3, 3, 4)), backend="native")
    with pytest.raises(ValueError, match="x0"):
        rollout(bm, np.zeros((2, 2, 5)), np.zeros((2, 2, 3, 4)), backend="native")
    with pytest.raises(ValueError, match="unknown backend"):
        rollout(bm, bm.initial_state(), np.zeros((2, 2, 3, 4)), backend="cuda")


def test_controls_are_clipped_to_actuator_limits(probe_model):
    bm = make_batch_model([probe_model.scenes[0]])
    u = np.zeros((1, 1, 4))   # one knot: the fingertips stop short of the first object
    u[..., 0] = 5.0   # far above V_MAX
    r = rollout(bm, bm.initial_state(), u, backend="native")
    from rtcjax.scene.controls import V_MAX

    assert r.robot[0, 0, -1, 0] == pytest.approx(V_MAX * bm.knot_dt, abs=2e-3)
