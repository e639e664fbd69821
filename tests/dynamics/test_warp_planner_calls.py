"""mjx-warp under the planner's call pattern (issue 10, section 3).

The planner calls one compiled rollout many times and alternates shapes: one
sample per robot (its initial trajectory, restarts), then K samples per
iteration. On a GPU that pattern gave other costs than native while a single
large call agreed with it (benchmarks/RESULTS.md, session 9). On a CPU the same
JAX program runs, so these tests pin what the CPU can check: a world's rollout
depends neither on the batch it runs in nor on earlier calls of other shapes,
and the CUDA-graph mode option reaches MJX.
"""

from __future__ import annotations

import numpy as np
import pytest

from .conftest import K, UNSTABLE, require_warp


def _finite(r):
    ok = np.ones(r.unstable.shape, bool)
    ok[:, UNSTABLE] = False
    return ok


def test_a_world_does_not_depend_on_its_batch_or_on_earlier_calls(probe_model, probe_inputs_fx, mjx_warp_probe):
    from rtcjax.dynamics.mjx_backend import MjxRollout

    x0, u = probe_inputs_fx
    f = MjxRollout.cached(probe_model, impl="warp")
    ok = _finite(mjx_warp_probe)
    # one sample per robot at a time (the planner's init and restarts), in reverse order
    alone = [f(x0[:, k:k + 1], u[:, k:k + 1]) for k in reversed(range(K))][::-1]
    for k, r in enumerate(alone):
        np.testing.assert_array_equal(r.unstable[:, 0], mjx_warp_probe.unstable[:, k])
        sel = ok[:, k]
        np.testing.assert_allclose(r.objects[sel, 0], mjx_warp_probe.objects[sel, k], atol=1e-6)
        np.testing.assert_allclose(r.robot[sel, 0], mjx_warp_probe.robot[sel, k], atol=1e-6)
        np.testing.assert_allclose(r.contact_force[sel, 0], mjx_warp_probe.contact_force[sel, k], atol=1e-3)
        np.testing.assert_array_equal(r.robot_static_contact[sel, 0], mjx_warp_probe.robot_static_contact[sel, k])
    # the samples shuffled within the batch, then the original batch again after those calls
    perm = np.array([3, 0, 4, 1, 2])
    shuffled = f(x0[:, perm], u[:, perm])
    again = f(x0, u)
    np.testing.assert_allclose(shuffled.objects[ok[:, perm]], mjx_warp_probe.objects[:, perm][ok[:, perm]], atol=1e-6)
    np.testing.assert_array_equal(again.unstable, mjx_warp_probe.unstable)
    np.testing.assert_allclose(again.objects[ok], mjx_warp_probe.objects[ok], atol=1e-6)
    np.testing.assert_allclose(again.contact_force[ok], mjx_warp_probe.contact_force[ok], atol=1e-3)


def test_warp_graph_mode_reaches_mjx_and_bad_modes_are_refused(probe_model, probe_inputs_fx, mjx_warp_probe):
    require_warp()
    import warp as wp

    from rtcjax.dynamics import mjx_backend
    from rtcjax.dynamics.mjx_backend import MjxRollout

    with pytest.raises(ValueError, match="warp_graph"):
        MjxRollout(probe_model, impl="warp", warp_graph="sometimes")
    default = MjxRollout(probe_model, impl="warp")
    assert default.mx.opt._impl.graph_mode == wp.JaxCallableGraphMode.JAX   # MJX's choice on a CPU
    f = MjxRollout(probe_model, impl="warp", warp_graph="none")
    assert f.mx.opt._impl.graph_mode == wp.JaxCallableGraphMode.NONE
    assert f._key != default._key                                             # its own compiled rollout
    x0, u = probe_inputs_fx
    r = f(x0, u)
    ok = _finite(mjx_warp_probe)
    np.testing.assert_array_equal(r.unstable, mjx_warp_probe.unstable)
    np.testing.assert_allclose(r.objects[ok], mjx_warp_probe.objects[ok], atol=1e-6)
    # the module default is read when a rollout is built
    old = mjx_backend.WARP_GRAPH_MODE
    try:
        mjx_backend.WARP_GRAPH_MODE = "none"
        assert MjxRollout(probe_model, impl="warp").mx.opt._impl.graph_mode == wp.JaxCallableGraphMode.NONE
    finally:
        mjx_backend.WARP_GRAPH_MODE = old


def test_rtc_warp_graph_sets_the_process_default():
    """The benchmarks' knob: ``RTC_WARP_GRAPH=warp_staged rtc bench plan …`` runs every rollout in that mode."""
    import os
    import subprocess
    import sys

    code = "from rtcjax.dynamics import mjx_backend as m; print(m.WARP_GRAPH_MODE)"
    for env, want in (("warp_staged", "warp_staged"), ("default", "None"), (None, "None")):
        e = {k: v for k, v in os.environ.items() if k != "RTC_WARP_GRAPH"} | ({} if env is None else {"RTC_WARP_GRAPH": env})
        out = subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True, check=True).stdout
        assert out.strip() == want


def test_the_core_reports_its_warp_pool_and_graph_mode(probe_model):
    """What a warehouse summary records of Warp (`Core.warp`): the pool and graph mode in use; None off Warp."""
    require_warp()
    from rtcjax.dynamics.mjx_backend import WARP_CONTACTS
    from rtcjax.optim.batch import Core
    from rtcjax.optim.costs import CostConfig
    from rtcjax.optim.trajopt import OptConfig

    core = Core(probe_model, "mjx-warp", CostConfig(), OptConfig())
    assert core.warp == {"contacts": core._mjx.warp_contacts, "graph": core._mjx.warp_graph}
    assert core.warp["contacts"] >= WARP_CONTACTS
    assert Core(probe_model, "native", CostConfig(), OptConfig()).warp is None
