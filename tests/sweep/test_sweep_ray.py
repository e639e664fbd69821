"""Sweeps on Ray (a local instance of 2 CPUs): a worker killed mid-cell is retried by Ray, its cell counted once."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from rtcjax.sweep.spec import parse
from tests.sweep.conftest import SPEC, cell_outcomes, results
from tests.test_cli import rtc, user_error

try:
    import ray  # noqa: F401
except ImportError:
    if os.environ.get("RTCJAX_REQUIRE_RAY") == "1":
        raise
    pytest.skip("Ray is not installed (pip install '.[cluster]')", allow_module_level=True)

ONE_ROBOT = SPEC.replace("robots = [1, 2]", "robots = 1")


def test_a_killed_ray_worker_is_retried_and_its_cell_counted_once(tiny_sweep, tmp_path):
    (tmp_path / "s.toml").write_text(ONE_ROBOT)
    cells = parse(ONE_ROBOT).cells
    victim = next(c for c in cells if c.config["planner"] == "autonomous")
    folder = tmp_path / "sw" / "cells" / victim.key
    p = subprocess.Popen([sys.executable, "-m", "rtcjax.cli", "sweep", "s.toml", "--out", "sw", "--ray", "local", "--workers", "2"],
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         env={**os.environ, "RAY_USAGE_STATS_ENABLED": "0"})
    killed = None
    try:
        deadline = time.monotonic() + 300
        # kill the worker running the cell once it has fulfilled an order (two are still to come)
        while time.monotonic() < deadline and p.poll() is None and not (folder / "result.json").exists():
            log = folder / "run" / "events.jsonl"
            if log.exists() and '"type": "outcome"' in log.read_text():
                killed = json.loads((folder / "attempts.jsonl").read_text().splitlines()[0])["pid"]
                os.kill(killed, signal.SIGKILL)
                break
            time.sleep(0.01)
        out, _ = p.communicate(timeout=600)
    finally:
        if p.poll() is None:
            p.kill()
    assert killed is not None, f"the cell finished before its worker could be killed:\n{out}"
    assert p.returncode == 0, out
    assert "Ray at local (2 CPUs" in out and "2/2 cells finished" in out
    attempts = [json.loads(line) for line in (folder / "attempts.jsonl").read_text().splitlines()]
    assert [a["attempt"] for a in attempts] == [1, 2] and attempts[0]["pid"] == killed != attempts[1]["pid"]
    res = results(tmp_path / "sw")
    assert set(res) == {c.key for c in cells} and res[victim.key]["attempts"] == 2
    # the retry continued the warehouse: no order run twice, the same outcomes as the uninterrupted local sweep
    events = [json.loads(line) for line in (folder / "run" / "events.jsonl").read_text().splitlines()]
    assert sorted(e["order"] for e in events if e["type"] == "outcome") == [0, 1, 2]
    assert res[victim.key]["summary"]["resumed"] is True
    reference = results(tiny_sweep[0])
    for c in cells:
        assert cell_outcomes(res[c.key]) == cell_outcomes(reference[c.key]), c.label


def test_no_ray_cluster_at_the_address_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "s.toml").write_text(ONE_ROBOT)
    sweep = ("sweep", "s.toml", "--out", "sw", "--ray")
    user_error(rtc(*sweep, "nowhere", cwd=tmp_path), "--ray nowhere", "HOST:PORT")
    user_error(rtc(*sweep, "127.0.0.1:1", cwd=tmp_path), "--ray 127.0.0.1:1: no Ray cluster answers there")
    user_error(rtc(*sweep, "auto", cwd=tmp_path, env={"RAY_ADDRESS": "127.0.0.1:1"}),
               "--ray auto (the cluster recorded at ", ":1): no Ray cluster answers there")
    assert not (tmp_path / "sw").exists()
