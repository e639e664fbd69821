"""experiments/ch3_grtc.py: refuses bad input before running anything; a tiny sweep writes its CSV,
report (the operator labelled simulated, the thesis beside it) and plot, and a rerun resumes."""

from __future__ import annotations

import csv

import pytest

from tests.experiments import load_experiment


def _load():
    return load_experiment("ch3_grtc")


@pytest.mark.parametrize("argv, msg", [
    (["--planners", "rrt,astar"], "--planners"),
    (["--t-overall", "0"], "--t-overall"),
    (["--runs", "0"], "--scenes and --runs"),
    (["--backend", "gpu"], "--backend"),
    (["--low-level", "prm"], "--low-level"),
    (["--try-reach", "-2"], "--try-reach"),
    (["--reach-limit", "20"], "--reach-limit"),
    (["--first-scene", "-1"], "--first-scene"),
    (["--operator-give-up", "-1"], "--operator-give-up"),
    (["--restart", "-1"], "--restart"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, msg):
    assert _load().main(argv + ["--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rtc: error: ") and msg in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


def test_tiny_sweep_writes_rows_report_and_plot_and_resumes(tmp_path, capsys):
    mod = _load()
    argv = ["--scenes", "1", "--runs", "1", "--t-overall", "4", "--t-pushing", "2", "--planners", "rrt,grtc-hitl",
            "--reduced", "test size", "--out", str(tmp_path), "--name", "t"]
    assert mod.main(argv) == 0
    with open(tmp_path / "t.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["planner"] for r in rows) == ["grtc-hitl", "rrt"]
    for r in rows:
        assert r["success"] in ("True", "False")
        assert float(r["planning_time_s"]) + float(r["guidance_time_s"]) > 0.0
    hitl = next(r for r in rows if r["planner"] == "grtc-hitl")
    assert int(hitl["actions"]) >= 1 and float(hitl["guidance_time_s"]) > 0.0
    md = (tmp_path / "t.md").read_text()
    assert "simulated" in md and "72 %" in md and "Reduced run" in md and "test size" in md
    overall = md.split("## Overall")[1].split("## Per scene")[0]
    for r in rows:                                  # one run each: its time is the mean; the median counts it if solved
        t = float(r["planning_time_s"]) + float(r["guidance_time_s"])
        cells = [c.strip() for c in next(l for l in overall.splitlines() if l.startswith(f"| {r['planner']} |")).split("|")]
        assert cells[4] == f"{t:.1f}" and cells[5] == (f"{t:.1f}" if r["success"] == "True" else "–")
    goal = md.split("## Goal (issue 13)")[1]       # the goal, judged for each planner that ran
    for p, thesis, rate_needed, tenth_s in (("rrt", "vs 11 %", 0.11, 15.0), ("grtc-hitl", "vs 72 %", 0.72, 10.0)):
        row = next(line for line in goal.splitlines() if line.startswith(f"| {p} |"))
        r = next(r for r in rows if r["planner"] == p)         # one run each
        rate, t = r["success"] == "True", float(r["planning_time_s"]) + float(r["guidance_time_s"])
        assert f"{100 * rate:.0f} % {thesis}" in row
        assert ("| met |" in row) == (rate >= rate_needed and t <= tenth_s)
    assert "≥ 90 %: " in goal
    assert (tmp_path / "t.png").stat().st_size > 0
    capsys.readouterr()
    assert mod.main(argv) == 0          # everything is done: the rerun adds no row and runs nothing
    assert "run 0" not in capsys.readouterr().out
    with open(tmp_path / "t.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == 2
    # the same sweep with another T_overall, or GRTC trying the reach first, would mix settings: refused
    assert mod.main([a if a != "4" else "5" for a in argv]) == 2
    assert "other settings" in capsys.readouterr().err
    assert mod.main(argv + ["--try-reach", "1"]) == 2
    assert "try-reach" in capsys.readouterr().err
    assert mod.main(argv + ["--operator-give-up", "3"]) == 2    # GRTC-HITL's operator would differ between rows
    assert "operator-give-up" in capsys.readouterr().err
    with open(tmp_path / "t.csv", newline="") as f:
        assert [(r["try_reach_s"], r["operator_give_up"]) for r in csv.DictReader(f)] == [("0.0", "0"), ("0.0", "0")]
    assert "It ignores failure reports" in (tmp_path / "t.md").read_text()


def test_a_csv_from_before_low_level_resumes_as_rrt_and_refuses_kpiece(tmp_path, capsys):
    """A sweep written before ``--low-level`` existed (its GRTC searches were RRT) keeps every row: resumed with
    the default it runs nothing more; resumed with ``--low-level kpiece`` it is refused, the rows untouched."""
    mod = _load()
    old_fields = [f for f in mod.FIELDS if f != "low_level"]
    row = {"planner": "rrt", "noise": "0.0", "seed": "0", "scene": "0", "run": "0", "success": "True", "failure": "",
           "planning_time_s": "1.000", "guidance_time_s": "0.000", "execution_time_s": "3.000", "actions": "0",
           "successful_actions": "0", "failed_actions": "0", "tree_nodes": "10", "propagations": "40",
           "searches": "1", "t_overall": "4.0", "t_pushing": "2.0", "backend": "native"}
    path = tmp_path / "t.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=old_fields)
        w.writeheader()
        w.writerow(row)
    argv = ["--scenes", "1", "--runs", "1", "--t-overall", "4", "--t-pushing", "2", "--planners", "rrt",
            "--out", str(tmp_path), "--name", "t"]
    assert mod.main(argv + ["--low-level", "kpiece"]) == 2
    assert "low level rrt" in capsys.readouterr().err
    assert mod.main(argv) == 0
    assert "run 0" not in capsys.readouterr().out        # the old row counts: nothing was run again
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1 and rows[0]["low_level"] == "rrt" and rows[0]["planning_time_s"] == "1.000"
    assert "low-level planner rrt (thesis)" in (tmp_path / "t.md").read_text()


def test_the_experiment_asks_the_operator_of_rtc_solve(monkeypatch):
    """GRTC-HITL here is `rtc solve --planner grtc-hitl --operator simulated`: an operator that offers only
    pushes with an approach state clear of the walls (the experiment once built one without that filter)."""
    import rtcjax.fleet.search_solve as S
    from rtcjax.scene.random import random_scene
    from rtcjax.search.grtc import approachable

    seen = {}
    monkeypatch.setattr(S, "solve_search", lambda scene, planner, **kw: seen.update(kw, planner=planner))
    mod = _load()
    args = mod.argparse.Namespace(t_overall=4.0, t_pushing=2.0, backend="native", world_noise=0.0, low_level="kpiece",
                                  try_reach=3.0)
    mod.solve_one("grtc-hitl", random_scene("ch3", 0), 0, 1, args)
    op = seen["operator"]
    assert seen["planner"] == "grtc-hitl" and seen["low_level"] == "kpiece" and seen["try_reach_s"] == 3.0
    mod.solve_one("rrt", random_scene("ch3", 0), 0, 1, args)
    assert seen["planner"] == "rrt" and seen["try_reach_s"] is None          # the unguided planners ignore it
    assert seen["restart"] == 0                        # --restart 0 (the default): one tree, as OMPL and the thesis
    assert op.simulated and op.accept is approachable and op.seed == mod.run_seed(0, 1)
    assert op.give_up is None                          # --operator-give-up 0 (the default): it ignores reports
    mod.solve_one("grtc-hitl", random_scene("ch3", 0), 0, 1, mod.argparse.Namespace(**vars(args), operator_give_up=3))
    assert seen["operator"].give_up == 3
