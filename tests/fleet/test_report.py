"""The warehouse report's pictures draw what a run can produce."""

from __future__ import annotations

from rtcjax.fleet import report


def test_time_histograms_draw_times_equal_but_for_rounding(tmp_path):
    # a planning clock charges every order sums of the same step: 25 × 0.2 s twice, in other orders of addition
    a, b = sum([0.2] * 25), 0.2 * 25
    assert a != b and abs(a - b) < 1e-12
    outs = [{"type": "outcome", "total_time_s": t, "planning_time_s": t, "human_time_s": 0.0} for t in (a, b, a)]
    report.times(outs, tmp_path / "times.png")
    assert (tmp_path / "times.png").stat().st_size > 0
