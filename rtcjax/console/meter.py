"""`Meter`: a websocket client that behaves like one console page and measures what it is sent.

It watches the head of the queue (as a page that follows the queue does),
optionally answers it ("reach now", at most once every ``answer_every`` s, as
a quick person would), and records every message: arrival time (monotonic s), size (bytes of the text
frame), type, and for state messages whether it was the full state and how
many rows it held. `stats` summarises them per kind; `rtcjax` uses it in the
fleet console test and in ``benchmarks/console_fleet_messages.py``.
"""

from __future__ import annotations

import json
import statistics
import threading
import time
from dataclasses import dataclass


@dataclass(frozen=True)
class Message:
    t: float          # time.monotonic() when it came (s)
    size: int         # bytes of the frame
    type: str         # "state", "scene", …
    full: bool        # a state message holding every robot's row
    rows: int         # rows in a state message
    geometry: bool    # whether it holds a drawing (a "scene" key anywhere in it)


class Meter:
    """Connect to ``ws_url`` (``ws://host:port/ws[?token=…]``) in a thread; `stop` ends it."""

    def __init__(self, ws_url: str, timeout: float = 10.0, answer_every: float | None = None):
        self.messages: list[Message] = []
        self.head: int | None = None
        self.answered = 0
        self._answer_every, self._last_answer = answer_every, -1e9
        self._rows: dict[int, dict] = {}
        self._goal: tuple[int, str] | None = None   # (robot, goal name) of the drawing it has
        self._stop = threading.Event()
        self._connected = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(ws_url, timeout), name="rtc-console-meter", daemon=True)
        self._thread.start()
        self._connected.wait(timeout + 1)
        if self._error is not None or not self._connected.is_set():
            self.stop()
            raise RuntimeError(f"meter: cannot connect to {ws_url} ({self._error})")

    def _run(self, url: str, timeout: float) -> None:
        import websockets.sync.client

        try:
            with websockets.sync.client.connect(url, open_timeout=timeout, proxy=None, max_size=None) as ws:
                self._connected.set()
                self._listen(ws)
        except Exception as e:  # noqa: BLE001 - reported by __init__ (before connecting) or ends the measurement
            self._error = e
            self._connected.set()

    def _listen(self, ws) -> None:
        while not self._stop.is_set():
            try:
                raw = ws.recv(0.2)
            except TimeoutError:
                continue
            t = time.monotonic()
            text = raw if isinstance(raw, str) else raw.decode()
            msg = json.loads(text)
            kind = msg.get("type", "?")
            rows = msg.get("robots", [])
            self.messages.append(Message(t, len(text.encode()), kind, bool(msg.get("full")), len(rows),
                                         kind == "scene" or any("scene" in r for r in rows)))
            if kind == "state":
                for r in rows:
                    self._rows[r["robot"]] = r
                head = msg["queue"][0] if msg["queue"] else None
                if head != self.head:
                    self.head = head
                    ws.send(json.dumps({"type": "watch", "robot": head}))
            elif kind == "scene":
                self._goal = (msg["robot"], msg["scene"]["goal"])
            self._maybe_answer(ws)

    def _maybe_answer(self, ws) -> None:
        if self._answer_every is None or self.head is None or self._goal is None or self._goal[0] != self.head:
            return
        row = self._rows.get(self.head)
        if not row or not row["waiting"] or time.monotonic() - self._last_answer < self._answer_every:
            return
        self._last_answer = time.monotonic()
        self.answered += 1
        ws.send(json.dumps({"type": "action", "robot": self.head, "request": row["request"], "object": self._goal[1],
                            "x": 0.0, "y": 0.0}))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)

    def stats(self, since: float | None = None) -> dict:
        """Per kind ("full state", "state diff", "scene"): count, bytes mean / max, messages and bytes per s over
        the span from the first message (or ``since``) to the last; ``peak_bytes_per_s``: every kind's bytes in
        the busiest second (a 1 s window starting at a message)."""
        ms = [m for m in self.messages if since is None or m.t >= since]
        if not ms:
            return {"span_s": 0.0}
        t0 = ms[0].t if since is None else since
        span = max(ms[-1].t - t0, 1e-9)
        out = {"span_s": span, "peak_bytes_per_s": 0, "peak_msgs_per_s": 0}
        j, total = 0, 0
        for i, m in enumerate(ms):        # window [ms[j].t, ms[j].t + 1 s) holding ms[j..i]
            total += m.size
            while m.t - ms[j].t >= 1.0:
                total -= ms[j].size
                j += 1
            out["peak_bytes_per_s"] = max(out["peak_bytes_per_s"], total)
            out["peak_msgs_per_s"] = max(out["peak_msgs_per_s"], i - j + 1)
        kinds = {"full state": [m for m in ms if m.type == "state" and m.full],
                 "state diff": [m for m in ms if m.type == "state" and not m.full],
                 "scene": [m for m in ms if m.type == "scene"]}
        for name, sel in kinds.items():
            sizes = [m.size for m in sel]
            out[name] = {"count": len(sel), "bytes_mean": statistics.fmean(sizes) if sizes else 0.0,
                         "bytes_max": max(sizes, default=0), "rows_mean": statistics.fmean(m.rows for m in sel) if sel else 0.0,
                         "per_s": len(sel) / span, "bytes_per_s": sum(sizes) / span}
        return out


def format_stats(stats: dict) -> str:
    """One line per kind of message."""
    lines = [f"over {stats['span_s']:.1f} s (busiest second: {stats.get('peak_msgs_per_s', 0)} messages, "
             f"{stats.get('peak_bytes_per_s', 0) / 1024:.1f} KiB):"]
    for name in ("full state", "state diff", "scene"):
        s = stats.get(name)
        if s:
            lines.append(f"  {name:10s} {s['count']:5d} msgs  {s['per_s']:5.2f}/s  mean {s['bytes_mean']:8.0f} B  "
                         f"max {s['bytes_max']:7d} B  rows {s['rows_mean']:5.1f}  {s['bytes_per_s'] / 1024:7.1f} KiB/s")
    return "\n".join(lines)


__all__ = ["Message", "Meter", "format_stats"]
