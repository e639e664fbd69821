"""benchmarks/parity_table.py: issue 10 §3's table from `rtc solve --out` folders (real files on disk)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "parity_table.py"


def _write(d: Path, results: dict) -> None:
    d.mkdir(parents=True)
    for stem, (ok, failure, its) in results.items():
        (d / f"{stem}.json").write_text(json.dumps({"success": ok, "failure": failure, "iterations": its}))
    (d / "summary.json").write_text("{}")


def test_counts_successes_execution_failures_and_matching_iterations(tmp_path):
    _write(tmp_path / "ch5_20_native", {"s0": (True, None, 3), "s1": (True, None, 7), "s2": (False, "timeout", 150)})
    _write(tmp_path / "ch5_20_mjx-warp", {"s0": (True, None, 3), "s1": (True, None, 9), "s2": (False, "execution", 40)})
    out = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path)], capture_output=True, text=True, check=True).stdout
    rows = {line.split("|")[2].strip(): [c.strip() for c in line.split("|")[1:-1]] for line in out.splitlines()[2:]}
    assert rows["native"][0] == rows["mjx-warp"][0] == "ch5, 20 objects"
    assert rows["native"][2] == "2/3" and rows["mjx-warp"][2] == "2/3"
    assert rows["mjx-warp"][3] == "1" and rows["native"][3] == "0"         # the plan that failed in the world
    assert rows["native"][4].startswith("1") and rows["mjx-warp"][4].startswith("0")
    assert rows["native"][6] == rows["mjx-warp"][6] == "1"                 # s0: both solved in 3 iterations


def test_a_folder_without_results_is_exit_2(tmp_path):
    p = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 2 and "usage" in p.stderr
