"""GRTC-HITL answered by a person at the console: `rtc solve --planner grtc-hitl --operator console` in a real
subprocess, the page in headless Chromium, one click on the goal ("reach it now"), the result file on disk."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from tests.console.test_console import ARGS, CHROMIUM, click_world  # skips the module without Chromium
from tests.search.test_search import OPEN

ROOT = Path(__file__).resolve().parents[2]


def test_a_person_guides_grtc_hitl_through_the_page_and_the_result_says_person(tmp_path):
    scene = tmp_path / "open.json"
    scene.write_text(OPEN.to_json())
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "rtcjax.cli", "solve", str(scene), "--planner", "grtc-hitl",
                             "--operator", "console", "--port", "0", "--time-limit", "120", "--seed", "0",
                             "--json", str(tmp_path / "r.json")], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        url, lines = None, []
        for line in proc.stdout:
            lines.append(line)
            if "operator: a person at the console, " in line:
                url = line.rsplit(" ", 1)[1].strip()
                break
        assert url, "".join(lines)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 720})
            page.set_default_timeout(120_000)     # the first request comes after the searches compile
            page.goto(url)
            page.wait_for_selector("#robots li[data-robot='0'][data-waiting='true']")
            page.wait_for_selector("#view[data-robot='0']")
            assert page.inner_text("#robots li[data-robot='0']").find("open") >= 0     # labelled with the scene's name
            goal = next(o for o in OPEN.objects if o.name == OPEN.goal)
            t_click = time.monotonic()
            click_world(page, goal.x, goal.y)                                           # the goal: reach it now
            page.wait_for_selector("#robots li[data-robot='0'][data-waiting='false']")
            browser.close()
        out, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, "".join(lines) + out
    d = json.loads((tmp_path / "r.json").read_text())
    assert d["success"] is True and d["planner"] == "grtc-hitl" and d["operator"] == "person"
    assert d["human_inputs"] == 1 and d["failed_inputs"] == 0 and d["successful_actions"] == 0   # no push: a reach
    assert 0 < d["guidance_time_s"] < time.monotonic() - t_click + 120 and d["human_time_s"] == d["guidance_time_s"]
