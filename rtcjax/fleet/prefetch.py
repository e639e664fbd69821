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

`Builds` takes the GIL out of the question for the part of the work that needs no state of this process (an order's
scene and MuJoCo model, ~2.5 ms of its ~3 ms): spawned worker processes build it, and what comes back is the
pickled result, loaded (~0.4 ms) where it is taken. `build_procs` reads RTC_BUILD_PROCS, how many.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import threading
import time
from collections import deque
from concurrent.futures import BrokenExecutor, CancelledError, ProcessPoolExecutor
from typing import Callable, Hashable, Iterable

from ..env import env_number, env_whole


def switch_interval() -> float | None:
    """RTC_SWITCH_INTERVAL_S when set: Python's switch interval (s, in (0, 0.1]) for a fleet run, under which its
    worker also builds while the main thread waits in calls that run Python callbacks; None when unset. Anything
    else raises a one-line `ValueError`."""
    return env_number("RTC_SWITCH_INTERVAL_S", None, 0.0, 0.1, "a number of seconds above 0 and at most 0.1")


MIN_ORDERS_FOR_PROCS = 64   # ~0.2 s of builds on one core: less than spawning the processes takes


def build_procs(orders: int) -> int:
    """How many worker processes `Builds` uses for a fleet run with ``orders`` scenes to build: RTC_BUILD_PROCS when
    set, a whole number (0: none, everything is built in this process); unset: min(4, host cores // 4), so none on
    a 2-core host and 4 on a 16-core one, and none for fewer than `MIN_ORDERS_FOR_PROCS` orders, which a spawn
    (~1 s) costs more than it saves. Anything else raises a one-line `ValueError`."""
    n = env_whole("RTC_BUILD_PROCS", None, 0, 64, "a whole number of processes from 0 to 64")
    if n is None:
        return min(4, (os.cpu_count() or 1) // 4) if orders >= MIN_ORDERS_FOR_PROCS else 0
    return n


def _exit_with(parent: int) -> None:
    """A worker process's initializer: exit as soon as ``parent`` is gone (a SIGKILLed fleet leaves no workers)."""
    def watch():
        while os.getppid() == parent:
            time.sleep(0.25)
        os._exit(0)

    threading.Thread(target=watch, name="rtc-builds-parent", daemon=True).start()


def _pickled(make, key) -> bytes:   # in a worker process: the result travels as bytes, loaded where it is taken
    return pickle.dumps(make(key), protocol=pickle.HIGHEST_PROTOCOL)


class Builds:
    """``make(key)`` in up to ``procs`` spawned worker processes, for the keys `submit` names; `get` returns it.

    Each key is meant to be taken once (an order id); one submitted again after it was taken is not rebuilt.

    ``make`` must be picklable (a module-level function or a `functools.partial` of one) and so must its results.
    `get` returns what ``make(key)`` returns in this process, whether a worker built it or not: a key not
    submitted, or whose build has not started yet, is built in place (`get` waits only for a build under way),
    and a pool whose worker died is dropped with everything still in it built in place, so nothing is lost. An
    error inside ``make`` raises in `get`, as it would here. ``procs`` = 0: no processes, `get` is ``make``.
    """

    def __init__(self, make: Callable[[Hashable], object], procs: int):
        if procs < 0:
            raise ValueError(f"procs must be 0 or more, got {procs}")
        self.make, self.procs = make, int(procs)
        # spawned, not forked: the parent's threads (JAX's, the engine's, the worker's) do not survive a fork
        self._pool = (ProcessPoolExecutor(self.procs, mp_context=multiprocessing.get_context("spawn"),
                                          initializer=_exit_with, initargs=(os.getpid(),))
                      if self.procs else None)
        self._futures: dict = {}
        self._seen: set = set()   # keys ever submitted: each is built once (a key `get` took is not built again)
        self.in_place = 0   # keys `get` built here (not submitted, not started in time, or a broken pool)

    def submit(self, keys: Iterable[Hashable]) -> None:
        """Start building ``keys`` (those not under way already) in the worker processes."""
        if self._pool is None:
            return
        try:
            for k in keys:
                if k not in self._seen:
                    self._seen.add(k)
                    self._futures[k] = self._pool.submit(_pickled, self.make, k)
        except (BrokenExecutor, RuntimeError):   # a worker died (or the pool was shut down): build here from now on
            self._drop()

    def get(self, key: Hashable):
        """``make(key)``, from a worker process when it has one under way or done, else built here."""
        f = self._futures.pop(key, None)
        if f is not None and not f.cancel():   # it has started: its result is ~3 ms away at most
            try:
                return pickle.loads(f.result())
            except (BrokenExecutor, CancelledError):
                self._drop()
        self.in_place += 1
        return self.make(key)

    def get_all(self, keys: list) -> list:
        """[`get` (k) for k in ``keys``], with this process building too: from the last key back, those no worker has
        started yet (submitted or not) are built here while the workers take them from the front."""
        keys = list(keys)
        out: dict = {}
        for k in reversed(keys):
            f = self._futures.get(k)
            if f is not None and not f.cancel():   # a worker has this one, and so every key before it
                break
            self._futures.pop(k, None)
            self.in_place += 1
            out[k] = self.make(k)
        return [out[k] if k in out else self.get(k) for k in keys]

    def _drop(self) -> None:
        pool, self._pool = self._pool, None
        self._futures.clear()
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        """Cancel what was not taken and stop the worker processes (a build under way is left to finish)."""
        self._drop()

    def __enter__(self) -> "Builds":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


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


__all__ = ["Ahead", "Builds", "build_procs", "switch_interval"]
