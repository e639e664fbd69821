"""`rtc bench plan`'s fleet row says when its robots finished (the fleet's wall is its slowest robot's)."""

from __future__ import annotations

from rtcjax.bench.plan import done_by, run, table


def test_done_by_gives_the_second_by_which_each_share_of_the_robots_had_finished():
    ends = [5.0, 1.0, 3.0, 2.0, 4.0, 6.0, 7.0, 8.0, 9.0, 60.0]   # one robot ran to its limit
    assert done_by(ends, 10) == {"50": 5.0, "90": 9.0, "99": 60.0, "100": 60.0}
    assert done_by([1.0, 2.0], 3) == {"50": 2.0, "90": None, "99": None, "100": None}   # one never reported
    assert done_by([], 0) is None


def test_a_fleet_row_times_its_robots_finishing_within_its_wall():
    rows = run(robots=(3,), backend="native", time_limit=20.0, baseline=False, log=lambda s: None)
    (r,) = rows
    d = r.done_by_s
    assert list(d) == ["50", "90", "99", "100"] and None not in d.values()
    assert 0 < d["50"] <= d["90"] <= d["99"] <= d["100"] <= r.wall_s
    assert " / ".join(f"{v:.1f}" for v in d.values()) in table(rows)
    assert [x["seed"] for x in r.per_robot] == [0, 1, 2] and max(x["done_s"] for x in r.per_robot) == d["100"]
    assert sum(x["success"] for x in r.per_robot) == r.solved
    assert all(x["replans"] >= 0 and x["execution_time_s"] > 0 for x in r.per_robot if x["success"])


def test_a_noisy_world_reaches_every_robot_of_the_fleet_and_is_named_in_its_row():
    # the same 3 problems in Worlds with 0.1 m/s velocity noise: the plans no longer hold as planned
    exact = run(robots=(3,), backend="native", time_limit=5.0, baseline=False, log=lambda s: None)
    noisy = run(robots=(3,), backend="native", time_limit=5.0, baseline=False, log=lambda s: None, world_noise=0.1)
    outcome = lambda row: [(x["success"], x["iterations"], x["failure"]) for x in row.per_robot]   # noqa: E731
    assert exact[0].world_noise == 0.0 and noisy[0].world_noise == 0.1 and exact[0].seed == 0
    assert outcome(noisy[0]) != outcome(exact[0])
    assert "native, world noise 0.1 m/s" in table(noisy) and "world noise" not in table(exact)


def test_planner_settings_reach_every_robot_of_the_fleet_and_are_named_in_its_row():
    # at most one optimiser iteration a robot: a robot that needs more fails where it succeeded before
    kw = dict(robots=(3,), backend="native", time_limit=20.0, baseline=False, log=lambda s: None)
    plain, capped = run(**kw), run(**kw, settings={"max_iterations": 1})
    assert plain[0].settings is None and capped[0].settings == {"max_iterations": 1}
    assert any(x["iterations"] > 1 for x in plain[0].per_robot), "the test needs a robot that iterates"
    for p, c in zip(plain[0].per_robot, capped[0].per_robot):
        assert c["iterations"] <= 1
        assert (c["success"], c["failure"]) == ((p["success"], p["failure"]) if p["iterations"] <= 1
                                                 else (False, "optimisation"))
    assert "native, max_iterations=1" in table(capped) and "max_iterations" not in table(plain)
