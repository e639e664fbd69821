"""The console's shared state: robots, their phases and progress, the queue of help requests, outcomes.

Thread-safe: the planner's threads (`open_request`, `update`, `progress`,
`report`) and the web server's loop (`snapshot`, `scene`, `submit`) all go
through one lock. Times are `time.monotonic` seconds; snapshots send
durations, never clock times.

Cheap at fleet size: every change bumps a version counter and stamps the
robot's row (or its scene, or the outcomes) with it, so ``snapshot(since=v)``
holds only what changed after version v — compact rows (phase, order,
iteration, cost, times; no geometry) — and a robot's drawing goes out only to
the pages that show it (`scene`). The listener is called once per batch of
changes: again only after the server has taken a snapshot (`acknowledge`).

The queue: open requests in the order the ``allocator`` gives (the fleet's
`rtcjax.fleet.solve.fcfs` by default, `highest_gain` for PGF), called with
(robot, request time s, gain) per request — the request's `HelpRequest.t_s`
(the robot's simulated time when it asked), or, for a request without one,
the console's own clock (s since it started).
"""

from __future__ import annotations

import concurrent.futures
import itertools
import math
import threading
import time
from dataclasses import dataclass
from typing import Callable

from ..fleet.solve import fcfs
from ..optim.phases import PHASES
from ..optim.subgoal import ActionError, HighLevelAction, validate_action
from ..human.operator import HelpRequest
from ..scene.geometry import Circle, separation
from ..scene.spec import Scene
from .view import as_plan, scene_view

MAX_REPORTS = 50  # outcomes kept for the page, newest last
MAX_LABEL = 120  # characters of a robot's label
ALLOCATOR_TEXT = {"fcfs": "first come, first served", "highest_gain": "highest predicted gain first"}


@dataclass
class _Pending:
    id: int
    request: HelpRequest
    future: concurrent.futures.Future
    since: float


@dataclass
class _Robot:
    phase: str
    scene: Scene
    view: dict
    since: float  # when the current phase began
    opening: float = 1.0  # finger opening drawn, 0 (closed) … 1 (open)
    pending: _Pending | None = None
    last_action: str | None = None
    v: int = 0  # version of the row's last change
    scene_v: int = 0  # version of the drawing's last change
    order: int | None = None  # the order (problem) it works on
    iteration: int | None = None  # optimiser iterations of the order
    cost: float | None = None  # best trajectory's total cost
    order_s: float | None = None  # time the order has taken (s; simulated clock of the fleet)


def describe(action: HighLevelAction, scene: Scene | None) -> str:
    """A short description: "reach for goal" or "push o3 to (0.412, -0.100)"."""
    if scene is not None and action.is_reach(scene):
        return f"reach for {action.object}"
    return f"push {action.object} to ({action.x:.3f}, {action.y:.3f})"


def check_push(scene: Scene, action: HighLevelAction) -> None:
    """Refuse, with `ActionError`, a push that does nothing or lands on another object.

    Beyond `validate_action`: the object's footprint at the target must not
    cover its own current centre (a push by less than its size is a no-op) nor
    another object's centre. A reach passes.
    """
    if action.is_reach(scene):
        return
    o = scene.objects[scene.names.index(action.object)]
    fp = o.footprint(x=action.x, y=action.y)
    at = f"({action.x:.3f}, {action.y:.3f})"
    if separation(fp, Circle(o.x, o.y, 0.0)) < 0:
        moved = math.hypot(action.x - o.x, action.y - o.y)
        raise ActionError(f"pushing {o.name} to {at} moves it only {moved:.3f} m, less than its own size: "
                          f"click farther from it")
    for other in scene.objects:
        if other.name != o.name and separation(fp, Circle(other.x, other.y, 0.0)) < 0:
            raise ActionError(f"{o.name} at {at} would land on {other.name}: pick a free spot")


