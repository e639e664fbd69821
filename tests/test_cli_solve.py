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
        (["SCENE", "--planner", "rrt"], "unknown planner 'rrt'"),
        (["SCENE", "--time-limit", "-5"], "--time-limit must be a positive number"),
        (["SCENE", "--world-noise", "-0.1"], "--world-noise must be a non-negative"),
        (["SCENE", "--backend", "gpu"], "unknown backend 'gpu'"),
        (["SCENE", "--render", "x.mp4"], "must end in .gif or .png"),
    ],
)
def test_bad_inputs_give_one_line_and_status_2(scene_file, tmp_path, args, message):
    args = [str(scene_file) if a == "SCENE" else a for a in args]
    r = rtc("solve", *args, "--json", tmp_path / "o.json", cwd=tmp_path)
    assert r.returncode == 2
    assert message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o.json").exists()
