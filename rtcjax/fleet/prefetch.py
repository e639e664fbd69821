"""Work done ahead on one worker thread: the next orders' scenes, models and Worlds while the fleet steps.

A fleet's main thread spends most of a step inside calls that release Python's GIL (the engine's threads,
a GPU call), and between them builds the scenes, MuJoCo models and Worlds of the orders its finished robots
take next (~2.4 ms an order on one core; ~90 orders a step at 1 000 robots). `Ahead` builds them on a worker
thread in those pauses. What it returns is what the function returns for that key, computed ahead or,
when asked for before it was, on the spot: the same value either way, so a run's results do not depend
on it.

The worker should run only while the main thread waits in such a call, one that runs no Python meanwhile
(`pause`, `resume`; `rtcjax.fleet.solve.FleetRun.on_wait`). A worker busy in Python while the main thread does its
own host work makes every GIL-releasing call of the main thread (each engine step of the worlds' execution, a hash,
a transfer) wait up to Python's switch interval (5 ms) to get the GIL back; beside a call that runs Python
callbacks (mjx-warp's, one per engine step) each callback waits as long. On a 16-core GPU host (Session 33) that
convoy made a 1 000-robot warehouse's refills cost 8.4 ms an order on the main thread, 2.8 ms on native, where the
same code runs beside the engine's calls.

`switch_interval` reads RTC_SWITCH_INTERVAL_S: a shorter switch interval for a fleet run, under which the worker
also runs beside calls with Python callbacks (each callback then waits at most that long for the GIL).
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Callable, Hashable, Iterable

from ..env import env_number


def switch_interval() -> float | None:
    """RTC_SWITCH_INTERVAL_S when set: Python's switch interval (s, in (0, 0.1]) for a fleet run, under which its
    worker also builds while the main thread waits in calls that run Python callbacks; None when unset. Anything
    else raises a one-line `ValueError`."""
    return env_number("RTC_SWITCH_INTERVAL_S", None, 0.0, 0.1, "a number of seconds above 0 and at most 0.1")


class Ahead:
    """``make(key)`` for keys `want` names, on one worker thread; `take` returns one (computing it if needed).

    ``limit``: at most this many results waiting or under way (ahead of what is taken), so a long queue is not
    built at once. `pause` holds the worker before its next build (the one under way finishes), `resume` lets
    it go on; a key still waiting when `take` asks for it is built on the spot, so a paused worker never
    blocks a take.
    """

    def __init__(self, make: Callable[[Hashable], object], limit: int = 256):
        if limit < 1:
            raise ValueError(f"limit must be positive, got {limit}")
        self.make, self.limit = make, int(limit)
        self._cond = threading.Condition()
        self._go = threading.Event()
        self._go.set()
        self._pending: deque = deque()           # keys not started, in order
        self._busy: Hashable | None = None       # the key under way on the worker
        self._done: dict = {}                    # key -> (ok, value or exception), not yet taken
        self._closed = False
        self._thread = threading.Thread(target=self._work, name="rtc-ahead", daemon=True)
        self._thread.start()

    def _held(self) -> int:
        return len(self._pending) + len(self._done) + (self._busy is not None)

    def _work(self) -> None:
        while True:
            self._go.wait()
            with self._cond:
                while not self._pending and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                if not self._go.is_set():   # paused while it waited for a key
                    continue
                key = self._busy = self._pending.popleft()
            try:
                out = (True, self.make(key))
            except BaseException as e:  # noqa: BLE001 - handed to whoever takes this key
                out = (False, e)
            with self._cond:
                self._done[key], self._busy = out, None
                self._cond.notify_all()

    def want(self, keys: Iterable[Hashable]) -> None:
        """Queue ``keys`` (in this order) for the worker, up to ``limit`` held."""
        with self._cond:
            if self._closed:
                return
            for k in keys:
                if self._held() >= self.limit:
                    break
                if k != self._busy and k not in self._done and k not in self._pending:
                    self._pending.append(k)
            self._cond.notify_all()

    def take(self, key: Hashable):
        """``make(key)``: built ahead (waiting for it if under way), else built now; an error in it raises here."""
        with self._cond:
            while key == self._busy:
                self._cond.wait()
            out = self._done.pop(key, None)
            if out is None and key in self._pending:
                self._pending.remove(key)
        if out is None:
            return self.make(key)
        ok, value = out
        if not ok:
            raise value
        return value

    def pause(self) -> None:
        """Hold the worker before its next build (the main thread is about to do host work of its own)."""
        self._go.clear()

    def resume(self) -> None:
        """Let the worker build again (the main thread is about to wait in a GIL-releasing call)."""
        self._go.set()

    def close(self) -> None:
        """Drop what was not taken and stop the worker (waits for the one build under way)."""
        with self._cond:
            if self._closed:
                return
            self._closed = True
            self._pending.clear()
            self._done.clear()
            self._cond.notify_all()
        self._go.set()
        self._thread.join()

    def __enter__(self) -> "Ahead":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["Ahead"]
