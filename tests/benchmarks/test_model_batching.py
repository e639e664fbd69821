"""benchmarks/model_batching.py: its table on the native engine, and its exit status on bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "model_batching.py"


def _run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)


def test_native_rows_time_the_same_worlds_on_a_shared_and_on_own_models(tmp_path):
    out = tmp_path / "mb.json"
    p = _run("--robots", "3", "--samples", "2", "--knots", "2", "--backends", "native", "--repeats", "1", "--out", str(out))
    assert p.returncode == 0, p.stderr
    rows = json.loads(out.read_text())["rows"]
    assert [r["variant"] for r in rows] == ["shared", "own"]
    assert all(r["worlds"] == 6 and r["call_s"] > 0 and r["unstable"] == 0 for r in rows)
    assert "| native | own | 6 |" in p.stdout


def test_bad_arguments_are_exit_2():
    assert _run("--robots", "0").returncode == 2
    assert _run("--backends", "cuda").returncode == 2
