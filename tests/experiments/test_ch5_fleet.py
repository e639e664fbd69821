"""experiments/ch5_fleet.py: the paired verdict against OR-HITL, and the McNemar test it rests on."""

from __future__ import annotations

import pytest

from tests.experiments import load_experiment


@pytest.fixture(scope="module")
def ch5():
    return load_experiment("ch5_fleet")


@pytest.mark.parametrize("plan,b,c,p,want", [
    ("lower", 17, 1, 1e-4, "PGF better"),
    ("lower", 5, 4, 1.0, "PGF better"),            # faster, successes not significantly apart
    ("n.s.", 81, 19, 1e-9, "PGF better"),          # as fast, significantly more successes
    ("higher", 81, 19, 1e-9, "mixed"),             # slower planning, more successes (1000:100, Session 41)
    ("lower", 1, 17, 1e-4, "mixed"),
    ("higher", 4, 5, 1.0, "PGF worse"),
    ("n.s.", 1, 17, 1e-4, "PGF worse"),
    ("n.s.", 5, 4, 1.0, "no significant difference"),
])
def test_the_verdict_weighs_planning_time_and_successes_alike(ch5, plan, b, c, p, want):
    assert ch5.judge("PGF", plan, b, c, p) == want


def test_mcnemar_counts_the_discordant_orders_and_gives_the_exact_p_value(ch5):
    a = {i: {"success": i < 10} for i in range(20)}        # a solved 0-9
    b = {i: {"success": 8 <= i < 12} for i in range(20)}   # b solved 8-11: only a 0-7, only b 10-11
    x, y, p = ch5.mcnemar(a, b)
    assert (x, y) == (8, 2) and p == pytest.approx(2 * (1 + 10 + 45) / 2 ** 10)
    assert ch5.mcnemar(a, a)[2] == 1.0
