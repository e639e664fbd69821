"""`rtc solve --planner rrt|kpiece|grtc-hitl|…` end to end: real subprocesses, a real scene, JSON and GIF on disk."""

from __future__ import annotations

import json

import pytest

from tests.test_cli import rtc

from .test_search import OPEN

FIELDS = ("success", "failure", "planning_time_s", "execution_time_s", "total_time_s", "iterations", "controls", "planner",
          "backend", "seed", "human_time_s", "human_inputs", "failed_inputs", "operator",
          "tree_nodes", "propagations", "searches", "guidance_time_s", "control_duration_s")


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("search") / "open.json"
    p.write_text(OPEN.to_json())
    return p


def test_rrt_solves_writes_the_result_fields_and_renders(scene_file, tmp_path):
    r = rtc("solve", scene_file, "--planner", "rrt", "--time-limit", "60", "--seed", "3", "--json", tmp_path / "r.json",
            "--render", tmp_path / "r.gif", cwd=tmp_path)
    assert r.returncode == 0, r.stderr + r.stdout
    d = json.loads((tmp_path / "r.json").read_text())
    assert set(FIELDS) <= set(d)
    assert d["success"] is True and d["failure"] is None and d["planner"] == "rrt" and d["backend"] == "native"
    assert d["tree_nodes"] >= 2 and d["propagations"] >= d["tree_nodes"] - 1 and d["searches"] == 1
    assert d["execution_time_s"] == pytest.approx(len(d["controls"]) * 1.0) and len(d["controls"]) >= 2
    assert (tmp_path / "r.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_grtc_hitl_with_the_simulated_operator(scene_file, tmp_path):
    r = rtc("solve", scene_file, "--planner", "grtc-hitl", "--operator", "simulated", "--time-limit", "60", "--seed", "0",
            "--json", tmp_path / "h.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr + r.stdout
    assert "operator: simulated (not a person); it gives up on an object after 3 failed pushes" in r.stdout
    d = json.loads((tmp_path / "h.json").read_text())
    assert d["success"] is True and d["operator"] == "simulated" and d["human_inputs"] >= 1 and d["human_time_s"] > 0
    assert d["operator_give_up"] == 3                  # the default; --operator-give-up 0: one that ignores reports


def test_grtc_hitl_tries_the_reach_before_asking(scene_file, tmp_path):
    r = rtc("solve", scene_file, "--planner", "grtc-hitl", "--try-reach", "30", "--reach-limit", "20", "--time-limit", "60",
            "--seed", "0", "--json", tmp_path / "t.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr + r.stdout
    d = json.loads((tmp_path / "t.json").read_text())
    assert d["success"] is True and d["human_inputs"] == 0 and d["human_time_s"] == 0 and d["try_reach_s"] == 30.0
    assert d["reach_s"] == 20.0
    assert d["operator_give_up"] == 3


@pytest.mark.parametrize("args, msg", [(("--planner", "grtc-hitl", "--operator", "nobody"), "unknown operator"),
                                       (("--planner", "kpiece", "--low-level", "prm"), "--low-level"),
                                       (("--planner", "grtc-hitl", "--try-reach", "-1"), "--try-reach"),
                                       (("--planner", "rrt", "--try-reach", "5"), "--try-reach"),
                                       (("--planner", "grtc-hitl", "--reach-limit", "20"), "--reach-limit"),
                                       (("--planner", "grtc-hitl", "--try-reach", "5", "--reach-limit", "-1"),
                                        "--reach-limit"),
                                       (("--planner", "grtc-hitl", "--operator-give-up", "-1"), "--operator-give-up"),
                                       (("--planner", "rrt", "--restart", "-1"), "--restart"),
                                       (("--planner", "autonomous", "--restart", "24"), "--restart"),
                                       (("--planner", "rrt", "--operator-give-up", "2"), "--operator-give-up"),
                                       (("--planner", "autonomous", "--operator-give-up", "2"), "--operator-give-up"),
                                       (("--planner", "grtc-hitl", "--operator", "console", "--operator-give-up", "2"),
                                        "--operator-give-up")])
def test_bad_input_is_one_line_and_exit_2(scene_file, tmp_path, args, msg):
    r = rtc("solve", scene_file, *args, "--json", tmp_path / "x.json", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.startswith("rtc: error:") and msg in r.stderr and len(r.stderr.splitlines()) == 1
    assert not (tmp_path / "x.json").exists()
