"""The console's shared state: robots, their phases, open help requests, outcomes.

Thread-safe: the planner's threads (`open_request`, `update`, `report`) and the
web server's loop (`snapshot`, `submit`) all go through one lock. Every change
calls the listener (the server's broadcaster) outside the lock. Times are
`time.monotonic` seconds; the snapshot sends durations, never clock times.
"""

from __future__ import annotations

import concurrent.futures
import itertools
import math
import threading
import time
from dataclasses import dataclass
from typing import Callable

from ..optim.phases import PHASES
from ..optim.subgoal import ActionError, HighLevelAction, validate_action
from ..human.operator import HelpRequest
from ..scene.geometry import Circle, separation
from ..scene.spec import Scene
from .view import as_plan, scene_view

MAX_REPORTS = 50  # outcomes kept for the page, newest last
MAX_LABEL = 120  # characters of a robot's label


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


class ConsoleState:
    """Robots by id, each with a phase, a live scene and at most one open help request."""

    def __init__(self, clock: Callable[[], float] = time.monotonic):
        self._lock = threading.Lock()
        self._robots: dict[int, _Robot] = {}
        self._reports: list[dict] = []
        self._ids = itertools.count(1)
        self._version = 0
        self._clock = clock
        self._listener: Callable[[], None] | None = None
        self._labels: dict[int, str] = {}

    # -- plumbing ------------------------------------------------------------
    def set_listener(self, listener: Callable[[], None] | None) -> None:
        """Call ``listener()`` (from any thread) after every change."""
        self._listener = listener

    def _changed(self) -> None:
        listener = self._listener
        if listener is not None:
            listener()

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
        self._version += 1
        return r

    # -- the planner's side ----------------------------------------------------
    def update(self, robot: int, phase: str, scene: Scene, plan=(), opening: float | None = None) -> None:
        """Set a robot's phase (one of `PHASES`) and live scene.

        ``plan``: (n, 2) end-effector points (m); ``opening``: finger opening
        drawn, 0 … 1 (None keeps the last one, open at first).
        """
        robot = _robot_id(robot)
        if phase not in PHASES:
            raise ValueError(f"phase: expected one of {', '.join(PHASES)}, got {phase!r}")
        if not isinstance(scene, Scene):
            raise ValueError(f"scene: expected a Scene, got {type(scene).__name__}")
        with self._lock:
            self._set(robot, phase, scene, plan, opening)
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
            self._version += 1
        self._changed()

    def fail_all(self, error: BaseException) -> None:
        """Fail every open request with ``error`` (the console is stopping)."""
        with self._lock:
            pending = [r.pending for r in self._robots.values() if r.pending is not None]
            for r in self._robots.values():
                r.pending = None
            self._version += 1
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
            self._version += 1
        self._changed()
        return action, text

    def snapshot(self) -> dict:
        """The whole state as JSON-ready data (sent to every page)."""
        now = self._clock()
        with self._lock:
            robots = []
            for rid in sorted(self._robots):
                r = self._robots[rid]
                p = r.pending
                robots.append({
                    "robot": rid,
                    "label": self._labels.get(rid),
                    "phase": r.phase,
                    "phase_s": now - r.since,
                    "waiting": p is not None,
                    "request": p.id if p else None,
                    "waiting_s": (now - p.since) if p else None,
                    "reason": p.request.reason if p else None,
                    "message": p.request.message if p else None,
                    "last_action": r.last_action,
                    "scene": r.view,
                })
            return {"type": "state", "version": self._version, "phases": list(PHASES),
                    "robots": robots, "reports": list(self._reports)}

    def waiting(self) -> list[int]:
        """Ids of robots with an open request, longest waiting first."""
        with self._lock:
            items = [(r.pending.since, rid) for rid, r in self._robots.items() if r.pending is not None]
        return [rid for _, rid in sorted(items)]


__all__ = ["PHASES", "ConsoleState", "check_push", "describe"]
