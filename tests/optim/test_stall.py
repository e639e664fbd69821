"""Stall rules: a flat history is a local minimum, a falling one is not."""

import numpy as np

from rtcjax.optim.stall import StallConfig, local_minimum, stall_init, stall_update, timed_out


def test_flat_history_fires_after_two_flat_iterations():
    assert not local_minimum([900.0, 890.0])           # one flat step
    assert local_minimum([900.0, 890.0, 880.0])        # two in a row


def test_falling_history_never_fires():
    h = [3000.0 - 120.0 * i for i in range(20)]
    assert not local_minimum(h)
    st = stall_init([h[0]])
    for c in h[1:]:
        st, stuck = stall_update(st, [c])
        assert not stuck[0]


def test_a_jump_counts_like_a_flat_step():
    assert local_minimum([500.0, 1800.0, 1810.0])      # +1300 then flat
    assert not local_minimum([500.0, 1400.0, 1000.0])  # +900, −400: neither


def test_count_resets_on_progress_and_is_per_robot():
    st = stall_init([1000.0, 1000.0])
    st, s = stall_update(st, [990.0, 800.0])
    st, s = stall_update(st, [700.0, 795.0])
    assert s.tolist() == [False, False]
    st, s = stall_update(st, [690.0, 790.0])
    assert s.tolist() == [False, True]


def test_thresholds_are_configurable():
    cfg = StallConfig(flat=5.0, consecutive=3)
    assert not local_minimum([100, 90, 80, 70], cfg)
    assert local_minimum([100, 99, 98, 97], cfg)


def test_infinite_costs_in_a_row_are_flat():
    assert local_minimum([np.inf, np.inf, np.inf])


def test_fixed_timeout():
    assert not timed_out(4.9, 5.0)
    assert timed_out(5.0, 5.0)
