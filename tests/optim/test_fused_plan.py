"""The fleet step's one call (`Core.plan`): evals and iterations of disjoint robots in one compiled call of
W worlds, bucketed, and the same numbers as the separate `evaluate` and `iterate` calls.

Uses the suite's one MJX model shape (tests/dynamics/conftest.py: R = 2, n = 3 knots) with K = 5 samples.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.optim import costs as C
from rtcjax.optim.batch import TRACES, Core, bucket
from tests.dynamics.conftest import SCENE_A, SCENE_B
from tests.optim.test_fleet_mjx import OPT, _start


def test_buckets_double_from_the_floor_and_stop_at_the_full_call():
    assert [bucket(w, 120, 8) for w in (0, 1, 8, 9, 33, 119, 120)] == [8, 8, 8, 16, 64, 120, 120]
    assert bucket(500, 120, 2048) == 120


def test_a_finer_bucket_ratio_steps_in_multiples_of_128_and_bad_ratios_are_refused(monkeypatch):
    from rtcjax.optim.batch import BUCKET_RATIO, bucket_ratio

    ladder, b = [2048], 2048
    while b < 15000:
        b = bucket(b + 1, 15000, 2048, 1.41)
        ladder.append(b)
    assert ladder == [2048, 2944, 4224, 6016, 8576, 12160, 15000]
    assert all(x % 128 == 0 for x in ladder[:-1])
    assert [bucket(w, 15000, 2048, 1.41) for w in (1, 2048, 2049, 3881, 4225)] == [2048, 2048, 2944, 4224, 6016]
    assert bucket(3, 1000, 1, 1.01) == 128 and bucket(3, 100, 1, 1.01) == 100   # a tiny ratio still moves on (to the next multiple of 128)
    monkeypatch.delenv("RTC_BUCKET_RATIO", raising=False)
    assert bucket_ratio() == BUCKET_RATIO == 2.0
    monkeypatch.setenv("RTC_BUCKET_RATIO", "1.41")
    assert bucket_ratio() == 1.41
    for bad in ("1", "0.5", "2.5", "nan", "fine"):
        monkeypatch.setenv("RTC_BUCKET_RATIO", bad)
        with pytest.raises(ValueError, match="RTC_BUCKET_RATIO"):
            bucket_ratio()


def test_rtc_min_bucket_overrides_the_gpu_floor_and_bad_values_are_refused(monkeypatch):
    from rtcjax.optim.batch import GPU_MIN_BUCKET, gpu_min_bucket

    monkeypatch.delenv("RTC_MIN_BUCKET", raising=False)
    assert gpu_min_bucket() == GPU_MIN_BUCKET
    monkeypatch.setenv("RTC_MIN_BUCKET", "256")
    assert gpu_min_bucket() == 256
    for bad in ("0", "-4", "1e3", "many"):
        monkeypatch.setenv("RTC_MIN_BUCKET", bad)
        with pytest.raises(ValueError, match="RTC_MIN_BUCKET"):
            gpu_min_bucket()


def _plan(core, x0, st, stall, keys, task, h, u):
    evals, going = np.array([True, False]), np.array([False, True])
    return core.plan(x0, u, evals, np.array([2, 3]), st, stall, keys, going, task, h)


@pytest.mark.slow
def test_one_fused_call_gives_what_evaluate_and_iterate_give_apart_and_compiles_once_per_bucket():
    bm = make_batch_model([SCENE_A, SCENE_B])
    full = Core(bm, "mjx", C.CostConfig(), OPT, min_bucket=None)     # the CPU's two: R = 2 (checks only), R · k = 10
    small = Core(bm, "mjx", C.CostConfig(), OPT, min_bucket=4)       # 1 eval + 5 samples = 6 worlds → bucket 8
    assert small.buckets() == [4, 8, 10] and full.buckets() == [2, 10]
    x0, task, st, stall, keys, on, h = _start(full, bm)
    u = np.asarray(st.mean)
    before = TRACES["plan"]
    (bh, okh), (bn, okn), (st_f, stall_f, stuck_f, keys_f), waited = _plan(full, x0, st, stall, keys, task, h, u)
    (sbh, sokh), (sbn, sokn), (st_s, _, _, keys_s), _ = _plan(small, x0, st, stall, keys, task, h, u)
    _plan(small, x0, st, stall, keys, task, h, u)
    assert TRACES["plan"] == before + 2          # W = 10 and W = 8, each once
    assert small.rollouts == 2 * 6 and waited.shape == (2,) and (waited >= 0).all()
    assert small.calls == 2 and small.worlds_run == 2 * 8            # what `rtc bench plan` reports: 6 real, 8 stepped

    # the bucketed call computes the same numbers as the full one
    np.testing.assert_allclose(np.asarray(sbn.total), np.asarray(bn.total), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(st_s.cost), np.asarray(st_f.cost), rtol=1e-5)
    np.testing.assert_array_equal(np.asarray(keys_s), np.asarray(keys_f))
    # robot 0's eval is the evaluate call's; robot 1's iteration is the iterate call's; robot 0 did not iterate
    ebd_h, _ = full.evaluate(x0, u, np.array([True, False]), task, np.array([2, 3]))
    ebd_n, _ = full.evaluate(x0, u, np.array([True, False]), task, h)
    np.testing.assert_allclose(np.asarray(bh.total)[0], np.asarray(ebd_h.total)[0], rtol=1e-5)
    np.testing.assert_allclose(np.asarray(bn.total)[0], np.asarray(ebd_n.total)[0], rtol=1e-5)
    assert float(np.asarray(bh.total)[0, 0]) != float(np.asarray(bn.total)[0, 0])   # two horizons, two prices
    st_i, _, _, keys_i = full.iterate(x0, st, stall, keys, np.array([False, True]), task, h)
    np.testing.assert_allclose(np.asarray(st_f.cost)[1], np.asarray(st_i.cost)[1], rtol=1e-5)
    np.testing.assert_array_equal(np.asarray(keys_f), np.asarray(keys_i))
    assert int(st_f.iteration[0]) == 0 and int(st_f.iteration[1]) == 1
    np.testing.assert_array_equal(np.asarray(st_f.mean[0]), np.asarray(st.mean[0]))


def test_a_robot_cannot_evaluate_and_iterate_in_one_call():
    bm = make_batch_model([SCENE_A, SCENE_B])
    core = Core(bm, "native", C.CostConfig(), OPT)
    both = np.array([True, False])
    with pytest.raises(ValueError, match="cannot evaluate and iterate"):
        core.plan(bm.initial_state(), np.zeros((2, 3, 4)), both, np.full(2, 3), None, None, None, both, None, np.full(2, 3))