def _short(value, limit: int = 40) -> str:
    """``repr(value)``, cut to ``limit`` characters (for one-line messages)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _robot_id(robot) -> int:
    if isinstance(robot, bool) or not isinstance(robot, int):
        raise ValueError(f"robot: expected an integer id, got {robot!r}")
    return robot


def _round(x: float | None, digits: int) -> float | None:
    return None if x is None else round(float(x), digits)


class ConsoleState:
    """Robots by id, each with a phase, progress, a live scene and at most one open help request."""

    def __init__(self, clock: Callable[[], float] = time.monotonic, allocator: Callable[[list], list] = fcfs):
        self._lock = threading.Lock()
        self._robots: dict[int, _Robot] = {}
        self._reports: list[dict] = []
        self._reports_v = 0
        self._ids = itertools.count(1)
        self._version = 0
        self._clock = clock
        self._t0 = clock()
        self._listener: Callable[[], None] | None = None
        self._signalled = False
        self._labels: dict[int, str] = {}
        self._allocator = allocator

    # -- plumbing ------------------------------------------------------------
    def set_listener(self, listener: Callable[[], None] | None) -> None:
        """Call ``listener()`` (from any thread) after a change; once until the next `acknowledge`."""
        self._listener = listener
        self._signalled = False

    def acknowledge(self) -> None:
        """The listener's owner is about to take a snapshot: signal the next change again."""
        self._signalled = False

    def set_allocator(self, allocator: Callable[[list], list]) -> None:
        """Order the queue with ``allocator([(robot, request time s, gain), …]) -> [robot, …]``."""
        with self._lock:
            self._allocator = allocator
            self._version += 1
        self._changed()

    def _changed(self) -> None:
        listener = self._listener
        if listener is not None and not self._signalled:
            self._signalled = True
            listener()

    def _bump(self, r: _Robot, scene: bool = False) -> None:
        """Stamp ``r``'s row (and its drawing) with a new version (lock held)."""
        self._version += 1
        r.v = self._version
        if scene:
            r.scene_v = self._version

    def _set(self, robot: int, phase: str, scene: Scene, plan, opening: float | None) -> _Robot:
        """Store phase and scene (lock held); keeps `since` while the phase is unchanged."""
        r = self._robots.get(robot)
        opening = float(opening) if opening is not None else (r.opening if r else 1.0)
        view = scene_view(scene, plan, opening)
        now = self._clock()
        if r is None:
            r = self._robots[robot] = _Robot(phase, scene, view, now, opening)
        else:
            if r.phase != phase:
                r.since = now
            r.phase, r.scene, r.view, r.opening = phase, scene, view, opening
        self._bump(r, scene=True)
        return r

    # -- the planner's side ----------------------------------------------------
    def update(self, robot: int, phase: str, scene: Scene, plan=(), opening: float | None = None,
               order: int | None = None) -> None:
        """Set a robot's phase (one of `PHASES`) and live scene.

        ``plan``: (n, 2) end-effector points (m); ``opening``: finger opening
        drawn, 0 … 1 (None keeps the last one, open at first); ``order``: the
        order it works on (None keeps the last; a new order clears the
        iteration, cost and time shown).
        """
        robot = _robot_id(robot)
        if phase not in PHASES:
            raise ValueError(f"phase: expected one of {', '.join(PHASES)}, got {phase!r}")
        if not isinstance(scene, Scene):
            raise ValueError(f"scene: expected a Scene, got {type(scene).__name__}")
        with self._lock:
            r = self._set(robot, phase, scene, plan, opening)
            if order is not None and order != r.order:
                r.order, r.iteration, r.cost, r.order_s = int(order), None, None, None
        self._changed()

    def progress(self, robot: int, iteration: int, cost: float, order_s: float, order: int | None = None) -> None:
        """A planner iteration of ``robot``: its iteration count, best total cost and the order's time so far (s).

        ``order``: the order it works on (None keeps the last). A robot not yet `update`d is ignored.
        """
        robot = _robot_id(robot)
        with self._lock:
            r = self._robots.get(robot)
            if r is None:
                return
            r.iteration, r.cost, r.order_s = int(iteration), float(cost), float(order_s)
            if order is not None:
                r.order = int(order)
            self._bump(r)
        self._changed()

    def set_label(self, robot: int, label: str | None) -> None:
        """Name ``robot`` on the page (e.g. its scene file); None removes the name. May precede its first update."""
        robot = _robot_id(robot)
        if label is not None:
            if not isinstance(label, str):
                raise ValueError(f"label: expected a string, got {type(label).__name__}")
            label = " ".join(label.split())
            if not label or len(label) > MAX_LABEL:
                raise ValueError(f"label: expected 1 … {MAX_LABEL} characters, got {len(label)}")
        with self._lock:
            if label is None:
                self._labels.pop(robot, None)
            else:
                self._labels[robot] = label
            self._version += 1
            if robot in self._robots:
                self._robots[robot].v = self._version
        self._changed()

    def open_request(self, request: HelpRequest) -> concurrent.futures.Future:
        """Register ``request``; the returned future gets the operator's valid action."""
        robot = _robot_id(request.robot)
        if not isinstance(request.scene, Scene):
            raise ValueError(f"request.scene: expected a Scene, got {type(request.scene).__name__}")
        as_plan(request.plan)  # fail here, not in the page
        future: concurrent.futures.Future = concurrent.futures.Future()
        with self._lock:
            r = self._robots.get(robot)
            if r is not None and r.pending is not None:
                raise RuntimeError(f"robot {robot} is already waiting for help")
            r = self._set(robot, "waiting", request.scene, request.plan, None)
            pending = r.pending = _Pending(next(self._ids), request, future, self._clock())

        def on_done(f: concurrent.futures.Future) -> None:
            if f.cancelled():
                self.withdraw(robot, pending.id)

        future.add_done_callback(on_done)
        self._changed()
        return future

    def withdraw(self, robot: int, request_id: int) -> None:
        """Drop an open request (its asker gave up); a robot still shown waiting goes back to "planning"
        (one the planner has meanwhile moved on, e.g. to "failed", keeps that phase)."""
        with self._lock:
            r = self._robots.get(robot)
            if r is None or r.pending is None or r.pending.id != request_id:
                return
            r.pending = None
            if r.phase == "waiting":
                r.phase, r.since = "planning", self._clock()
            self._bump(r)
        self._changed()

    def fail_all(self, error: BaseException) -> None:
        """Fail every open request with ``error`` (the console is stopping)."""
        with self._lock:
            pending = [r.pending for r in self._robots.values() if r.pending is not None]
            for r in self._robots.values():
                if r.pending is not None:
                    r.pending = None
                    self._bump(r)
        for p in pending:
            if not p.future.done():
                p.future.set_exception(error)
        self._changed()

    def report(self, robot: int, action: HighLevelAction, outcome: str) -> str:
        """Record what became of ``action``; returns the text shown on the page."""
        robot = _robot_id(robot)
        with self._lock:
            r = self._robots.get(robot)
            text = f"robot {robot}: {describe(action, r.scene if r else None)}: {outcome}"
            self._reports.append({"robot": robot, "text": text, "outcome": str(outcome)})
            del self._reports[:-MAX_REPORTS]
            self._version += 1
            self._reports_v = self._version
        self._changed()
        return text

    # -- the page's side --------------------------------------------------------
    def submit(self, robot, request_id, obj, x, y) -> tuple[HighLevelAction, str]:
        """Answer robot ``robot``'s open request ``request_id``; raises `ActionError` if invalid.

        Returns the action and its description. A click on the goal becomes
        ``HighLevelAction(goal)`` (reach now; x, y dropped).

        On success the asker's future gets the action and the robot goes to
        "planning" (until the planner's next `update`).
        """
        if isinstance(robot, bool) or not isinstance(robot, int):
            raise ActionError(f"robot: expected an integer id, got {_short(robot)}")
        if isinstance(request_id, bool) or not isinstance(request_id, int):
            raise ActionError(f"request: expected an integer id, got {_short(request_id)}")
        if not isinstance(obj, str):
            raise ActionError(f"object: expected a name, got {_short(obj)}")
        with self._lock:
            r = self._robots.get(robot)
            if r is None:
                known = ", ".join(map(str, sorted(self._robots))) or "none yet"
                raise ActionError(f"robot {robot} does not exist (robots: {known})")
            p = r.pending
            if p is None:
                raise ActionError(f"robot {robot} is not waiting for help")
            if p.id != request_id:
                raise ActionError(f"robot {robot} is not waiting for this request any more (answered elsewhere?)")
            scene = r.scene
            if obj == scene.goal:
                action = HighLevelAction(obj)
            elif any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in (x, y)):
                raise ActionError(f"target ({_short(x)}, {_short(y)}) is not a point")
            else:
                action = HighLevelAction(obj, float(x), float(y))
            validate_action(scene, action)
            check_push(scene, action)
            if not p.future.set_running_or_notify_cancel():
                raise ActionError(f"robot {robot} stopped waiting")
            p.future.set_result(action)
            r.pending = None
            r.phase, r.since = "planning", self._clock()
            r.last_action = text = describe(action, scene)
            self._bump(r)
        self._changed()
        return action, text

    def _queue(self) -> list[int]:
        """Robots with an open request in the allocator's order (lock held)."""
        asks = []
        for rid, r in self._robots.items():
            p = r.pending
            if p is not None:
                t = p.request.t_s if p.request.t_s is not None else p.since - self._t0
                asks.append((rid, float(t), float(p.request.gain)))
        return [int(rid) for rid in self._allocator(asks)]

    def _row(self, rid: int, r: _Robot, now: float) -> dict:
        p = r.pending
        return {
            "robot": rid,
            "label": self._labels.get(rid),
            "phase": r.phase,
            "phase_s": _round(now - r.since, 2),
            "waiting": p is not None,
            "request": p.id if p else None,
            "waiting_s": _round(now - p.since, 2) if p else None,
            "reason": p.request.reason if p else None,
            "message": p.request.message if p else None,
            "gain": _round(p.request.gain, 3) if p and p.request.gain else None,
            "last_action": r.last_action,
            "order": r.order,
            "iteration": r.iteration,
            "cost": _round(r.cost, 1),
            "order_s": _round(r.order_s, 2),
        }

    def snapshot(self, since: int | None = None) -> dict:
        """The state as JSON-ready data: every robot's row (``full``), or with ``since`` only the rows changed
        after version ``since``; always the whole queue; the outcomes if full or changed.

        Rows carry no geometry: a robot's drawing is `scene`.
        """
        now = self._clock()
        full = since is None
        with self._lock:
            robots = [self._row(rid, self._robots[rid], now) for rid in sorted(self._robots)
                      if full or self._robots[rid].v > since]
            name = getattr(self._allocator, "__name__", "allocator")
            out = {"type": "state", "version": self._version, "full": full, "robots": robots,
                   "queue": self._queue(), "allocator": name, "allocator_text": ALLOCATOR_TEXT.get(name, name),
                   "count": len(self._robots)}
            if full:
                out["phases"] = list(PHASES)
            if full or self._reports_v > since:
                out["reports"] = list(self._reports)
            return out

    def scene(self, robot: int, since: int = 0) -> dict | None:
        """Robot ``robot``'s drawing (`scene_view`) if it changed after version ``since``; None otherwise
        (or for an unknown robot)."""
        with self._lock:
            r = self._robots.get(robot)
            if r is None or r.scene_v <= since:
                return None
            p = r.pending
            return {"type": "scene", "robot": robot, "version": r.scene_v, "request": p.id if p else None,
                    "scene": r.view}

    def waiting(self) -> list[int]:
        """Ids of robots with an open request, in the allocator's order (fcfs: longest waiting first)."""
        with self._lock:
            return self._queue()


__all__ = ["ALLOCATOR_TEXT", "PHASES", "ConsoleState", "check_push", "describe"]
