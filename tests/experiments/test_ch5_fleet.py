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


def test_teams_give_each_size_its_fleets_and_each_size_its_own_robots_outcomes(ch5, tmp_path):
    import argparse
    import json

    from rtcjax.fleet.warehouse import WarehouseConfig

    args = argparse.Namespace(orders=10, team_orders=1)
    assert ch5.team_sizes(args, [1, 4]) == (1,) * 10 + (4, 4, 4)          # ⌈10/4⌉ = 3 fleets of 4: 12 orders
    assert ch5.team_sizes(argparse.Namespace(orders=10, team_orders=2), [5]) == (5,)
    teams = (1, 1, 2)                                                        # robots 0, 1 alone; 2 and 3 together
    cfg = WarehouseConfig(robots=4, orders=4, operators=3, teams=teams, planner="or-hitl-adaptive")
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(cfg.__dict__ | {"teams": list(teams)}))

    def outcome(robot, ok, planning):
        return {"v": 1, "type": "outcome", "robot": robot, "order": robot, "success": ok, "failure": None if ok else "timeout",
                "planning_time_s": planning, "human_time_s": 0.0, "total_time_s": planning + 1, "start_s": 0.0,
                "end_s": planning + 1, "first_help_iteration": None}

    ev = [outcome(0, True, 2.0), outcome(1, False, 4.0), outcome(2, True, 6.0), outcome(3, True, 8.0),
          {"v": 1, "type": "operator", "operator": 2, "robot": 3, "start_s": 1.0, "end_s": 3.0}]
    (run / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in ev))
    by = ch5.split_by_size({"folder": str(run), "wall_s_last_part": 9.0}, teams)
    assert sorted(by) == [1, 2]
    (s1, o1), (s2, o2) = by[1], by[2]
    assert (s1["orders"], s1["successes"], sorted(o1)) == (2, 1, [0, 1])
    assert (s2["orders"], s2["successes"], sorted(o2)) == (2, 2, [2, 3])
    assert s1["optimisation_time_s"]["mean"] == 3.0 and s2["optimisation_time_s"]["mean"] == 7.0
