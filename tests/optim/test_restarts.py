"""Restarts after repeated local minima: the thesis's (the best so far, perturbed) and two options beyond it
(`PlannerConfig.restart_growth`, `PlannerConfig.restart_fresh_every`)."""

from __future__ import annotations

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.fleet.solve import solve
from rtcjax.optim import initial
from rtcjax.optim import step as S
from rtcjax.optim.planners import load
from rtcjax.optim.trajopt import perturb
from tests.optim.test_planner import BLOCKED, WALLED, ticking


def test_one_noise_multiple_per_robot_is_each_robot_perturbed_alone():
    bm = make_batch_model([WALLED] * 3)
    fleet = S.Fleet.make(bm, load("autonomous"), "native")
    fs = S.init(fleet, bm.initial_state(), [1, 2, 3], 0)
    on = np.ones(3, bool)
    scales = [0.5, 3.0, 9.0]
    each, keys_e = perturb(fs.keys, fs.opt.best, np.asarray(scales, np.float32), fleet.cfg.opt, on)
    for r, s in enumerate(scales):
        one, keys_1 = perturb(fs.keys, fs.opt.best, s, fleet.cfg.opt, on)
        np.testing.assert_array_equal(np.asarray(each)[r], np.asarray(one)[r])
        np.testing.assert_array_equal(np.asarray(keys_e), np.asarray(keys_1))
    assert not np.allclose(np.asarray(each)[0], np.asarray(each)[2])


def test_a_growing_restart_noise_multiplies_per_restart_of_the_order_up_to_its_cap():
    cfg = load("autonomous", {"restart_scale": 1.0, "restart_growth": 2.0, "restart_scale_max": 4.0,
                              "restart_fresh_every": 0})
    bm = make_batch_model([WALLED] * 4)
    fleet = S.Fleet.make(bm, cfg, "native")
    fs = S.init(fleet, bm.initial_state(), [1, 2, 3, 4], 0)
    rb = fs.robots.copy()
    rb.restarts[:] = [0, 1, 2, 5]
    on = np.ones(4, bool)
    got, _ = S._restart_means(fleet, fs, rb, fs.opt, fs.keys, on)
    for r, s in enumerate([1.0, 2.0, 4.0, 4.0]):
        want, _ = perturb(fs.keys, fs.opt.best, s, cfg.opt, on)
        np.testing.assert_allclose(np.asarray(got)[r], np.asarray(want)[r], rtol=0, atol=1e-7)


def test_every_mth_restart_of_an_order_starts_from_the_straight_line_of_the_current_state():
    cfg = load("autonomous", {"restart_scale": 1e-4, "restart_scale_max": 1e-4, "restart_fresh_every": 2})
    bm = make_batch_model([WALLED] * 4)
    fleet = S.Fleet.make(bm, cfg, "native")
    fs = S.init(fleet, bm.initial_state(), [1, 2, 3, 4], 0)
    rb = fs.robots.copy()
    rb.restarts[:] = [0, 1, 2, 3]                       # this restart is the order's 1st, 2nd, 3rd, 4th
    x = rb.x.copy()
    x[3, 0] -= 0.05                                     # robot 3 stands elsewhere: its line starts there
    rb = rb._replace(x=x)
    best = np.zeros_like(np.asarray(fs.opt.best))       # a best that is no straight line
    opt = fs.opt._replace(best=best)
    got, _ = S._restart_means(fleet, fs, rb, opt, fs.keys, np.ones(4, bool))
    got = np.asarray(got)
    lines = [initial.reach(bm.robot_pose(x[r]), bm.object_poses(x[r])[bm.goal_slot[r], :2], fleet.n, fleet.dt)
             for r in range(4)]
    for r in (0, 2):   # the thesis's restart: the best so far, perturbed
        assert np.abs(got[r] - best[r]).max() < 1e-3 < np.abs(got[r] - lines[r]).max()
    for r in (1, 3):   # every 2nd: the straight line from where the robot is
        assert np.abs(got[r] - lines[r]).max() < 1e-3 < np.abs(got[r] - best[r]).max()
    assert np.abs(lines[1] - lines[3]).max() > 1e-3


def test_a_planner_with_fresh_and_growing_restarts_still_solves_a_blocked_goal():
    cfg = load("autonomous", {"time_limit": 60.0, "max_iterations": 60, "restart_growth": 1.5, "restart_fresh_every": 2})
    res = solve(BLOCKED, cfg, backend="native", seed=0, clock=ticking())
    assert res.success


@pytest.mark.parametrize("bad, words", [({"restart_growth": 0.5}, "restart_growth"),
                                        ({"restart_growth": float("inf")}, "restart_growth"),
                                        ({"restart_scale_max": 1.0}, "restart_scale_max"),
                                        ({"restart_fresh_every": -1}, "restart_fresh_every"),
                                        ({"restart_fresh_every": True}, "restart_fresh_every"),
                                        ({"restart_fresh_every": 1.5}, "restart_fresh_every")])
def test_bad_restart_settings_are_refused_with_their_name(bad, words):
    with pytest.raises(ValueError, match=words):
        load("autonomous", bad)
