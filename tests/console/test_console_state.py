"""`ConsoleState` at fleet size, without a browser: diffs by version, one drawing per page, the allocator's queue."""

from __future__ import annotations

import json

from rtcjax.console.server import _Client, _scene_message, _state_message, handle
from rtcjax.console.state import ConsoleState
from rtcjax.fleet.solve import fcfs, highest_gain
from rtcjax.human import HelpRequest
from rtcjax.scene.random import random_scene

SCENE = random_scene("ch4", 0)


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_a_diff_holds_only_the_rows_that_changed_and_no_geometry():
    st = ConsoleState()
    for r in range(100):
        st.update(r, "planning", SCENE, order=r)
    full = st.snapshot()
    assert full["full"] and len(full["robots"]) == 100 and full["count"] == 100
    assert not any("scene" in row for row in full["robots"])
    v = full["version"]
    assert st.snapshot(v)["robots"] == [] and "reports" not in st.snapshot(v)
    st.progress(7, iteration=3, cost=12.345, order_s=1.5)
    st.progress(42, iteration=1, cost=9.0, order_s=0.5, order=99)
    diff = st.snapshot(v)
    assert not diff["full"] and [r["robot"] for r in diff["robots"]] == [7, 42]
    row7 = diff["robots"][0]
    assert (row7["iteration"], row7["cost"], row7["order_s"], row7["order"]) == (3, 12.3, 1.5, 7)
    assert diff["robots"][1]["order"] == 99
    st.progress(1000, 1, 1.0, 1.0)          # a robot never shown: ignored
    assert st.snapshot(diff["version"])["robots"] == []
    # A new order clears what the row showed of the last one.
    st.update(7, "planning", SCENE, order=100)
    row = st.snapshot(diff["version"])["robots"][0]
    assert (row["order"], row["iteration"], row["cost"]) == (100, None, None)


def test_a_page_gets_the_drawing_only_of_the_robot_it_watches_and_only_when_it_changes():
    st = ConsoleState()
    for r in range(3):
        st.update(r, "planning", SCENE)
    c = _Client(None)
    first = _state_message(st, c)
    assert first["full"] and len(first["robots"]) == 3
    assert _state_message(st, c) is None and _scene_message(st, c) is None      # nothing new, nothing watched
    reply = handle(st, json.dumps({"type": "watch", "robot": 1}), c)
    assert reply["type"] == "scene" and reply["robot"] == 1 and [o["name"] for o in reply["scene"]["objects"]] == SCENE.names
    assert _scene_message(st, c) is None
    st.progress(1, 5, 3.0, 2.0)                                                 # a row change, not a drawing change
    assert _scene_message(st, c) is None and [r["robot"] for r in _state_message(st, c)["robots"]] == [1]
    st.update(2, "executing", SCENE)                                            # another robot's drawing
    assert _scene_message(st, c) is None
    st.update(1, "executing", SCENE, plan=[(0.2, 0.0), (0.3, 0.1)])
    assert _scene_message(st, c)["scene"]["plan"] == [[0.2, 0.0], [0.3, 0.1]]
    diff = _state_message(st, c)
    assert [r["robot"] for r in diff["robots"]] == [1, 2]
    assert "label" not in diff["robots"][0] and "request" not in diff["robots"][0]   # nulls are left out on the wire
    assert handle(st, json.dumps({"type": "watch", "robot": "1"}), c)["type"] == "error"
    assert handle(st, json.dumps({"type": "watch", "robot": None}), c) is None and c.watch is None


def test_the_queue_is_the_allocators_order():
    clock = Clock()
    st = ConsoleState(clock=clock)
    asks = [(4, 3.0, 0.5), (9, 1.0, 2.0), (2, 2.0, 7.5), (6, None, 0.0)]   # (robot, t_s, gain); robot 6: no t_s
    for robot, t_s, gain in asks:
        clock.t += 1.0
        st.open_request(HelpRequest(robot, SCENE, t_s=t_s, gain=gain))
    # Without t_s the console's own clock counts (s since it started): robot 6 asked at 4 s.
    inputs = [(4, 3.0, 0.5), (9, 1.0, 2.0), (2, 2.0, 7.5), (6, 4.0, 0.0)]
    assert st.waiting() == st.snapshot()["queue"] == fcfs(inputs) == [9, 2, 4, 6]
    assert st.snapshot()["allocator"] == "fcfs" and st.snapshot()["allocator_text"] == "first come, first served"
    v = st.snapshot()["version"]
    st.set_allocator(highest_gain)
    snap = st.snapshot(v)
    assert snap["queue"] == highest_gain(inputs) == [2, 9, 4, 6] and snap["allocator"] == "highest_gain"
    req = next(r for r in st.snapshot()["robots"] if r["robot"] == 2)["request"]
    st.submit(2, req, SCENE.goal, 0, 0)                                     # answering the head: the next is head
    assert st.waiting() == [9, 4, 6]
