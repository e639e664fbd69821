"""Operator teams: H independent fleets of R/H robots and one operator each, side by side in one batched fleet."""

from __future__ import annotations

import pytest

from rtcjax.fleet.bidding import Bidding
from rtcjax.fleet.solve import FleetRun, OperatorPool
from rtcjax.fleet.warehouse import WarehouseConfig, WarehouseError, parse_teams
from rtcjax.human.simulated import SimulatedOperator
from rtcjax.optim.planners import load
from tests.optim.test_planner import WALLED, ticking


def test_a_teams_operator_serves_its_own_robots_only_while_the_other_team_is_idle():
    pool = OperatorPool(2, teams=2)
    assert pool.members == [[0], [1]]
    assert pool.serve(0.0, 5.0, robot=0, team=0) == 0.0
    assert pool.serve(1.0, 5.0, robot=1, team=0) == 4.0          # operator 1 is free, but not its team's
    assert pool.serve(1.0, 5.0, robot=2, team=1) == 0.0
    assert pool.busy == [(0, 0.0, 5.0, 0), (0, 5.0, 10.0, 1), (1, 1.0, 6.0, 2)]
    assert (pool.free_at(0), pool.free_at(1)) == (10.0, 6.0)
    assert pool.claim(7.0, team=0) is None and pool.claim(7.0, team=1) == 1
    four = OperatorPool(4, teams=2)                                 # two operators a team
    assert four.members == [[0, 1], [2, 3]]
    assert [four.serve(0.0, 5.0, r, team=1) for r in range(3)] == [0.0, 0.0, 5.0]
    assert {h for h, *_ in four.busy} == {2, 3}
    for n, teams in ((3, 2), (2, 0), (2, 3)):
        with pytest.raises(ValueError, match="teams"):
            OperatorPool(n, teams=teams)


def test_a_bid_joins_only_a_window_of_its_own_team():
    b = Bidding(2.0)
    b.bid(0, 10.0, 5.0, team=0)
    b.bid(1, 10.5, 40.0, team=1)                                    # inside team 0's span, but another team
    b.bid(2, 11.0, 9.0, team=0)
    assert b.teams() == [0, 1]
    (w0,) = b.due(float("inf"), team=0)
    assert (w0.winner, w0.losers, w0.close_s) == (2, (0,), 12.0)    # robot 1's gain of 40 is not in it
    (w1,) = b.due(float("inf"))
    assert (w1.winner, w1.losers, w1.close_s) == (1, (), 12.5) and b.windows == []


def _fleet(orders, pool, team=None):
    cfg = load("or-hitl-adaptive", {"time_limit": 8.0, "ask_min_iterations": 3})
    run = FleetRun([WALLED] * len(orders), cfg, "native", seed=0, clock=ticking(0.05),
                   operator=SimulatedOperator(seed=0, backend="native"), orders=orders, pool=pool, team=team)
    return run.run()


def _outcome(res):
    return (res.success, res.iterations, res.human_inputs, round(res.queued_time_s, 9), round(res.human_time_s, 9))


def test_each_team_of_a_fleet_runs_as_its_own_fleet_of_one_operator():
    # four walled-in robots that all need help, two teams of two: each team's robots queue for their own operator
    # only, exactly as a fleet of those two robots alone with one operator does
    pool = OperatorPool(2, teams=2)
    both = _fleet([1, 2, 3, 4], pool, team=[0, 0, 1, 1])
    assert all(h == (0 if r < 2 else 1) for h, _, _, r in pool.busy) and {h for h, *_ in pool.busy} == {0, 1}
    for k, orders in enumerate(([1, 2], [3, 4])):
        alone = _fleet(orders, OperatorPool(1))
        assert [_outcome(r) for r in both[2 * k:2 * k + 2]] == [_outcome(r) for r in alone]
    shared = OperatorPool(2)                                        # one pool of two: any operator serves any robot
    _fleet([1, 2, 3, 4], shared)
    assert any(h == 1 and r < 2 for h, _, _, r in shared.busy)


