"""`WorldBatch`: many worlds' knots at once give, world by world, exactly what `World.step` gives alone."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.dynamics.world import Mismatch, World
from rtcjax.dynamics.worlds import WorldBatch
from rtcjax.scene.random import random_scene

R = 5


@pytest.fixture(scope="module")
def bm():
    return make_batch_model([random_scene("ch4", s) for s in range(R)])


def _controls(knots: int, n: int, seed: int = 0) -> np.ndarray:
    """Forward pushes with some sideways drift: they reach into the clutter and move objects."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-0.05, 0.05, (knots, n, 4))
    u[..., 0] = np.abs(u[..., 0]) + 0.06
    u[..., 3] = 0.0
    return u


def _worlds(bm):
    """Noisy worlds of every robot, one with another mass and friction, one noiseless and one 3-D."""
    ws = [World(bm, robot=r, noise_std=0.02, seed=[3, r]) for r in range(R)]
    ws.append(World(bm, robot=1, noise_std=0.02, seed=[3, 9], mismatch=Mismatch(mass_scale=2.0, friction_scale=0.7)))
    ws.append(World(bm, robot=2))
    ws.append(World(bm, robot=0, noise_std=0.02, seed=[3, 11], real="3d"))
    return ws


def _same(a, b):
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.contact_force, b.contact_force)
    np.testing.assert_array_equal(a.in_hand, b.in_hand)
    assert (a.robot_static_contact, a.unstable, a.time) == (b.robot_static_contact, b.unstable, b.time)


def test_a_batch_of_worlds_steps_each_bit_for_bit_as_it_steps_alone(bm):
    alone, together = _worlds(bm), _worlds(bm)
    u = _controls(10, len(alone))
    wb = WorldBatch()
    pushed = 0.0
    for k in range(len(u)):
        solo = [w.step(u[k, i]) for i, w in enumerate(alone)]
        # a different subset and order each knot: the batch's rows are not the worlds' identities
        order = np.random.default_rng(k).permutation(len(together))[: len(together) - k % 3]
        batched = wb.step([together[i] for i in order], u[k, order])
        for j, i in enumerate(order):
            _same(solo[i], batched[j])
        for i in set(range(len(together))) - set(order.tolist()):   # those left out this knot catch up alone
            _same(solo[i], together[i].step(u[k, i]))
        pushed = max(pushed, max(r.contact_force.max() for r in solo))
    for a, b in zip(alone, together):
        np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
        np.testing.assert_array_equal(a.data.qacc_warmstart, b.data.qacc_warmstart)
        assert a.rng.bit_generator.state == b.rng.bit_generator.state   # the same noise draws, in the same order
    assert pushed > 1.0, "the pushes must make contact, or the contact maxima go untested"


def test_an_unstable_world_stops_its_knot_alone_and_the_others_go_on(bm):
    alone, together = _worlds(bm)[:3], _worlds(bm)[:3]
    for w in (alone[1], together[1]):      # a NaN in one world's simulation
        w.data.qvel[0] = np.nan
    u = _controls(1, 3, seed=4)[0]
    solo = [w.step(u[i]) for i, w in enumerate(alone)]
    batched = WorldBatch().step(together, u)
    for a, b in zip(solo, batched):
        _same(a, b)
    assert batched[1].unstable or alone[1].data.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number > 0
    assert not batched[0].unstable and not batched[2].unstable


def _quiet_worlds(bm):
    """Noiseless worlds (their knot is one engine call): every robot's, one mismatched."""
    return [World(bm, robot=r) for r in range(R)] + [World(bm, robot=3, mismatch=Mismatch(mass_scale=0.5, friction_scale=1.4))]


def test_noiseless_worlds_step_their_knot_in_one_call_bit_for_bit_as_alone(bm):
    alone, together = _quiet_worlds(bm), _quiet_worlds(bm)
    u = _controls(10, len(alone), seed=2)
    wb, pushed, static = WorldBatch(), 0.0, False
    for k in range(len(u)):
        solo = [w.step(u[k, i]) for i, w in enumerate(alone)]
        for a, b in zip(solo, wb.step(together, u[k])):
            _same(a, b)
        pushed = max(pushed, max(r.contact_force.max() for r in solo))
        static |= any(r.robot_static_contact for r in solo)
    for a, b in zip(alone, together):
        np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
        np.testing.assert_array_equal(a.data.qacc_warmstart, b.data.qacc_warmstart)
    assert pushed > 1.0, "the pushes must make contact, or the contact maxima go untested"


@pytest.mark.parametrize("fault", ["nan-velocity", "bad-acceleration"])
def test_a_noiseless_world_that_goes_unstable_reports_as_alone(bm, fault):
    """A bad acceleration stops the knot where `World.step` stops it; a NaN velocity (the engine warns of it and
    resets, where `World.step` steps on) makes that world run its knot again alone: either way, the same report."""
    alone, together = _quiet_worlds(bm)[:3], _quiet_worlds(bm)[:3]
    for w in (alone[1], together[1]):
        if fault == "nan-velocity":
            w.data.qvel[0] = np.nan
        else:
            w.data.qfrc_applied[0] = 1e15
    u = _controls(1, 3, seed=4)[0]
    solo = [w.step(u[i]) for i, w in enumerate(alone)]
    for a, b in zip(solo, WorldBatch().step(together, u)):
        _same(a, b)
    for a, b in zip(alone, together):
        np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
    warned = together[1].data.warning
    if fault == "bad-acceleration":
        assert solo[1].unstable and warned[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
    else:
        assert warned[mujoco.mjtWarning.mjWARN_BADQVEL].number > 0
    assert not solo[0].unstable and not solo[2].unstable


def test_bad_calls_raise(bm):
    ws = _worlds(bm)[:2]
    wb = WorldBatch()
    with pytest.raises(ValueError, match="4 finite numbers"):
        wb.step(ws, [[0.1, 0, 0, 0], [0.1, 0, np.nan, 0]])
    with pytest.raises(ValueError, match="appears twice"):
        wb.step([ws[0], ws[0]], np.zeros((2, 4)))
    with pytest.raises(ValueError, match="2 worlds but 1 controls"):
        wb.step(ws, np.zeros((1, 4)))
    other = World(make_batch_model(random_scene("ch4", 0, n_objects=3)))
    with pytest.raises(ValueError, match="one layout"):
        wb.step([ws[0], other], np.zeros((2, 4)))
    assert ws[0].time == 0.0, "a refused call executes nothing"
