"""Work done ahead on one worker thread: the next orders' scenes, models and Worlds while the fleet steps.

A fleet's main thread spends most of a step inside calls that release Python's GIL (the engine's threads,
a GPU call), and between them builds the scenes, MuJoCo models and Worlds of the orders its finished robots
take next (~2.4 ms an order on one core; ~90 orders a step at 1 000 robots). `Ahead` builds them on a worker
thread in those pauses. What it returns is what the function returns for that key, computed ahead or,
when asked for before it was, on the spot: the same value either way, so a run's results do not depend
on it.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from typing import Callable, Hashable, Iterable


class Ahead:
    """``make(key)`` for keys `want` names, on one worker thread; `take` returns one (computing it if needed).

    ``limit``: at most this many results waiting (ahead of what is taken), so a long queue is not built at once.
    """

    def __init__(self, make: Callable[[Hashable], object], limit: int = 256):
        if limit < 1:
            raise ValueError(f"limit must be positive, got {limit}")
        self.make, self.limit = make, int(limit)
        self._pool: ThreadPoolExecutor | None = ThreadPoolExecutor(1, thread_name_prefix="rtc-ahead")
        self._futs: dict[Hashable, Future] = {}

    def want(self, keys: Iterable[Hashable]) -> None:
        """Start building ``keys`` (in this order), up to ``limit`` waiting."""
        if self._pool is None:
            return
        for k in keys:
            if len(self._futs) >= self.limit:
                return
            if k not in self._futs:
                self._futs[k] = self._pool.submit(self.make, k)

    def take(self, key: Hashable):
        """``make(key)``: built ahead (waiting for it if under way), else built now; an error in it raises here."""
        fut = self._futs.pop(key, None)
        return self.make(key) if fut is None else fut.result()

    def close(self) -> None:
        """Drop what was not taken and stop the worker (waits for the one build under way)."""
        if self._pool is not None:
            self._futs.clear()
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> "Ahead":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["Ahead"]
