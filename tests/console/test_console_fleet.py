"""The console at fleet size: a real 100-robot warehouse (native backend, a tiny horizon) answered from the page.

One warehouse run serves the module: 100 robots on ``ch4`` orders, or-hitl-fixed asking after 0.3 s of
planning, two knots and two samples (cheap on two cores). Nobody answers most requests, so the run ends when
their time limit (40 s) runs out. A person (headless Chromium) answers the head of the queue through the page;
a `Meter` (a websocket client that behaves like a page) measures what the server sends.
"""

from __future__ import annotations

import threading
import time

import pytest
from playwright.sync_api import sync_playwright

from tests.console.test_console import ARGS, CHROMIUM, click_world  # skips the module without Chromium

from rtcjax.console import ConsoleOperator
from rtcjax.console.meter import Meter, format_stats
from rtcjax.console.server import MIN_INTERVAL_S
from rtcjax.fleet.solve import fcfs
from rtcjax.fleet.warehouse import EventLog, WarehouseConfig, order_scene, run_warehouse
from rtcjax.optim.trajopt import OptConfig

R = 100
CFG = WarehouseConfig(robots=R, orders=R, preset="ch4", seed=0, planner="or-hitl-fixed", operator="console",
                      help_after=0.3, time_limit=40.0, backend="native")
CHEAP = {"n_knots": 2, "opt": OptConfig(k=2)}
QUEUE = "() => Array.from(document.querySelectorAll('#queue li'), li => Number(li.dataset.robot))"


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """(console, run folder, meter, result dict, start time): the warehouse runs in a thread."""
    out = tmp_path_factory.mktemp("fleet") / "run"
    op = ConsoleOperator(port=0).start()
    meter = Meter(f"ws://127.0.0.1:{op.port}/ws")
    result: dict = {}
    t0 = time.monotonic()

    def work():
        try:
            result["summary"] = run_warehouse(CFG, out, person=op, planner_settings=CHEAP)
        except BaseException as e:  # noqa: BLE001 - reported by the test
            result["error"] = e
        result["wall_s"] = time.monotonic() - t0

    thread = threading.Thread(target=work, daemon=True, name="warehouse")
    thread.start()
    try:
        yield op, out, meter, result, thread
    finally:
        thread.join(CFG.time_limit + 120)
        meter.stop()
        op.stop()


def open_requests(out) -> list[tuple]:
    """(robot, t_s, gain) of every request the event log shows open: the allocator's input."""
    open_ = {}
    for e in EventLog.read(out / "events.jsonl"):
        if e["type"] == "request":
            open_[e["robot"]] = (e["robot"], e["t_s"], e["gain"])
        elif e["type"] in ("answer", "outcome"):
            open_.pop(e["robot"], None)
    return list(open_.values())


def queue_matches_the_allocator(page, out, timeout: float = 30.0) -> list[int]:
    """Wait until the page's queue is the fleet's allocator (fcfs) applied to the open requests of the log."""
    deadline = time.monotonic() + timeout
    while True:
        expected = fcfs(open_requests(out))
        shown = page.evaluate(QUEUE)
        if shown == expected and expected:
            return shown
        if time.monotonic() > deadline:
            raise AssertionError(f"page queue {shown[:12]}… ≠ allocator order {expected[:12]}…")
        time.sleep(0.2)


def answer_the_head(page) -> tuple[int, int]:
    """Reach now for the robot at the head of the page's queue (the one shown); returns (robot, its iteration)."""
    head = page.evaluate(QUEUE)[0]
    page.wait_for_selector(f"#view[data-robot='{head}'][data-ready='true']")
    page.wait_for_selector(f"#robots li.current[data-robot='{head}'][data-waiting='true']")
    assert page.evaluate("window.rtcCurrentRobot()") == head
    row = next(r for r in page.evaluate("window.rtcState()")["robots"] if r["robot"] == head)
    goal = next(o for o in row["scene"]["objects"] if o["goal"])
    click_world(page, goal["x"], goal["y"])
    page.wait_for_function("s => document.getElementById('message').textContent.includes(s)", arg=f"sent: robot {head}")
    return head, row["iteration"]