def test_teams_are_refused_where_they_cannot_be():
    with pytest.raises(ValueError, match="team"):
        FleetRun([WALLED] * 2, load("autonomous"), "native", pool=OperatorPool(1), team=[0, 1])
    with pytest.raises(WarehouseError, match="need 2 teams"):
        WarehouseConfig(robots=5, orders=5, operators=2, teams=(2, 2))
    with pytest.raises(WarehouseError, match="need 3 teams"):
        WarehouseConfig(robots=4, orders=4, operators=3, teams=(2, 2))
    with pytest.raises(WarehouseError, match="SIZExCOUNT"):
        parse_teams("5by2", 10, 2)
    with pytest.raises(WarehouseError, match="evenly"):
        parse_teams("even", 5, 2)
    with pytest.raises(WarehouseError, match="--operators must be at least 1"):   # not a division by zero
        parse_teams("even", 4, 0)
    assert parse_teams("1x2,3x1", 5, 3) == (1, 1, 3) and parse_teams("even", 6, 2) == (3, 3) and parse_teams(None, 6, 2) == ()
    assert list(WarehouseConfig(robots=5, orders=5, operators=3, teams=[1, 1, 3]).team_of()) == [0, 1, 2, 2, 2]


def test_pgf_bids_for_its_own_teams_operator():
    # the fake predictor of tests/fleet/test_bidding.py: robot k's gain at the fleet's first feature rows is gains[k]
    # (robot 3 never bids); in one team robot 1 wins and 0 and 2 lose, in two teams robot 2 wins team 1's window
    import numpy as np

    cfg = load("pgf", {"time_limit": 4.0, "ask_min_iterations": 1000})
    windows = []
    run = FleetRun([WALLED] * 4, cfg, "native", seed=0, clock=ticking(0.05), operator=SimulatedOperator(seed=0, backend="native"),
                   orders=[1, 2, 3, 4], pool=OperatorPool(2, teams=2), team=[0, 0, 1, 1],
                   gain=lambda x: np.asarray([30.0, 50.0, 10.0, 0.5]) if len(x) == 4 else np.zeros(len(x)))
    run.on_window = windows.append
    run.run()
    first = sorted(windows[:2], key=lambda w: w.winner)
    assert [(w.winner, w.losers) for w in first] == [(1, (0,)), (2, ())]
    assert all({run.team[r] for r in w.waits} == {run.team[w.winner]} for w in windows)


def test_a_warehouse_of_teams_books_each_operator_on_its_own_robots_only(tmp_path):
    from rtcjax.fleet.warehouse import EventLog, run_warehouse

    cfg = WarehouseConfig(robots=4, orders=4, preset="ch5", seed=1, planner="or-hitl-fixed", help_after=1e-9,
                          operators=2, teams=(2, 2), time_limit=5.0, planning_clock_s=0.2, backend="native")
    s = run_warehouse(cfg, tmp_path / "run")
    ops = [e for e in EventLog.read(tmp_path / "run" / "events.jsonl") if e["type"] == "operator"]
    assert s["orders"] == 4 and {e["operator"] for e in ops} == {0, 1}
    assert all(e["operator"] == e["robot"] // 2 for e in ops)


def test_a_teams_configuration_survives_its_config_file_and_another_split_is_another_run(tmp_path):
    import json
    from dataclasses import asdict

    from rtcjax.fleet.warehouse import _prepare

    cfg = WarehouseConfig(robots=6, orders=6, operators=3, teams=(1, 2, 3))
    back = WarehouseConfig(**json.loads(json.dumps(asdict(cfg))))   # config.json holds a list
    assert back.teams == (1, 2, 3) and back.same_run(cfg)
    _prepare(cfg, tmp_path / "run", resume=False)
    with pytest.raises(WarehouseError, match="teams differ"):
        _prepare(WarehouseConfig(robots=6, orders=6, operators=3, teams=(2, 2, 2)), tmp_path / "run", resume=True)
