"""Sweeps run locally: every cell once, a killed driver resumes to the uninterrupted aggregate, the report."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

from rtcjax.sweep.report import aggregate
from rtcjax.sweep.spec import parse
from rtcjax.sweep.store import Store
from tests.sweep.conftest import SPEC, cell_outcomes, results
from tests.test_cli import PNG_MAGIC, cyl, ok, rtc, scene_dict, user_error, write_json


def test_every_cell_runs_once_into_its_folder(tiny_sweep):
    out, stdout = tiny_sweep
    spec = parse(SPEC)
    res = results(out)
    assert set(res) == {c.key for c in spec.cells} and len(res) == 4
    for c in spec.cells:
        r = res[c.key]
        assert r["key"] == c.key and r["config"] == c.config and r["attempts"] == 1
        assert sorted(o["order"] for o in r["orders"]) == [0, 1, 2]
        assert (out / "cells" / c.key / "run" / "summary.json").exists()       # the warehouse run folder
        assert r["summary"]["orders"] == 3
    assert "4/4 cells finished" in stdout and "a pool of 2 processes" in stdout
    assert not list(out.rglob("*.tmp"))


def test_a_killed_driver_resumes_to_the_uninterrupted_aggregate(tiny_sweep, tmp_path):
    (tmp_path / "tiny.toml").write_text(SPEC)
    out = tmp_path / "sw"
    p = subprocess.Popen([sys.executable, "-m", "rtcjax.cli", "sweep", "tiny.toml", "--out", "sw"], cwd=tmp_path,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    # kill it while a later cell runs: one finished, the next one started
    while time.monotonic() < deadline and p.poll() is None:
        if len(results(out)) >= 1 and len(list(out.glob("cells/*/attempts.jsonl"))) >= 2:
            break
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.wait(10)
    before = results(out)
    assert 1 <= len(before) < 4, "the driver was not killed mid-sweep"
    started = {q.parent.name for q in out.glob("cells/*/attempts.jsonl")}
    r = ok(rtc("sweep", "tiny.toml", "--out", "sw", "--resume", cwd=tmp_path, timeout=600))
    assert f"{len(before)} finished before, {4 - len(before)} to run" in r.stdout
    after = results(out)
    for key, res in before.items():       # finished cells are kept, not run again
        assert after[key] == res
    reference = results(tiny_sweep[0])
    assert set(after) == set(reference)
    for key in reference:
        assert cell_outcomes(after[key]) == cell_outcomes(reference[key]), after[key]["label"]
        events = [json.loads(line) for line in (out / "cells" / key / "run" / "events.jsonl").read_text().splitlines()]
        assert sorted(e["order"] for e in events if e["type"] == "outcome") == [0, 1, 2]      # no order twice
    interrupted = started - set(before)
    assert all(after[k]["attempts"] == 2 for k in interrupted)
    # the aggregate: the same rows as the uninterrupted sweep's, each cell in one row once
    mine, ref = aggregate(list(after.values())), aggregate(list(reference.values()))
    pick = lambda rows: [(r["planner"], r["robots"], r["cells"], r["orders"], r["successes"], r["keys"]) for r in rows]
    assert pick(mine) == pick(ref)
    keys = [k for r in mine for k in r["keys"]]
    assert sorted(keys) == sorted(set(keys)) and len(keys) == 4


def test_the_report_has_tables_with_cis_and_plots_naming_the_thesis_figures(tiny_sweep):
    out, _ = tiny_sweep
    r = ok(rtc("sweep", "report", out, cwd=out.parent))
    assert "4/4 cells in 4 rows" in r.stdout
    md = (out / "report.md").read_text()
    assert "Table 4.4" in md and "Fig. 5.5" in md and "simulated" in md and "Hardware:" in md
    res = results(out)
    auto1 = next(x for x in res.values() if x["config"]["planner"] == "autonomous" and x["config"]["robots"] == 1)
    ok_ = sum(o["success"] for o in auto1["orders"])
    assert f"| ch4 | autonomous | 1 | 3 | 1 | 0 | 60 | 1 | {ok_}/3 |" in md
    rows = json.loads((out / "report.json").read_text())["rows"]
    row = next(x for x in rows if x["planner"] == "autonomous" and x["robots"] == 1)
    times = [o["total_time_s"] for o in auto1["orders"]]
    assert abs(row["total_s"]["mean"] - sum(times) / 3) < 1e-9 and row["total_s"]["ci95"] > 0
    for png in ("success_vs_robots.png", "time_vs_robots.png"):
        assert (out / png).read_bytes()[:8] == PNG_MAGIC


def test_a_finished_sweep_resumes_to_nothing_and_refuses_another_spec(tiny_sweep):
    out, _ = tiny_sweep
    root = out.parent
    stamp = {p: p.stat().st_mtime_ns for p in out.glob("cells/*/result.json")}
    r = ok(rtc("sweep", "tiny.toml", "--out", "sw", "--resume", cwd=root))
    assert "4 finished before, 0 to run" in r.stdout
    assert {p: p.stat().st_mtime_ns for p in out.glob("cells/*/result.json")} == stamp
    user_error(rtc("sweep", "tiny.toml", "--out", "sw", cwd=root), "already holds a sweep", "--resume")
    (root / "other.toml").write_text(SPEC.replace("orders = 3", "orders = 4"))
    user_error(rtc("sweep", "other.toml", "--out", "sw", "--resume", cwd=root), "holds another sweep", "4 cells not in it")
    assert {p: p.stat().st_mtime_ns for p in out.glob("cells/*/result.json")} == stamp
    held = Store(out).lock()      # a driver is running this sweep
    try:
        user_error(rtc("sweep", "tiny.toml", "--out", "sw", "--resume", cwd=root), "another rtc sweep is running")
    finally:
        held.close()


def test_a_solve_sweep_over_a_scene_folder(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    write_json(folder / "near.json", scene_dict([cyl("goal", 0.35, 0.0), cyl("o1", 0.45, 0.2)]))
    (tmp_path / "s.toml").write_text('kind = "solve"\nbackend = "native"\n[grid]\nplanners = "autonomous"\n'
                                     'scenes = ["scenes"]\nnoises = [0, 0.02]\ntime_limits = 30\n')
    r = ok(rtc("sweep", "s.toml", "--out", "sw", cwd=tmp_path, timeout=300))
    assert "2/2 cells finished" in r.stdout
    res = results(tmp_path / "sw")
    assert {x["config"]["world_noise"] for x in res.values()} == {0.0, 0.02}
    assert all(x["solve"]["planner"] == "autonomous" and x["config"]["scene"].endswith("near.json") for x in res.values())
    ok(rtc("sweep", "report", "sw", cwd=tmp_path))
    md = (tmp_path / "sw" / "report.md").read_text()
    assert "Table 4.1" in md and "| scene files | autonomous | 0.02 |" in md
    assert (tmp_path / "sw" / "success_vs_noise.png").read_bytes()[:8] == PNG_MAGIC
