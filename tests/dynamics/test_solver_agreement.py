"""The native world and mjx-warp take the same step from the same state (issue 10, section 3).

Plans are judged on one engine and executed in another (the world is always
native MuJoCo C). With the planar model's line search capped at 8 iterations,
MuJoCo C stopped short in contact-rich steps and its step landed up to 2 mm
from MuJoCo Warp's from the same state; chaotic contact then turned that into
centimetres within a reach (an object jammed against an opening finger in one
engine and not the other, 7.4 kN against 90 N) and the planner's costs stopped
predicting the world. `rtcjax.scene.build.PLANAR_LS_ITERATIONS` lets both
converge; this holds them to it, one engine step at a time, over the
contact-rich part of the planner's first batch on a cluttered ch4 shelf.
"""

from __future__ import annotations

import numpy as np

from rtcjax.dynamics import make_batch_model, rollout
from rtcjax.scene.build import DEFAULT_TIMESTEP

from .conftest import require_warp


def _first_batch(preset="ch4", seed=3, k=16):
    from rtcjax.optim import initial
    from rtcjax.optim.trajopt import OptConfig, OptState, ask, robot_keys
    from rtcjax.scene.random import random_scene

    scene = random_scene(preset, seed)
    bm = make_batch_model(scene)
    x0 = bm.initial_state()
    goal = int(bm.goal_slot[0])
    u0 = initial.reach(bm.robot_pose(x0[0]), bm.object_poses(x0[0])[goal, :2], 8, bm.knot_dt)
    cand, _ = ask(robot_keys(seed, [0]), OptState(np.asarray(u0[None], np.float32), *([None] * 6)), OptConfig(k=k),
                  np.ones(1, bool))
    return scene, bm, x0, np.asarray(cand, np.float64)


def test_native_and_warp_take_the_same_step_from_contact_rich_states():
    require_warp()
    scene, bm, x0, u = _first_batch()
    # one engine step a knot: the rollouts' knot states are every step's state
    bm1 = make_batch_model(scene, knot_dt=DEFAULT_TIMESTEP)
    S = bm.steps_per_knot
    steps = np.repeat(u, S, axis=2)                                   # (1, K, 8·S, 4)
    nat = rollout(bm1, x0, steps, backend="native")
    states = _native_step_states(bm1, x0, steps)                      # (K, T+1, nx): [qpos, qvel] after each step
    # contact-rich steps: some object touched within the step
    touch = nat.contact_force[0].max(axis=-1) > 1.0                    # (K, T)
    ks, ts = np.nonzero(touch)
    assert len(ks) > 500, "the batch should hold many contact steps"
    pick = np.linspace(0, len(ks) - 1, 512).astype(int)
    ks, ts = ks[pick], ts[pick]
    xs = states[ks, ts][None]                                          # (1, 512, nx)
    us = steps[0, ks, ts][None, :, None]                               # (1, 512, 1, 4)
    ref = rollout(bm1, xs, us, backend="native")
    warp = rollout(bm1, xs, us, backend="mjx-warp")
    assert not warp.unstable.any()
    obj = np.abs(warp.objects[0, :, 1, :, :2] - ref.objects[0, :, 1, :, :2]).max(axis=(-1, -2))   # (512,) m
    q = np.abs(warp.final_state[0, :, : bm.nq] - ref.final_state[0, :, : bm.nq]).max(axis=-1)     # m or rad
    # measured (2-core CPU): line search at 8 iterations: objects max 1.1e-4 m, all coordinates p99 9.9e-4;
    # at 20: objects max 1.4e-6 m (float32), all coordinates p99 4.9e-5 (object yaws)
    assert obj.max() < 2e-5, f"one-step object Δ max {obj.max():.1e} m"
    assert np.percentile(q, 99) < 2e-4, f"one-step coordinate Δ p99 {np.percentile(q, 99):.1e}"


def _native_step_states(bm1, x0, steps):
    """(K, T+1, nx) native states after every engine step (knot = one step)."""
    from rtcjax.dynamics.native import step_states

    return step_states(bm1, x0[0], steps[0])
