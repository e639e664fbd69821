"""benchmarks/gil_waits.py: its table on the raw engine, and its exit status on bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "gil_waits.py"


def test_the_table_has_a_row_per_engine_with_both_timings(tmp_path):
    out = tmp_path / "g.json"
    p = subprocess.run([sys.executable, str(SCRIPT), "--engines", "native,worlds", "--repeats", "1", "--knots", "1",
                        "--switch-ms", "5,0.5", "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "| native | 5 | 50 |" in p.stdout and "| native | 0.5 | 50 |" in p.stdout
    rows = json.loads(out.read_text())["rows"]
    assert [(r["engine"], r["switch_ms"]) for r in rows] == [("native", 5.0), ("native", 0.5), ("worlds", 5.0),
                                                             ("worlds", 0.5)]
    for row in rows:
        assert row["alone_s"] > 0 and row["beside_s"] > 0
        assert abs(row["ratio"] - row["beside_s"] / row["alone_s"]) < 1e-9
    # the executing worlds' knot: a third timing, the busy thread let run inside the engine's call only
    assert all(r["engine_only_s"] > 0 for r in rows if r["engine"] == "worlds")
    assert all("engine_only_s" not in r for r in rows if r["engine"] == "native")


def test_bad_arguments_exit_2():
    for args in (["--engines", "cuda"], ["--repeats", "0"], ["--engines", ""], ["--switch-ms", "0"],
                 ["--switch-ms", "fast"]):
        p = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=120)
        assert p.returncode == 2 and "gil_waits" in p.stderr
