"""`rtc console` end to end: a real subprocess serving the page, a real browser answering for a person."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
import time
import urllib.request

import websockets.sync.client
from playwright.sync_api import sync_playwright

from tests.console.test_console import ARGS, CHROMIUM, click_world
from tests.optim.test_planner import WALLED


def _start(tmp_path, *args):
    """``rtc console`` on the walled scene in a subprocess, and a queue of its output lines."""
    scene = tmp_path / "walled.json"
    from rtcjax.scene import save

    save(WALLED, scene)
    proc = subprocess.Popen(
        [sys.executable, "-m", "rtcjax.cli", "console", str(scene), "--port", "0", *args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path, env={**os.environ, "COLUMNS": "200"},
    )
    lines: queue.Queue = queue.Queue()

    def pump():
        for line in proc.stdout:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    return proc, lines


def _wait_line(lines: queue.Queue, prefix: str, seen: list, timeout: float = 120) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=max(deadline - time.monotonic(), 0.01))
        except queue.Empty:
            break
        if line is None:
            break
        seen.append(line)
        if line.startswith(prefix):
            return line
    raise AssertionError(f"no line starting {prefix!r}; output so far:\n{''.join(seen)}")


def test_rtc_console_keeps_serving_the_final_state_until_stopped(tmp_path):
    proc, lines = _start(tmp_path, "--time-limit", "2", "--json", str(tmp_path / "out.json"))
    seen: list = []
    try:
        url = _wait_line(lines, "console: ", seen).split()[1]
        _wait_line(lines, "all robots done; the console still shows the final state", seen)
        time.sleep(1.0)
        assert proc.poll() is None, "".join(seen)
        with urllib.request.urlopen(url, timeout=5) as r:
            assert r.status == 200
        port = url.split(":")[2].split("/")[0]
        with websockets.sync.client.connect(f"ws://127.0.0.1:{port}/ws", open_timeout=5, proxy=None) as c:
            state = json.loads(c.recv(5))
        assert [(r["robot"], r["phase"]) for r in state["robots"]] in ([(0, "done")], [(0, "failed")]), state
        assert json.loads((tmp_path / "out.json").read_text())["0"]["planner"] == "or-hitl-adaptive"
        proc.terminate()
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == 0, "".join(seen)


def test_rtc_console_takes_a_persons_click_as_the_robots_action(tmp_path):
    scene = tmp_path / "walled.json"
    from rtcjax.scene import save

    save(WALLED, scene)
    proc = subprocess.Popen(
        [sys.executable, "-m", "rtcjax.cli", "console", str(scene), "--port", "0", "--time-limit", "12",
         "--json", str(tmp_path / "out.json"), "--exit-when-done"],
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
            assert page.inner_text("#robots li[data-robot='0'] .label") == "walled.json"  # the scene file names it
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
