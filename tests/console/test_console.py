"""The operator console end to end: a real server, the real page in headless Chromium.

One server and one browser serve the whole module; every test asks with its
own robots and leaves no request open. ``ask`` runs on a separate "planner"
event loop in its own thread, as a fleet would call it. Clicks go through
the page's own world→canvas mapping (``window.rtcWorldToCanvas``).
"""

from __future__ import annotations

import asyncio
import json
import concurrent.futures
import math
import os
import threading
import time
import urllib.error
import urllib.request

import pytest
import websockets.sync.client
from playwright.sync_api import sync_playwright
from websockets.exceptions import InvalidStatus

from rtcjax.console import ConsoleOperator
from rtcjax.human import ActionError, HelpRequest, HighLevelAction, validate_action
from rtcjax.scene.random import random_scene

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
MM = 0.003  # how close a clicked point must come back (m)

if not os.path.exists(CHROMIUM) and not os.environ.get("RTCJAX_REQUIRE_BROWSER"):  # .ci/run sets it once chromium is installed
    pytest.skip(f"{CHROMIUM} missing (apt-get install chromium)", allow_module_level=True)

SCENE = random_scene("ch4", 0)
OTHER = random_scene("ch4", 1)


# -- fixtures ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def planner_loop():
    """An asyncio loop in its own thread: where the planner awaits `ask`."""
    loop = asyncio.new_event_loop()
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    yield loop
    loop.call_soon_threadsafe(loop.stop)
    thread.join(5)
    loop.close()


@pytest.fixture(scope="module")
def console():
    with ConsoleOperator(port=0) as op:
        yield op


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


class Asker:
    """Starts `ask` calls on the planner loop; cancels what is still open at the end."""

    def __init__(self, op: ConsoleOperator, loop):
        self.op, self.loop, self.futures = op, loop, []

    def __call__(self, robot: int, scene=SCENE, **kw) -> concurrent.futures.Future:
        fut = asyncio.run_coroutine_threadsafe(self.op.ask(HelpRequest(robot, scene, **kw)), self.loop)
        self.futures.append(fut)
        wait_for(lambda: robot in self.op.state.waiting(), f"robot {robot} waiting")
        return fut

    def close(self) -> None:
        for f in self.futures:
            f.cancel()
        wait_for(lambda: not self.op.state.waiting(), "no robot waiting")


@pytest.fixture
def ask(console, planner_loop):
    a = Asker(console, planner_loop)
    yield a
    a.close()


@pytest.fixture
def open_page(browser, console):
    """``open_page(url=None)`` → a connected page; fails the test on any JavaScript error."""
    contexts, errors = [], []

    def make(url: str | None = None):
        ctx = browser.new_context(viewport={"width": 1280, "height": 720})
        ctx.set_default_timeout(10_000)
        contexts.append(ctx)
        page = ctx.new_page()
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url or console.url)
        page.wait_for_selector("#conn[data-state=open]")
        return page

    yield make
    for ctx in contexts:
        ctx.close()
    assert not errors, f"JavaScript errors: {errors}"


