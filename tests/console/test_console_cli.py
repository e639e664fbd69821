"""`rtc console` end to end: a real subprocess serving the page, a real browser answering for a person."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

from playwright.sync_api import sync_playwright

from tests.console.test_console import ARGS, CHROMIUM, click_world
from tests.optim.test_planner import WALLED


def test_rtc_console_takes_a_persons_click_as_the_robots_action(tmp_path):
    scene = tmp_path / "walled.json"
    from rtcjax.scene import save

    save(WALLED, scene)
    proc = subprocess.Popen(
        [sys.executable, "-m", "rtcjax.cli", "console", str(scene), "--port", "0", "--time-limit", "12",
         "--json", str(tmp_path / "out.json")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path, env={**os.environ, "COLUMNS": "200"},
    )
    try:
        url = None
        t0 = time.time()
        while url is None and time.time() - t0 < 120:
            line = proc.stdout.readline()
            if line.startswith("console: "):
                url = line.split()[1]
        assert url, "rtc console printed no address"
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = b.new_page()
            page.goto(url)
            page.wait_for_selector("#robots li[data-robot='0'][data-phase='waiting']", timeout=60_000)
            goal = WALLED.objects[0]
            click_world(page, goal.x, goal.y)           # the goal = reach now
            page.wait_for_selector("#robots li[data-robot='0']:not([data-phase='waiting'])", timeout=20_000)
            b.close()
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert "robot 0 (walled.json): failure" in out and "(a person)" in out
    res = json.loads((tmp_path / "out.json").read_text())["0"]
    assert res["operator"] == "person" and res["human_inputs"] >= 1 and res["human_time_s"] > 0
    assert res["planner"] == "or-hitl-adaptive"
