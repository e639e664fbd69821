"""experiments/ch3_parallel.py (Table 3.2): refuses bad input before running anything; a tiny run of one
group of two writes both modes' rows and a report with the operator labelled simulated and the thesis beside it."""

from __future__ import annotations

import csv

import pytest

from tests.experiments import load_experiment


def _load():
    return load_experiment("ch3_parallel")


@pytest.mark.parametrize("argv, msg", [
    (["--group", "1"], "--group"),
    (["--scenes", "6", "--group", "4"], "multiple of --group"),
    (["--t-overall", "0"], "--t-overall"),
    (["--switch-s", "-1"], "--switch-s"),
    (["--runs", "0"], "--scenes and --runs"),
    (["--backend", "gpu"], "--backend"),
    (["--try-reach", "-1"], "--try-reach"),
    (["--operator-give-up", "-1"], "--operator-give-up"),
    (["--restart", "-1"], "--restart"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, msg):
    assert _load().main(argv + ["--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rtc: error: ") and msg in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


def test_tiny_run_writes_both_modes_and_the_table(tmp_path):
    argv = ["--scenes", "2", "--group", "2", "--t-overall", "6", "--t-pushing", "2", "--median-s", "3",
            "--restart", "2", "--out", str(tmp_path), "--name", "t"]
    assert _load().main(argv) == 0
    with open(tmp_path / "t.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted((r["planner"], r["scene"]) for r in rows) == [("individual", "0"), ("individual", "1"),
                                                                ("parallel", "0"), ("parallel", "1")]
    assert all(float(r["waiting_time_s"]) == 0.0 for r in rows if r["planner"] == "individual")
    assert {r["restart"] for r in rows} == {"2"}    # what both modes' reach searches ran with, not the argument
    par = [r for r in rows if r["planner"] == "parallel"]
    assert sum(float(r["waiting_time_s"]) > 0.0 for r in par) >= 1      # both ask at t = 0: one of them queues
    for r in rows:
        assert float(r["overall_s"]) == pytest.approx(float(r["planning_time_s"]) + float(r["guidance_time_s"])
                                                      + float(r["waiting_time_s"]), abs=2e-3)
    md = (tmp_path / "t.md").read_text()
    assert "**The operator is simulated**" in md and "60 %" in md and "70 %" in md and "14.8 ± 9.4" in md
    assert "Reduced run" in md and "Luby's schedule of 2 iterations" in md


def test_a_run_of_other_try_reach_settings_is_refused_and_an_old_csv_counts_as_algorithm_1(tmp_path, capsys):
    head = ["planner", "t_overall", "t_pushing", "median_s", "switch_s", "backend"]
    with open(tmp_path / "t.csv", "w", newline="") as f:   # a CSV from before --try-reach (no such column)
        w = csv.writer(f)
        w.writerow(head)
        w.writerow(["individual", "6.0", "2.0", "3.0", "0.0", "native"])
    base = ["--scenes", "2", "--group", "2", "--t-overall", "6", "--t-pushing", "2", "--median-s", "3", "--out",
            str(tmp_path), "--name", "t"]
    assert _load().main(base + ["--try-reach", "1"]) == 2
    assert "try_reach_s 0.0" in capsys.readouterr().err
    assert _load().main(base + ["--operator-give-up", "3"]) == 2    # an old CSV's operator ignored failure reports
    assert "operator_give_up 0" in capsys.readouterr().err
    assert _load().main(base + ["--restart", "24"]) == 2            # an old CSV's reach grew one tree
    assert "restart 0" in capsys.readouterr().err


def test_the_report_of_a_run_where_no_robot_waited_says_so():
    import argparse

    mod = _load()
    row = {"planner": "parallel", "scene": "0", "run": "0", "success": "True", "guidance_time_s": "0", "overall_s": "1.0",
           "waiting_time_s": "0.000", "planning_time_s": "1.0", "execution_time_s": "3.0", "actions": "0",
           "successful_actions": "0", "failed_actions": "0"}
    args = argparse.Namespace(median_s=2.5, switch_s=0.0, group=2, runs=1, t_overall=60.0, t_pushing=10.0,
                              backend="native", reduced=True, try_reach=5.0, operator_give_up=3, restart=0)
    md = mod.summarise([row, {**row, "planner": "individual"}], args, "a CPU", [])
    assert "None of the 1 parallel robots waited." in md and "tries the reach alone for 5 s" in md
    assert "gives up on an object after 3 failed pushes" in md and "grows one tree, as the thesis" in md
    assert mod.operator_for(0, args).give_up == 3
    assert mod.operator_for(0, argparse.Namespace(**{**vars(args), "operator_give_up": 0})).give_up is None
    assert "ignores failure reports" in mod.summarise([row], argparse.Namespace(**{**vars(args), "operator_give_up": 0}),
                                                       "a CPU", [])
