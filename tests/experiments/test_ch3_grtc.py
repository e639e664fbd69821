"""experiments/ch3_grtc.py: refuses bad input before running anything; a tiny sweep writes its CSV,
report (the operator labelled simulated, the thesis beside it) and plot, and a rerun resumes."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _load():
    spec = importlib.util.spec_from_file_location("ch3_grtc", ROOT / "experiments" / "ch3_grtc.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("argv, msg", [
    (["--planners", "rrt,astar"], "--planners"),
    (["--t-overall", "0"], "--t-overall"),
    (["--runs", "0"], "--scenes and --runs"),
    (["--backend", "gpu"], "--backend"),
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
    assert (tmp_path / "t.png").stat().st_size > 0
    capsys.readouterr()
    assert mod.main(argv) == 0          # everything is done: the rerun adds no row and runs nothing
    assert "run 0" not in capsys.readouterr().out
    with open(tmp_path / "t.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == 2
    # the same sweep with another T_overall would mix settings: refused, nothing added
    assert mod.main([a if a != "4" else "5" for a in argv]) == 2
    assert "other settings" in capsys.readouterr().err
