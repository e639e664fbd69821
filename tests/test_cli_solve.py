"""`rtc solve` end to end: a real subprocess, real scene, JSON and GIF files on disk."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.test_cli import rtc

SHELF = {"x_min": 0.20, "x_max": 0.595, "y_min": -0.405, "y_max": 0.405, "wall_thickness": 0.01, "wall_height": 0.31}
FREE = {"version": 1, "shelf": SHELF, "robot": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "goal": "goal",
        "objects": [{"name": "goal", "shape": "cylinder", "radius": 0.03, "half_height": 0.05, "mass": 1.0, "friction": 0.3, "x": 0.5, "y": 0.0, "yaw": 0.0},
                    {"name": "o1", "shape": "box", "half_extents": [0.04, 0.07, 0.05], "mass": 2.0, "friction": 0.5, "x": 0.45, "y": -0.3, "yaw": 0.0}]}


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("solve") / "s.json"
    p.write_text(json.dumps(FREE))
    return p


def test_solve_writes_json_and_gif(scene_file, tmp_path):
    r = rtc("solve", scene_file, "--backend", "native", "--seed", "1", "--time-limit", "30",
            "--json", tmp_path / "out.json", "--render", tmp_path / "out.gif", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "success" in r.stdout.splitlines()[-3]
    d = json.loads((tmp_path / "out.json").read_text())
    for k in ("success", "failure", "planning_time_s", "execution_time_s", "total_time_s", "iterations",
              "replanning_iterations", "cost", "controls"):
        assert k in d
    assert d["success"] is True and d["failure"] is None
    assert d["execution_time_s"] == pytest.approx(3.0)
    assert len(d["controls"]) == 8 and all(len(u) == 4 for u in d["controls"])
    assert set(d["cost"]) >= {"reach", "push", "outside", "force", "static", "blocker", "total"}
    assert (tmp_path / "out.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_solve_prints_a_line_per_iteration_when_it_must_optimise(tmp_path):
    blocked = json.loads(json.dumps(FREE))
    blocked["objects"][0]["x"] = 0.55
    blocked["objects"].append({"name": "a", "shape": "cylinder", "radius": 0.03, "half_height": 0.05, "mass": 1.0,
                               "friction": 0.3, "x": 0.42, "y": 0.0, "yaw": 0.0})
    p = tmp_path / "b.json"
    p.write_text(json.dumps(blocked))
    r = rtc("solve", p, "--backend", "native", "--time-limit", "30", "--render", tmp_path / "b.png", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    iters = [l for l in r.stdout.splitlines() if l.startswith("iter ")]
    assert iters and "cost" in iters[0]
    assert (tmp_path / "b.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "args, message",
    [
        (["missing.json"], "missing.json"),
        (["SCENE", "--planner", "prm"], "unknown planner 'prm'"),
        (["SCENE", "--time-limit", "-5"], "--time-limit must be a positive number"),
        (["SCENE", "--world-noise", "-0.1"], "--world-noise must be a non-negative"),
        (["SCENE", "--backend", "gpu"], "unknown backend 'gpu'"),
        (["SCENE", "--render", "x.mp4"], "must end in .gif or .png"),
        (["SCENE", "--set", "restart_fresh_every=-1"], "--set: restart_fresh_every must be a whole number"),
        (["SCENE", "--set", "time_limit=9"], "--set: time_limit has its own option (--time-limit)"),
        (["SCENE", "--planner", "rrt", "--set", "restart_growth=2"], "--set is for the trajectory-optimisation planners"),
    ],
)
def test_bad_inputs_give_one_line_and_status_2(scene_file, tmp_path, args, message):
    args = [str(scene_file) if a == "SCENE" else a for a in args]
    r = rtc("solve", *args, "--json", tmp_path / "o.json", cwd=tmp_path)
    assert r.returncode == 2
    assert message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o.json").exists()


WALLED = json.loads(json.dumps(FREE))
WALLED["objects"] = [FREE["objects"][0] | {"x": 0.55}] + [
    {"name": n, "shape": "box", "half_extents": [0.04, 0.07, 0.05], "mass": 1000.0, "friction": 0.5, "x": x, "y": y, "yaw": 0.0}
    for n, x, y in (("f", 0.47, 0.0), ("l", 0.55, 0.11), ("r", 0.55, -0.11))]


@pytest.fixture(scope="module")
def fleet_files(tmp_path_factory) -> list[Path]:
    """Three scenes: a free shelf, one that needs the optimiser (a blocker), and a walled-in goal."""
    d = tmp_path_factory.mktemp("fleet")
    blocked = json.loads(json.dumps(FREE))
    blocked["objects"][0]["x"] = 0.55
    blocked["objects"].append({"name": "a", "shape": "cylinder", "radius": 0.03, "half_height": 0.05, "mass": 1.0,
                               "friction": 0.3, "x": 0.42, "y": 0.0, "yaw": 0.0})
    paths = []
    for name, sc in (("free", FREE), ("blocked", blocked), ("walled", WALLED)):
        p = d / f"{name}.json"
        p.write_text(json.dumps(sc))
        paths.append(p)
    return paths


def test_a_fleet_writes_one_result_per_scene_and_a_summary_and_exits_1_if_any_failed(fleet_files, tmp_path):
    r = rtc("solve", *fleet_files, "--backend", "native", "--seed", "4", "--time-limit", "4", "--out", tmp_path / "res",
            cwd=tmp_path)
    assert r.returncode == 1, r.stderr
    assert "robots done" in r.stderr and "2/3 solved" in r.stdout
    res = {p.stem: json.loads((tmp_path / "res" / f"{p.stem}.json").read_text()) for p in fleet_files}
    assert res["free"]["success"] and res["blocked"]["success"] and not res["walled"]["success"]
    assert res["walled"]["failure"] == "timeout"
    for d in res.values():
        assert {"success", "failure", "planning_time_s", "execution_time_s", "iterations", "controls"} <= set(d)
    summ = json.loads((tmp_path / "res" / "summary.json").read_text())
    assert summ["scenes"] == 3 and summ["solved"] == 2 and summ["failures"]["timeout"] == 1
    assert [row["scene"] for row in summ["results"]] == [str(p) for p in fleet_files]
    # the blocked scene alone, same seed: the same plan (results never depend on batch-mates)
    alone = rtc("solve", fleet_files[1], "--backend", "native", "--seed", "4", "--time-limit", "4", "--json",
                tmp_path / "alone.json", "-q", cwd=tmp_path)
    assert alone.returncode == 0, alone.stderr
    a = json.loads((tmp_path / "alone.json").read_text())
    assert a["iterations"] == res["blocked"]["iterations"] and a["controls"] == res["blocked"]["controls"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["A", "B", "--json", "o.json"], "--json and --render take one scene"),
        (["A", "A", "--out", "res"], "share the file stem 'free'"),
        (["A", "--seed", "-1"], "--seed must be a non-negative integer"),
        (["A", "--world", "moon"], "--world must be planar or 3d"),
        (["A", "--mismatch", "mass=0"], "--mismatch: mass scale must be a positive number"),
        (["A", "--mismatch", "gravity=2"], "--mismatch: unknown quantity 'gravity'"),
        (["A", "--json", "/nonexistent/dir/r.json"], "--json: folder '/nonexistent/dir' does not exist"),
        (["A", "--planner", "or-hitl-adaptive", "--operator", "console", "--port", "70000"], "--port must be 0 … 65535"),
    ],
)
def test_fleet_bad_inputs_fail_before_any_planning(fleet_files, tmp_path, args, message):
    args = [str(fleet_files[0]) if a == "A" else str(fleet_files[1]) if a == "B" else a for a in args]
    r = rtc("solve", *args, cwd=tmp_path)
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr
    assert "iter" not in r.stdout and not (tmp_path / "res" / "summary.json").exists()


def test_world_options_reach_the_executing_world(fleet_files, tmp_path):
    """A 3-D world and a heavier world still solve a free shelf; the JSON says so."""
    r = rtc("solve", fleet_files[0], "--backend", "native", "--world", "3d", "--mismatch", "mass=1.5,friction=0.8",
            "--time-limit", "30", "--json", tmp_path / "w.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "w.json").read_text())["success"] is True
