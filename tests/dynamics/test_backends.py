"""Behaviour of the batched rollout core, asserted on both backends."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from rtcjax.scene import gripper as G

from .conftest import FREE, IN_HAND, K, N_KNOTS, PUSH, UNSTABLE, WALL, probe_inputs


def _knot_s(bm):
    return bm.knot_dt


def test_shapes(probe, probe_model):
    _, r = probe
    R, N, n = probe_model.R, probe_model.N, N_KNOTS
    assert r.robot.shape == (R, K, n + 1, 3)
    assert r.objects.shape == (R, K, n + 1, N, 3)
    assert r.ee.shape == (R, K, n + 1, 2)
    assert r.contact_force.shape == (R, K, n, N)
    assert r.robot_static_contact.shape == (R, K, n)
    assert r.in_hand.shape == (R, K, n + 1, N)
    assert r.unstable.shape == (R, K)
    assert r.final_state.shape == (R, K, probe_model.nx)


def test_free_motion_ends_where_velocities_say(probe, probe_model):
    _, r = probe
    T = N_KNOTS * probe_model.knot_dt
    for rob in range(probe_model.R):
        end = r.robot[rob, FREE, -1]
        np.testing.assert_allclose(end, [0.1 * T, 0.05 * T, 0.2 * T], atol=2e-3)
        # each knot advances by velocity × knot time
        np.testing.assert_allclose(np.diff(r.robot[rob, FREE, :, 0]), 0.1 * probe_model.knot_dt, atol=1.5e-3)
        # nothing touched: no force, no wall, no object moved
        assert r.contact_force[rob, FREE].max() < 1e-6
        assert not r.robot_static_contact[rob, FREE].any()
        np.testing.assert_allclose(r.objects[rob, FREE, -1], r.objects[rob, FREE, 0], atol=1e-6)


def test_push_moves_pushed_object_not_distant_neighbours(probe, probe_model, probe_inputs_fx):
    _, r = probe
    for rob in range(probe_model.R):
        goal = probe_model.goal_slot[rob]
        real = np.nonzero(probe_model.mask[rob])[0]
        pushed = [s for s in real if s != goal][0]
        d = r.objects[rob, PUSH, -1] - r.objects[rob, PUSH, 0]
        assert d[pushed, 0] > 0.05, f"pushed object moved only {d[pushed, 0]:.3f} m"
        assert r.contact_force[rob, PUSH, :, pushed].max() > 1.0
        for s in range(probe_model.N):
            if s != pushed:
                assert np.abs(d[s, :2]).max() < 1e-4, f"slot {s} moved {d[s]} though far from the push"
        # the gripper stopped after 2 knots, the object stopped too (friction)
        v_last = r.objects[rob, PUSH, -1, pushed, 0] - r.objects[rob, PUSH, -2, pushed, 0]
        assert abs(v_last) < 0.01


def test_wall_stops_gripper_and_sets_static_flag(probe, probe_model):
    _, r = probe
    for rob in range(probe_model.R):
        y = r.robot[rob, WALL, :, 1]
        free_end = 0.25 + 0.2 * N_KNOTS * probe_model.knot_dt
        wall_stop = probe_model.scenes[rob].shelf.y_max - G.PALM_HALF[1]   # palm touches first
        assert y[-1] < free_end - 0.05, "the wall did not stop the gripper"
        assert abs(y[-1] - wall_stop) < 0.01, f"gripper stopped at y {y[-1]:.3f}, wall face at {wall_stop:.3f}"
        assert not r.robot_static_contact[rob, WALL, 0]
        assert r.robot_static_contact[rob, WALL, -1]
        assert not r.robot_static_contact[rob, PUSH].any()


def test_object_between_open_fingers_is_reported(probe, probe_model):
    _, r = probe
    for rob in range(probe_model.R):
        goal = probe_model.goal_slot[rob]
        assert not r.in_hand[rob, IN_HAND, 0, goal]
        assert r.in_hand[rob, IN_HAND, -1, goal]
        assert r.in_hand[rob, IN_HAND, -1].sum() == 1
        # the goal was not pushed: it entered the hand without contact
        assert r.contact_force[rob, IN_HAND, :, goal].max() < 1e-6
        assert not r.in_hand[rob, PUSH].any()


def test_unstable_rollout_is_flagged_not_raised(probe, probe_model):
    _, r = probe
    assert r.unstable[:, UNSTABLE].all()
    assert not r.unstable[:, :UNSTABLE].any(), "a diverged sample must not taint its neighbours"


@pytest.mark.parametrize("impl", ["mjx", "mjx_warp"])
def test_backends_agree_at_every_knot(native_probe, impl, probe_model, request):
    """Parity: same scenes and controls on an MJX implementation (float32) and native (float64).

    Two robots with different scenes (sizes, masses, frictions, a padded slot)
    in one call, so a robot read with another robot's model fields would fail.
    Tolerances: 3 mm and 0.03 rad on poses at every knot, forces within
    15 % + 1 N, identical contact and in-hand flags.
    """
    other = request.getfixturevalue(f"{impl}_probe")
    ok = ~native_probe.unstable
    assert np.array_equal(ok, ~other.unstable)
    a, b = native_probe, other
    np.testing.assert_allclose(a.robot[ok][..., :2], b.robot[ok][..., :2], atol=3e-3)
    np.testing.assert_allclose(a.robot[ok][..., 2], b.robot[ok][..., 2], atol=3e-2)
    np.testing.assert_allclose(a.objects[ok][..., :2], b.objects[ok][..., :2], atol=3e-3)
    np.testing.assert_allclose(a.objects[ok][..., 2], b.objects[ok][..., 2], atol=3e-2)
    np.testing.assert_allclose(a.contact_force[ok], b.contact_force[ok], rtol=0.15, atol=1.0)
    assert np.array_equal(a.robot_static_contact[ok], b.robot_static_contact[ok])
    assert np.array_equal(a.in_hand[ok], b.in_hand[ok])


def test_padded_slot_stays_parked(probe, probe_model):
    _, r = probe
    parked = np.nonzero(~probe_model.mask[1])[0]
    assert len(parked) == 1
    p = r.objects[1, :, :, parked[0]]
    ok = ~r.unstable[1]
    np.testing.assert_allclose(p[ok], p[ok][:, :1].repeat(N_KNOTS + 1, axis=1), atol=1e-9)
    assert r.contact_force[1][ok][..., parked[0]].max() == 0.0


def test_warp_contact_pool_overflow_grows_the_pool_and_loses_nothing(probe_model, probe_inputs_fx, mjx_warp_probe,
                                                                      capsys):
    """A pool of one contact per world overflows on the probe's pushes; the call
    must notice (Warp drops contacts silently otherwise), rerun with larger pools,
    say so on stderr, and return what the default pool returns."""
    from rtcjax.dynamics.mjx_backend import MjxRollout

    x0, u = probe_inputs_fx
    small = MjxRollout(probe_model, impl="warp", warp_contacts=1)
    capsys.readouterr()
    r = small(x0, u)
    assert small.warp_contacts > 1
    assert f"{small.warp_contacts} contacts per world from now on" in capsys.readouterr().err
    np.testing.assert_array_equal(r.unstable, mjx_warp_probe.unstable)
    ok = ~r.unstable
    np.testing.assert_allclose(r.objects[ok], mjx_warp_probe.objects[ok], atol=1e-4)
    np.testing.assert_allclose(r.robot[ok], mjx_warp_probe.robot[ok], atol=1e-4)


def test_warp_stream_race_is_run_again_once_and_other_errors_surface(probe_model, probe_inputs_fx, mjx_warp_probe):
    """Warp 1.18 can lose its registry entry for XLA's stream when an old wrapper is
    garbage-collected (seen on an H100). That error must cost one rerun, not the
    rollout; a second one in a row moves the rollout to another graph mode (and a
    third run); with no mode left, or for any other error, the caller sees it."""
    from rtcjax.dynamics.mjx_backend import MjxRollout

    x0, u = probe_inputs_fx
    m = MjxRollout(probe_model, impl="warp")
    compiled = m._fn   # the program of the rollout's current graph mode (a fallback compiles another)

    errors = []  # what the next calls raise, in order

    def fn(*a):
        if errors:
            raise RuntimeError(errors.pop(0))
        return compiled()(*a)

    m._fn = lambda: fn
    race = "FFI callback error: RuntimeError: Warp error: unknown stream [executable_name='jit_run']"
    errors[:] = [race]
    r = m(x0, u)
    assert not errors
    np.testing.assert_array_equal(r.unstable, mjx_warp_probe.unstable)
    np.testing.assert_allclose(r.objects, mjx_warp_probe.objects, atol=1e-6)
    errors[:] = [race, race]              # twice in a row: the rollout moves to another graph mode, its physics unchanged
    key = m.cache_key
    r = m(x0, u)
    assert not errors and m.warp_graph == ("warp_staged" if jax.default_backend() == "gpu" else "none")
    assert m.cache_key != key
    np.testing.assert_array_equal(r.unstable, mjx_warp_probe.unstable)
    np.testing.assert_allclose(r.objects, mjx_warp_probe.objects, atol=1e-6)
    m.warp_graph = "none"                 # no mode left to fall back to: the caller sees the error
    errors[:] = [race, race]
    with pytest.raises(RuntimeError, match="unknown stream"):
        m(x0, u)
    errors[:] = ["CUDA_ERROR_OUT_OF_MEMORY"]
    with pytest.raises(RuntimeError, match="OUT_OF_MEMORY"):
        m(x0, u)


def test_rerun_warp_transient_runs_a_capture_error_once_more_and_nothing_else():
    """The fleet's compiled calls (`Core._run_jax`) and `MjxRollout` share this rule. The unjoined-work
    error is the one that stopped a 1 000-robot mjx-warp warehouse on an H100 after 25 s."""
    from rtcjax.dynamics.mjx_backend import rerun_warp_transient, warp_transient

    unjoined = ("UNKNOWN: FFI callback error: RuntimeError: Warp CUDA error 904: capturing stream has unjoined "
                "work (in function wp_cuda_graph_pause_capture, warp.cu:4058) [executable_name='jit_plan']")
    assert warp_transient(RuntimeError(unjoined)) and warp_transient(RuntimeError("Warp error: unknown stream"))
    assert not warp_transient(RuntimeError("CUDA_ERROR_OUT_OF_MEMORY"))

    def calls(*errors):
        left, n = list(errors), [0]

        def call():
            n[0] += 1
            if left:
                raise RuntimeError(left.pop(0))
            return "result"
        return call, n

    call, n = calls(unjoined)
    assert rerun_warp_transient(call) == "result" and n[0] == 2
    call, n = calls(unjoined, unjoined)                     # twice in a row: the caller sees it
    with pytest.raises(RuntimeError, match="unjoined"):
        rerun_warp_transient(call)
    assert n[0] == 2
    call, n = calls(unjoined, unjoined)                     # twice, and the caller can capture another way
    assert rerun_warp_transient(call, fall_back=lambda: True) == "result" and n[0] == 3
    call, n = calls(unjoined, unjoined)                     # twice, and it has no other way left
    with pytest.raises(RuntimeError, match="unjoined"):
        rerun_warp_transient(call, fall_back=lambda: False)
    assert n[0] == 2
    call, n = calls("CUDA_ERROR_OUT_OF_MEMORY")             # not a capture error
    with pytest.raises(RuntimeError, match="OUT_OF_MEMORY"):
        rerun_warp_transient(call)
    assert n[0] == 1
    call, n = calls(unjoined)                               # not a Warp call
    with pytest.raises(RuntimeError, match="unjoined"):
        rerun_warp_transient(call, warp=False)
    assert n[0] == 1


def test_warp_refuses_what_it_cannot_run(probe_model):
    from rtcjax.dynamics.mjx_backend import MjxRollout, _check_warp_batchable

    from .conftest import require_warp

    require_warp()
    with pytest.raises(ValueError, match="float32"):
        MjxRollout(probe_model, impl="warp", dtype="float64")
    with pytest.raises(ValueError, match="warp_contacts"):
        MjxRollout(probe_model, impl="warp", warp_contacts=0)
    with pytest.raises(ValueError, match="unknown MJX implementation"):
        MjxRollout(probe_model, impl="cuda")
    # robots that differ in a field Warp reads but cannot batch per world
    m = MjxRollout.cached(probe_model, impl="warp")
    axes = m.mx_axes.replace(hfield_data=0)
    with pytest.raises(ValueError, match="hfield_data"):
        _check_warp_batchable(axes)


def test_auto_picks_warp_on_a_gpu_with_warp_lang_and_native_without_a_gpu():
    from rtcjax.dynamics import default_backend, pick_backend

    assert pick_backend(gpu=True, warp=True) == "mjx-warp"
    assert pick_backend(gpu=True, warp=False) == "mjx"
    assert pick_backend(gpu=True, warp=True, dtype="float64") == "mjx"  # Warp runs float32 only
    assert pick_backend(gpu=False, warp=True) == "native"
    import jax

    if not any(d.platform == "gpu" for d in jax.devices()):
        assert default_backend() == "native"
