"""benchmarks/fleet_tail.py: robots done over wall time from a progress bar or `rtc bench plan` JSON."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "fleet_tail.py"
_spec = importlib.util.spec_from_file_location("fleet_tail", SCRIPT)
fleet_tail = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fleet_tail)
from_json, from_log = fleet_tail.from_json, fleet_tail.from_log

LOG = ("R=4 fleet:   0%|          | 0/4 [00:00<?, ?robot/s]\r"
       "R=4 fleet:  50%|#####     | 2/4 [00:12<00:12,  6.2robot/s]\r"
       "WARNING: Nan, Inf or huge value in QACC\nR=4 fleet:  75%|#######   | 3/4 [00:15<00:05, 1robot/s]\r"
       "R=4 fleet: 100%|##########| 4/4 [01:08<00:00, 0.1robot/s]\n")


def test_a_bar_gives_its_robots_done_by_its_clock():
    assert from_log(LOG) == (4, [(0, 0), (12, 2), (15, 3), (68, 4)])


def test_plan_json_gives_each_robots_finish_and_the_unsolved_ones():
    row = {"mode": "fleet", "robots": 3, "per_robot": [
        {"seed": 0, "success": True, "done_s": 9.0}, {"seed": 1, "success": False, "done_s": 61.0},
        {"seed": 2, "success": True, "done_s": 4.0}]}
    assert from_json({"rows": [{"mode": "one-at-a-time"}, row]}) == (3, [(4.0, 1), (9.0, 2), (61.0, 3)], [61.0])


def test_the_script_draws_both_kinds_and_refuses_an_input_without_a_fleet(tmp_path):
    (tmp_path / "a.log").write_text(LOG)
    (tmp_path / "b.json").write_text(json.dumps({"rows": [{"mode": "fleet", "robots": 1, "per_robot": [
        {"seed": 0, "success": False, "done_s": 60.5}]}]}))
    out = tmp_path / "tail.png"
    p = subprocess.run([sys.executable, str(SCRIPT), "--out", str(out), f"bar={tmp_path / 'a.log'}",
                        f"json={tmp_path / 'b.json'}"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "c.log").write_text("no bar here\n")
    p = subprocess.run([sys.executable, str(SCRIPT), "--out", str(tmp_path / "x.png"), str(tmp_path / "c.log")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "holds no fleet" in p.stderr and not (tmp_path / "x.png").exists()