def test_a_person_works_the_queue_of_a_100_robot_fleet(fleet):
    op, out, meter, result, thread = fleet
    t_start = time.monotonic()
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            ctx = b.new_context(viewport={"width": 1400, "height": 900})
            ctx.set_default_timeout(60_000)
            page = ctx.new_page()
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(op.url)
            page.wait_for_selector("#conn[data-state=open]")
            page.wait_for_function(f"() => document.querySelectorAll('#robots li').length === {R}")
            assert page.locator("#view").count() == 1 and page.locator("canvas").count() == 1   # one drawing only
            # Every robot's row: its phase (coloured chip), order and, once it planned, iteration and cost.
            page.wait_for_function("() => Array.from(document.querySelectorAll('#robots li .order')).every(s => s.textContent)")
            orders = page.evaluate("() => Array.from(document.querySelectorAll('#robots li .order'), s => Number(s.textContent))")
            assert sorted(orders) == list(range(R))
            page.wait_for_function("() => Array.from(document.querySelectorAll('#robots li[data-phase=waiting]'))"
                                   ".every(li => li.dataset.iteration && li.querySelector('.cost').textContent)")
            # The queue, in the allocator's order, and its head shown for the person.
            first = queue_matches_the_allocator(page, out)
            assert len(first) >= R // 2, first
            assert "first come, first served" in page.inner_text("#queue-rule")
            # The person answers the head through the page; the view moves to the next head; the robot plans again.
            a, it_a = answer_the_head(page)
            page.wait_for_selector(f"#view[data-robot='{first[1]}']")
            page.wait_for_function(f"() => Number(document.querySelector(\"#robots li[data-robot='{a}']\").dataset.iteration) > {it_a}")
            b_, it_b = answer_the_head(page)
            assert b_ == first[1]
            page.wait_for_function(f"() => Number(document.querySelector(\"#robots li[data-robot='{b_}']\").dataset.iteration) > {it_b}")
            # Robots that asked again queue behind the others (first come, first served), on the page as in the log.
            again = queue_matches_the_allocator(page, out)
            for r in (a, b_):
                if r in again:
                    assert again.index(r) > again.index(first[2]), again
            assert not errors, errors
        finally:
            b.close()
    answering_s = time.monotonic() - t_start
    thread.join(CFG.time_limit + 120)
    assert "error" not in result, result.get("error")
    s = result["summary"]
    assert s["orders"] == R and s["operator_kind"] == "person" and s["planner_settings"]["n_knots"] == 2
    answers = [e for e in EventLog.read(out / "events.jsonl") if e["type"] == "answer" and e["action"] is not None]
    assert {e["robot"] for e in answers} >= {a, b_}
    for e in answers:    # reach now, as clicked, after a measured wait
        if e["robot"] in (a, b_):
            assert e["action"]["object"] == order_scene(CFG.preset, CFG.seed, e["order"]).goal and e["human_s"] > 0, e
    # What the server sent one page: the full state once (rows without geometry), then diffs at a bounded rate;
    # the only drawing is the watched robot's.
    ms = meter.messages
    assert ms[0].type == "state" and ms[0].full and ms[0].rows in (0, R)
    states = [m for m in ms if m.type == "state"]
    assert not any(m.geometry for m in states)
    assert sum(m.full for m in states) == 1
    span = states[-1].t - states[0].t
    assert len(states) <= span / MIN_INTERVAL_S + 2, (len(states), span)
    st = meter.stats()
    print(f"\n100-robot fleet: wall {result['wall_s']:.1f} s (answering through the page {answering_s:.1f} s)\n"
          + format_stats(st))
