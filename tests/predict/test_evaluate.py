"""The measured gain (`rtcjax.predict.evaluate`) on hand-made datasets with known cost changes."""

import numpy as np
import pytest

from rtcjax.predict.evaluate import current_total, measured_gain
from rtcjax.predict.features import FEATURES, Dataset


def _ds(now: list[float], change: list[float]) -> Dataset:
    """Rows whose total at i is split over c_d, c_f, c_b (2:1:1) and whose target is now + change."""
    x = np.zeros((len(now), len(FEATURES)))
    for t, w in (("reach", 0.5), ("force", 0.25), ("blocker", 0.25)):
        x[:, FEATURES.index(f"{t}[i]")] = np.asarray(now) * w
        x[:, FEATURES.index(f"{t}[i-1]")] = 999.0   # history must not count as the current total
    x[:, 0] = 10
    return Dataset(x, np.asarray(now) + np.asarray(change), np.arange(len(now)))


def test_current_total_is_the_sum_of_the_three_terms_at_i():
    assert current_total(_ds([100.0, 40.0], [0.0, 0.0])).tolist() == [100.0, 40.0]


def test_help_that_lowers_the_cost_more_than_autonomy_gives_a_positive_gain_in_each_bin():
    # low costs: autonomy −5, help −15 (gain +10); high costs: autonomy −20, help −10 (gain −10)
    auto = _ds([50, 60, 200, 210], [-5, -5, -20, -20])
    human = _ds([55, 58, 205, 208], [-15, -15, -10, -10])
    g = measured_gain(auto, human, bins=2)
    # autonomous rows outside the helped rows' range (50, 210) match none
    assert [(b["n_auto"], b["n_human"]) for b in g] == [(1, 2), (1, 2)]
    assert [b["gain"] for b in g] == pytest.approx([10.0, -10.0])
    assert g[0]["change_auto"] == pytest.approx(-5.0) and g[1]["change_human"] == pytest.approx(-10.0)
    assert g[0]["lo"] == 55 and g[1]["hi"] == 208   # bins span the helped rows' costs


def test_a_bin_without_autonomous_rows_has_no_gain_and_no_help_no_bins():
    g = measured_gain(_ds([10, 11], [0, 0]), _ds([100, 300], [-1, -2]), bins=2)
    assert [b["gain"] for b in g] == [None, None] and g[1]["n_human"] == 1
    assert measured_gain(_ds([10], [0]), _ds([], [])) == []
    with pytest.raises(ValueError):
        measured_gain(_ds([10], [0]), _ds([10], [0]), bins=0)
