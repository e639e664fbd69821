"""A sweep killed half-way keeps its finished runs and resumes without repeating them."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "experiments" / "ch4_autonomous.py"


def run_sweep(out: Path, scenes: int, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(SCRIPT), "--scenes", str(scenes), "--noises", "0", "--time-limit", "20", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw,
    )


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_killed_sweep_resumes_without_losing_or_repeating_runs(tmp_path):
    csv_path = tmp_path / "ch4_autonomous.csv"
    p = run_sweep(tmp_path, 4)
    deadline = time.time() + 240
    while time.time() < deadline and (not csv_path.exists() or len(rows(csv_path)) < 2):
        time.sleep(0.2)
    p.send_signal(signal.SIGKILL)
    p.wait()
    kept = rows(csv_path)
    assert 2 <= len(kept) < 8, "the sweep should have been killed half-way"
    # a kill while writing can leave a torn last line: simulate one
    with open(csv_path, "a") as f:
        f.write("autonomous,0.0,3,Tr")
    p = run_sweep(tmp_path, 4)
    out, _ = p.communicate(timeout=600)
    assert p.returncode == 0, out
    final = rows(csv_path)
    keys = [(r["planner"], float(r["noise"]), int(r["seed"])) for r in final]
    assert len(keys) == len(set(keys)) == 8
    assert all(r["success"] in ("True", "False") for r in final)
    for r in kept:                                  # finished runs were not redone
        assert r in final
    assert (tmp_path / "ch4_autonomous.md").read_text().count("| autonomous |") == 1