def wait_for(cond, what: str, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def show(page, robot: int, waiting: bool = True) -> None:
    """Wait until the page shows ``robot`` on its canvas (and waiting, if asked)."""
    page.wait_for_selector(f"#robots li[data-robot='{robot}'][data-waiting='{str(waiting).lower()}']")
    page.wait_for_selector(f"#view[data-robot='{robot}']")


def click_world(page, x: float, y: float) -> None:
    pos = page.evaluate("([x, y]) => window.rtcWorldToCanvas(x, y)", [x, y])
    page.locator("#view").click(position=pos)


def pixel(page, x: float, y: float) -> tuple[int, int, int]:
    """The canvas colour drawn at world point (x, y)."""
    return tuple(page.evaluate("""([x, y]) => {
        const c = document.getElementById('view'), p = window.rtcWorldToCanvas(x, y), d = window.devicePixelRatio || 1;
        return Array.from(c.getContext('2d').getImageData(Math.round(p.x * d), Math.round(p.y * d), 1, 1).data.slice(0, 3));
    }""", [x, y]))


def message(page, contains: str) -> str:
    page.wait_for_function("s => document.getElementById('message').textContent.includes(s)", arg=contains)
    return page.inner_text("#message")


def obj(scene, name):
    return scene.objects[scene.names.index(name)]


def wall_point(scene, wall: str, clearance: float = 0.03) -> tuple[float, float]:
    """The centre line of ``wall`` at a spot at least ``clearance`` from every object (m)."""
    w = scene.shelf.walls()[wall]
    for i in range(41):
        f = 0.9 * (i / 20 - 1)  # inside the wall, never on its end
        x, y = (w.x + w.hx * f, w.y) if w.hx > w.hy else (w.x, w.y + w.hy * f)
        if all(math.hypot(x - o.x, y - o.y) > o.radius + clearance for o in scene.objects):
            return x, y
    raise AssertionError(f"no free spot on {wall}")


def free_point(scene, clearance: float = 0.03) -> tuple[float, float]:
    """A shelf point at least ``clearance`` from every object (m)."""
    s = scene.shelf
    for i in range(40):
        for j in range(40):
            x = s.x_min + 0.03 + (s.x_max - s.x_min - 0.06) * i / 39
            y = s.y_min + 0.03 + (s.y_max - s.y_min - 0.06) * j / 39
            if all(math.hypot(x - o.x, y - o.y) > o.radius + clearance for o in scene.objects):
                return x, y
    raise AssertionError("no free point")


# -- tests --------------------------------------------------------------------------


def test_page_shows_the_waiting_robot(console, ask, open_page):
    console.update(1, "executing", OTHER, plan=[(0.18, 0.0), (0.3, 0.1)])
    fut = ask(0, reason="timeout", plan=((0.18, 0.0), (0.30, 0.05), (0.40, 0.10)), message="push of o3 failed")
    page = open_page()
    show(page, 0)
    li = page.locator("#robots li[data-robot='0']")
    assert li.get_attribute("data-phase") == "waiting"
    assert "current" in li.get_attribute("class")
    assert page.locator("#robots li[data-robot='1']").get_attribute("data-phase") == "executing"
    info = page.inner_text("#info")
    assert "robot 0" in info and "timeout" in info and "push of o3 failed" in info
    # The waiting time counts up in whole seconds.
    page.wait_for_function("() => parseFloat(document.querySelector(\"#robots li[data-robot='0'] .wait\")"
                           ".dataset.waitingS) >= 1.0", timeout=5000)
    assert page.locator("#robots li[data-robot='0'] .wait").inner_text().endswith(" s")
    # The live scene was drawn: the goal's fill, an object's fill, empty shelf floor, the gripper palm.
    goal = obj(SCENE, SCENE.goal)
    assert pixel(page, goal.x, goal.y + 0.7 * goal.radius) == (0xff, 0xca, 0x28)  # off the label
    o1 = obj(SCENE, "o1")
    assert pixel(page, o1.x, o1.y + 0.7 * o1.radius) == (0x90, 0xa4, 0xae)
    assert pixel(page, *free_point(SCENE)) == (0xef, 0xe6, 0xd2)
    palm = pixel(page, 0.095, 0.04)
    assert palm[2] > palm[0] + 40, palm  # gripper blue, not background
    state = page.evaluate("window.rtcState()")
    shown = {r["robot"]: r for r in state["robots"]}
    assert [o["name"] for o in shown[0]["scene"]["objects"]] == SCENE.names
    assert shown[0]["scene"]["plan"] == [[0.18, 0.0], [0.30, 0.05], [0.40, 0.10]]
    assert len(shown[0]["scene"]["robot"]["gripper"]) == 3
    assert not fut.done()


def test_object_then_point_gives_the_push(console, ask, open_page):
    fut = ask(0)
    page = open_page()
    show(page, 0)
    o1 = obj(SCENE, "o1")
    click_world(page, o1.x, o1.y)
    assert page.get_attribute("#view", "data-selected") == "o1"
    assert not fut.done()
    click_world(page, 0.31, 0.12)
    answer = fut.result(5)
    assert answer.source == "person" and answer.response_s > 0
    action = answer.action
    assert type(action) is HighLevelAction and action.object == "o1"
    assert abs(action.x - 0.31) < MM and abs(action.y - 0.12) < MM, action
    assert "push o1 to" in message(page, "sent")
    page.wait_for_selector("#robots li[data-robot='0'][data-phase='planning'][data-waiting='false']")


def test_clicking_the_goal_reaches_now(console, ask, open_page):
    fut = ask(0)
    page = open_page()
    show(page, 0)
    goal = obj(SCENE, SCENE.goal)
    click_world(page, goal.x + 0.3 * goal.radius, goal.y)
    action = fut.result(5).action
    assert action == HighLevelAction(SCENE.goal) and action.is_reach(SCENE)


def test_invalid_clicks_show_the_reason_and_keep_waiting(console, ask, open_page):
    fut = ask(0)
    page = open_page()
    show(page, 0)
    s, walls = SCENE.shelf, SCENE.shelf.walls()
    # A wall as the first click: the server's validate_action message, word for word.
    with pytest.raises(ActionError) as wall_error:
        validate_action(SCENE, HighLevelAction("wall_left", 0.3, 0.3))
    click_world(page, *wall_point(SCENE, "wall_left"))
    assert message(page, "static obstacle") == str(wall_error.value)
    # Empty floor as the first click.
    click_world(page, *free_point(SCENE))
    assert "nothing at" in message(page, "nothing at")
    # An object, then a target in front of the shelf.
    o2 = obj(SCENE, "o2")
    click_world(page, o2.x, o2.y)
    click_world(page, s.x_min - 0.06, 0.25)
    assert "outside the shelf interior" in message(page, "outside the shelf")
    # An object, then a target inside the back wall.
    click_world(page, o2.x, o2.y)
    click_world(page, *wall_point(SCENE, "wall_back"))
    assert "inside wall_back" in message(page, "inside wall_back")
    time.sleep(0.2)
    assert not fut.done()
    assert page.get_attribute("#robots li[data-robot='0']", "data-waiting") == "true"
    assert console.state.waiting() == [0]
    # A refused target ends the selection (the next click picks an object again); a valid push still goes through.
    assert page.get_attribute("#view", "data-selected") == ""
    click_world(page, o2.x, o2.y)
    assert page.get_attribute("#view", "data-selected") == "o2"
    click_world(page, 0.33, -0.05)
    action = fut.result(5).action
    assert action.object == "o2" and abs(action.x - 0.33) < MM and abs(action.y + 0.05) < MM


def test_every_tab_sees_the_same_state(console, ask, open_page):
    fut0 = ask(0)
    fut3 = ask(3, scene=OTHER)
    a, b = open_page(), open_page()
    for page in (a, b):
        show(page, 0)
        page.wait_for_selector("#robots li[data-robot='3'][data-waiting='true']")
    robots = "() => Array.from(document.querySelectorAll('#robots li'), li => [li.dataset.robot, li.dataset.phase])"
    assert a.evaluate(robots) == b.evaluate(robots)
    assert a.evaluate("window.rtcCurrentRobot()") == b.evaluate("window.rtcCurrentRobot()") == 0
    # Tab b picks robot 3 from the list and answers it; robot 0 still waits, in both tabs.
    b.click("#robots li[data-robot='3']")
    b.wait_for_selector("#view[data-robot='3']")
    goal = obj(OTHER, OTHER.goal)
    click_world(b, goal.x, goal.y)
    assert fut3.result(5).action == HighLevelAction(OTHER.goal)
    for page in (a, b):
        page.wait_for_selector("#robots li[data-robot='3'][data-waiting='false']")
    show(a, 0)
    assert b.get_attribute("#view", "data-robot") == "3"  # the view stays where the person put it
    b.click("#robots li[data-robot='0']")
    show(b, 0)
    assert not fut0.done()
    # Tab a answers robot 0; tab b sees it stop waiting.
    o1 = obj(SCENE, "o1")
    click_world(a, o1.x, o1.y)
    click_world(a, 0.3, 0.0)
    assert fut0.result(5).action.object == "o1"
    b.wait_for_selector("#robots li[data-robot='0'][data-phase='planning'][data-waiting='false']")
    assert a.evaluate(robots) == b.evaluate(robots)


def test_a_cancelled_ask_leaves_the_page(console, planner_loop, open_page):
    async def give_up():
        with pytest.raises(TimeoutError):
            await asyncio.wait_for(console.ask(HelpRequest(5, OTHER)), 0.5)

    fut = asyncio.run_coroutine_threadsafe(give_up(), planner_loop)
    page = open_page()
    fut.result(5)
    page.wait_for_selector("#robots li[data-robot='5'][data-waiting='false']")
    assert console.state.waiting() == []


def test_report_appears_on_the_page(console, open_page):
    page = open_page()
    console.report(2, HighLevelAction("o3", 0.4, 0.1), "failed: o3 did not move")
    first = page.locator("#reports li").first
    first.wait_for()
    assert first.inner_text() == "robot 2: push o3 to (0.400, 0.100): failed: o3 did not move"
    assert first.get_attribute("data-robot") == "2"


def test_update_checks_its_phase(console):
    with pytest.raises(ValueError, match="phase"):
        console.update(0, "sleeping", SCENE)


def test_non_loopback_needs_a_token():
    for host in ("0.0.0.0", "192.168.1.5", "example.org", "::"):
        with pytest.raises(ValueError, match="token"):
            ConsoleOperator(host=host, port=0)
    assert ConsoleOperator(host="0.0.0.0", port=0, token="t").url.endswith("/?token=t")


def _status(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return r.status
    except urllib.error.HTTPError as e:
        return e.code


def test_token_is_enforced(browser, planner_loop):
    with ConsoleOperator(host="0.0.0.0", port=0, token="s3cret/+") as op:
        base = f"http://127.0.0.1:{op.port}"
        assert op.url == f"{base}/?token=s3cret%2F%2B"
        assert _status(base + "/") == 403
        assert _status(base + "/?token=wrong") == 403
        assert _status(op.url) == 200
        for q in ("", "?token=wrong"):
            with pytest.raises(InvalidStatus) as e:
                websockets.sync.client.connect(f"ws://127.0.0.1:{op.port}/ws{q}", open_timeout=5)
            assert e.value.response.status_code == 403
        fut = asyncio.run_coroutine_threadsafe(op.ask(HelpRequest(7, SCENE)), planner_loop)
        wait_for(lambda: op.state.waiting() == [7], "robot 7 waiting")
        ctx = browser.new_context()
        try:
            page = ctx.new_page()
            assert page.goto(base + "/").status == 403
            page.goto(op.url)
            show(page, 7)
        finally:
            ctx.close()
    # Stopping the console fails the open request instead of leaving it hanging.
    with pytest.raises(RuntimeError, match="stopped"):
        fut.result(5)


# -- hardening: origins, message limits, ids ------------------------------------------


def _ws(op: ConsoleOperator, origin: str | None = None, **kw):
    headers = {"Origin": origin} if origin is not None else None
    return websockets.sync.client.connect(f"ws://127.0.0.1:{op.port}/ws", origin=None, additional_headers=headers,
                                          open_timeout=5, proxy=None, **kw)


def _refused(op: ConsoleOperator, origin: str) -> int:
    with pytest.raises(InvalidStatus) as e:
        _ws(op, origin)
    return e.value.response.status_code


def test_websocket_origin_must_be_the_consoles_own(console):
    port = console.port
    for own in (f"http://127.0.0.1:{port}", f"http://localhost:{port}", f"http://[::1]:{port}",
                f"http://LOCALHOST:{port}/"):
        with _ws(console, own) as c:
            assert json.loads(c.recv(5))["type"] == "state", own
    for other in (f"http://127.0.0.1:{port + 1}", f"http://127.0.0.1", f"https://127.0.0.1:{port}",
                  f"http://evil.example:{port}", "null", "file://", f"http://127.0.0.1:{port}.evil.example",
                  f"http://user@127.0.0.1:{port}", "not a url"):
        assert _refused(console, other) == 403, other
    # No Origin at all: not a browser (browsers always send one), so nothing a web page can abuse.
    with _ws(console) as c:
        assert json.loads(c.recv(5))["type"] == "state"


def test_origin_off_loopback_is_the_host_the_browser_used():
    from rtcjax.console.server import origin_allowed

    assert origin_allowed("http://robots.lab:8000", "robots.lab:8000", "0.0.0.0", 8000)
    assert origin_allowed("http://192.168.1.5:8000", "192.168.1.5:8000", "192.168.1.5", 8000)
    assert not origin_allowed("http://evil.example:8000", "robots.lab:8000", "0.0.0.0", 8000)
    assert not origin_allowed("http://robots.lab:8001", "robots.lab:8001", "0.0.0.0", 8000)
    # On loopback the Host header is not trusted (DNS rebinding: evil.example resolving to 127.0.0.1).
    assert not origin_allowed("http://evil.example:8000", "evil.example:8000", "127.0.0.1", 8000)


ATTACK_PAGE = """<!doctype html><title>loading</title><script>
const ws = new WebSocket("ws://127.0.0.1:%(port)d/ws");
ws.onopen = () => { document.title = "open";
  ws.send(JSON.stringify({type: "action", robot: 0, request: %(request)d, object: "%(goal)s", x: 0, y: 0})); };
ws.onclose = (e) => { if (document.title !== "open") document.title = "refused " + e.code; };
</script>"""


def test_a_page_from_another_origin_cannot_open_the_websocket(console, ask, open_page):
    import http.server

    fut = ask(0)
    req = next(r for r in console.state.snapshot()["robots"] if r["robot"] == 0)["request"]
    body = (ATTACK_PAGE % {"port": console.port, "request": req, "goal": SCENE.goal}).encode()

    class Page(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *a):
            pass

    other = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Page)
    thread = threading.Thread(target=other.serve_forever, daemon=True)
    thread.start()
    try:
        page = open_page()  # the console's own page still works
        show(page, 0)
        evil = page.context.new_page()
        evil.goto(f"http://127.0.0.1:{other.server_address[1]}/")
        evil.wait_for_function("() => document.title.startsWith('refused') || document.title === 'open'")
        assert evil.title().startswith("refused"), evil.title()
        evil.close()
    finally:
        other.shutdown()
        other.server_close()
        thread.join(5)
    time.sleep(0.2)
    assert not fut.done() and console.state.waiting() == [0]
    # The console's own page can still answer.
    goal = obj(SCENE, SCENE.goal)
    click_world(page, goal.x, goal.y)
    assert fut.result(5).action == HighLevelAction(SCENE.goal)


def test_bad_messages_get_an_error_and_the_connection_stays(console, ask):
    from rtcjax.console.server import MAX_MESSAGE

    fut = ask(0)
    req = next(r for r in console.state.snapshot()["robots"] if r["robot"] == 0)["request"]
    with _ws(console, f"http://127.0.0.1:{console.port}") as c:
        assert json.loads(c.recv(5))["type"] == "state"

        def reply(data) -> dict:
            c.send(data)
            for _ in range(50):  # skip state broadcasts
                m = json.loads(c.recv(5))
                if m["type"] != "state":
                    return m
            raise AssertionError("no reply")

        cases = [
            (b"\x00\x01binary", "binary frames are not accepted"),
            ("[" * 100000, "message too large"),
            ("[" * 1000, "nested too deeply"),
            ('{"a": ' * 20 + "1" + "}" * 20, "nested too deeply"),
            ("x" * (MAX_MESSAGE + 1), "message too large"),
            ("{not json", "not JSON"),
            ("[1, 2]", "expected an action"),
            ('{"type": "action", "s": "[[[[[[[[[[[[[[[[[[[[[["}', "robot: expected an integer id"),
        ]
        for data, expect in cases:
            m = reply(data)
            assert m["type"] == "error" and expect in m["message"], (data[:20], m)
            assert "\n" not in m["message"]
        # Still usable: a valid action goes through on the same connection.
        m = reply(json.dumps({"type": "action", "robot": 0, "request": req, "object": SCENE.goal, "x": 0, "y": 0}))
        assert m["type"] == "accepted", m
    assert fut.result(5).action == HighLevelAction(SCENE.goal)


def test_unknown_or_mistyped_robot_ids_say_so(console, ask):
    fut = ask(0)
    req = next(r for r in console.state.snapshot()["robots"] if r["robot"] == 0)["request"]
    console.update(4, "executing", OTHER)
    with pytest.raises(ActionError, match=r"^robot 99 does not exist"):
        console.state.submit(99, req, SCENE.goal, 0, 0)
    for bad in ("0", 0.0, True, None, [0]):
        with pytest.raises(ActionError, match=r"^robot: expected an integer id, got "):
            console.state.submit(bad, req, SCENE.goal, 0, 0)
    with pytest.raises(ActionError, match=r"^request: expected an integer id, got '1'"):
        console.state.submit(0, "1", SCENE.goal, 0, 0)
    with pytest.raises(ActionError, match=r"^robot 4 is not waiting for help"):
        console.state.submit(4, req, OTHER.goal, 0, 0)
    with pytest.raises(ActionError, match="not waiting for this request any more"):
        console.state.submit(0, req + 1000, SCENE.goal, 0, 0)
    assert not fut.done()


def test_no_op_and_overlapping_pushes_are_refused(console, ask, open_page):
    fut = ask(0)
    page = open_page()
    show(page, 0)
    o1, o2 = obj(SCENE, "o1"), obj(SCENE, "o2")
    # o1 onto its own position: refused, and the selection ends, so a second click selects instead of re-sending.
    click_world(page, o1.x, o1.y)
    assert page.get_attribute("#view", "data-selected") == "o1"
    click_world(page, o1.x + 0.3 * o1.radius, o1.y)
    text = message(page, "moves it only")
    assert text.startswith("pushing o1 to (") and "less than its own size" in text
    page.wait_for_function("() => document.getElementById('view').dataset.selected === ''")
    click_world(page, o1.x, o1.y)
    assert page.get_attribute("#view", "data-selected") == "o1"
    # o1 onto o2's centre: refused.
    click_world(page, o2.x, o2.y)
    assert message(page, "would land on").startswith("o1 at (") and "would land on o2" in page.inner_text("#message")
    time.sleep(0.2)
    assert not fut.done() and console.state.waiting() == [0]
    req = next(r for r in console.state.snapshot()["robots"] if r["robot"] == 0)["request"]
    with pytest.raises(ActionError, match="moves it only 0.000 m"):
        console.state.submit(0, req, "o1", o1.x, o1.y)
    with pytest.raises(ActionError, match=f"would land on {SCENE.goal}"):
        goal = obj(SCENE, SCENE.goal)
        console.state.submit(0, req, "o1", goal.x + 0.5 * o1.radius, goal.y)
    assert not fut.done()
    assert page.get_attribute("#view", "data-selected") == ""
    click_world(page, o1.x, o1.y)
    click_world(page, 0.33, -0.05)
    assert fut.result(5).action.object == "o1"


def test_answering_a_robot_does_not_switch_the_view(console, ask, open_page):
    fut0 = ask(0)
    fut1 = ask(1, scene=OTHER)
    page = open_page()
    show(page, 0)  # the longest-waiting robot is shown first
    page.uncheck("#follow")  # not following the queue: the view moves only when the person moves it
    assert page.inner_text("#next") == "Next waiting: robot 1 (N)"
    goal = obj(SCENE, SCENE.goal)
    click_world(page, goal.x, goal.y)
    assert fut0.result(5).action == HighLevelAction(SCENE.goal)
    page.wait_for_selector("#robots li[data-robot='0'][data-waiting='false']")
    time.sleep(0.3)
    assert page.get_attribute("#view", "data-robot") == "0"
    assert "robot 1 is waiting: press N" in page.inner_text("#hint")
    # A second click lands in robot 0's view, which is not waiting: nothing is sent for robot 1.
    click_world(page, goal.x, goal.y)
    assert "robot 0 is not waiting" in message(page, "not waiting")
    time.sleep(0.2)
    assert not fut1.done() and console.state.waiting() == [1]
    # Switching is explicit: the N key (or the button, or the list).
    page.keyboard.press("n")
    show(page, 1)
    assert page.is_disabled("#next")
    page.click("#robots li[data-robot='0']")
    page.wait_for_selector("#view[data-robot='0']")
    page.click("#next")
    show(page, 1)
    g1 = obj(OTHER, OTHER.goal)
    click_world(page, g1.x, g1.y)
    assert fut1.result(5).action == HighLevelAction(OTHER.goal)


def test_labels_orientation_and_legend(console, ask, open_page):
    console.label(6, "shelf_a.json")
    console.update(6, "backing-off", OTHER)
    console.label(0, "walled.json")
    try:
        fut = ask(0)
        page = open_page()
        show(page, 0)
        li = page.locator("#robots li[data-robot='0']")
        assert li.locator(".label").inner_text() == "walled.json"
        assert page.inner_text("#info").startswith("robot 0 (walled.json) · waiting")
        back = page.locator("#robots li[data-robot='6']")
        assert back.get_attribute("data-phase") == "backing-off" and back.locator(".phase").inner_text() == "backing off"
        legend = page.inner_text("#legend")
        for item in ("goal object", "movable object", "wall", "gripper", "end effector",
                     "current plan (end-effector path)", "open front of the shelf", "x → forward"):
            assert item in legend, item
        # As in the PNGs (render.py): x (forward) to the right, y upwards.
        to = lambda x, y: page.evaluate("([x, y]) => window.rtcWorldToCanvas(x, y)", [x, y])  # noqa: E731
        a, b, c = to(0.3, 0.0), to(0.5, 0.0), to(0.3, 0.1)
        assert b["x"] > a["x"] and b["y"] == a["y"]
        assert c["y"] < a["y"] and c["x"] == a["x"]
        back_wall = SCENE.shelf.walls()["wall_back"]
        assert pixel(page, back_wall.x, 0.0) == (0x8d, 0x8d, 0x8d)
        assert to(back_wall.x, 0.0)["x"] > 0.8 * page.evaluate("document.getElementById('view').clientWidth")
        page.click("#robots li[data-robot='6']")
        page.wait_for_selector("#view[data-robot='6']")
        assert page.inner_text("#info") == "robot 6 (shelf_a.json) · backing off"
        assert "Backing off" in page.inner_text("#hint")
        assert not fut.done()
    finally:
        console.label(0, None)
    assert next(r for r in console.state.snapshot()["robots"] if r["robot"] == 0)["label"] is None
    with pytest.raises(ValueError, match="label"):
        console.label(0, "")
    with pytest.raises(ValueError, match="label"):
        console.label(0, 3)


def test_the_page_serves_the_queue_in_the_allocators_order_and_follows_it(browser, planner_loop):
    from rtcjax.fleet.solve import highest_gain

    with ConsoleOperator(port=0, allocator=highest_gain) as op:
        futs = {}
        for robot, gain, scene in ((0, 0.5, SCENE), (1, 4.0, OTHER), (2, 2.0, SCENE)):   # PGF bids
            futs[robot] = asyncio.run_coroutine_threadsafe(
                op.ask(HelpRequest(robot, scene, t_s=float(robot), gain=gain)), planner_loop)
            wait_for(lambda: robot in op.state.waiting(), f"robot {robot} waiting")
        ctx = browser.new_context(viewport={"width": 1280, "height": 720})
        try:
            page = ctx.new_page()
            page.goto(op.url)
            queue = "() => Array.from(document.querySelectorAll('#queue li'), li => Number(li.dataset.robot))"
            page.wait_for_function(f"() => ({queue})().length === 3")
            assert page.evaluate(queue) == [1, 2, 0]                            # the highest gain first
            assert "highest predicted gain first" in page.inner_text("#queue-rule")
            assert "gain 4" in page.inner_text("#queue li.head")
            show(page, 1)                                                        # its head is shown
            assert "#1 in the queue" in page.inner_text("#info")
            # Answering the head moves the view to the next head; a click at once is held back, then goes through.
            g1 = obj(OTHER, OTHER.goal)
            click_world(page, g1.x, g1.y)
            assert futs[1].result(5).action == HighLevelAction(OTHER.goal)
            page.wait_for_selector("#view[data-robot='2']")
            assert "next: robot 2" in message(page, "sent")
            goal = obj(SCENE, SCENE.goal)
            held = page.evaluate("""([x, y]) => {   // how long clicks are held back, and a click, in one task
                const c = document.getElementById('view'), p = window.rtcWorldToCanvas(x, y), b = c.getBoundingClientRect();
                const left = window.rtcGuardLeftMs();
                c.dispatchEvent(new MouseEvent('click', {clientX: b.left + p.x, clientY: b.top + p.y, bubbles: true}));
                return left; }""", [goal.x, goal.y])
            if held > 0:   # the page switched < 0.7 s ago: the click is held back (nearly always, unless very slow)
                assert "just came up" in message(page, "just came up")
                time.sleep(0.2)
                assert not futs[2].done()
                page.wait_for_selector("#view[data-robot='2'][data-ready='true']")
                click_world(page, goal.x, goal.y)
            assert futs[2].result(5).action == HighLevelAction(SCENE.goal)
            page.wait_for_selector("#view[data-robot='0']")
            assert page.evaluate(queue) == [0]
            # A robot picked in the robot list stays shown after its answer.
            page.click("#robots li[data-robot='0']")
            page.wait_for_selector("#view[data-robot='0'][data-ready='true']")
            click_world(page, goal.x, goal.y)
            assert futs[0].result(5).action == HighLevelAction(SCENE.goal)
            page.wait_for_selector("#no-queue:not([hidden])")
            assert page.get_attribute("#view", "data-robot") == "0"
        finally:
            ctx.close()
