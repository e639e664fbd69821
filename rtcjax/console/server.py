"""The console's web app (FastAPI): the page, its static files and one websocket.

Routes: ``/`` the page, ``/static/…`` its script and style (code only, no
state), ``/ws`` the websocket. With a token, ``/`` and ``/ws`` need
``?token=…`` and answer 403 otherwise.

Over the websocket, built to stay cheap for a fleet of hundreds of robots:

* on connect the server sends ``{"type": "state", "full": true, …}``
  (`ConsoleState.snapshot`): one compact row per robot (phase, order,
  iteration, cost, times, its open request; a field that is null is left
  out), the queue of requests in the allocator's order, the outcomes — no
  geometry;
* after that, at most one ``{"type": "state", "full": false, …}`` every
  `MIN_INTERVAL_S` per page, holding only the rows that changed since that
  page's last message (and the whole queue, and the outcomes if they changed);
  nothing is sent while nothing changes;
* a page sends ``{"type": "watch", "robot": id}`` for the robot it draws
  (null: none) and gets ``{"type": "scene", "robot", "version", "request",
  "scene"}`` (`scene_view`) now and whenever that robot's drawing changes —
  the only geometry on the wire, one robot per page;
* a page sends ``{"type": "action", "robot", "request", "object", "x", "y"}``
  and gets back ``{"type": "accepted", …}`` or ``{"type": "error",
  "message"}`` (the `validate_action` message) at once.

Origins: a browser always sends ``Origin`` on a websocket handshake, and any
page the operator has open could try to open ``/ws``. The handshake is refused
(HTTP 403) unless ``Origin`` is the console's own address: scheme ``http``,
the console's port, and as host the address it listens on, or a loopback name
(``localhost``, ``127.0.0.1``, ``[::1]``) when it listens on loopback or on
every address; off loopback (where a token is required) also the ``Host`` the
browser used. A handshake *without* ``Origin`` is accepted: only non-browser
clients (scripts, tests) omit it, they cannot be steered by a web page, and
with a token they still have to present it.

Messages: text frames of at most `MAX_MESSAGE` characters holding JSON nested
at most `MAX_DEPTH` deep; anything else (a binary frame, a message too large or
too deep, not JSON) is answered with an error and the connection stays open.
Frames above `HARD_MAX_MESSAGE` bytes are refused by uvicorn itself (close
code 1009).
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import logging
from pathlib import Path
from urllib.parse import urlsplit

from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, PlainTextResponse, Response
from fastapi.staticfiles import StaticFiles

from ..optim.subgoal import ActionError
from .state import ConsoleState, _short

STATIC = Path(__file__).parent / "static"
NO_CACHE = {"Cache-Control": "no-store"}
log = logging.getLogger(__name__)
MAX_MESSAGE = 64 * 1024  # characters of one message from a page (an action is ~100)
MAX_DEPTH = 8  # JSON nesting of one message (an action is 1 deep)
HARD_MAX_MESSAGE = 1024 * 1024  # bytes of one websocket frame; uvicorn closes the connection above
MIN_INTERVAL_S = 0.2  # s between two state messages to a page (≤ 5 a second); replies go at once
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
WILDCARDS = ("0.0.0.0", "::", "")


def _host_port(netloc: str, default_port: int) -> tuple[str, int] | None:
    """("host", port) of "host[:port]" (lower-case host, brackets stripped); None if malformed."""
    try:
        u = urlsplit(f"//{netloc}")
        host, port = u.hostname, u.port
    except ValueError:
        return None
    if not host:
        return None
    return host.lower(), default_port if port is None else port


def origin_allowed(origin: str | None, host_header: str | None, bind_host: str, port: int | None) -> bool:
    """Whether a websocket handshake with ``Origin: origin`` comes from the console's own page.

    ``bind_host``/``port``: where the console listens (``port`` None: any
    port, for an app not bound yet); ``host_header``: the request's ``Host``.
    A missing ``Origin`` (``None``) is allowed: see the module docstring.
    """
    if origin is None:
        return True
    try:
        u = urlsplit(origin.strip())
        host, oport = u.hostname, u.port
    except ValueError:
        return False
    if u.scheme != "http" or not host or u.path not in ("", "/") or u.query or u.username or u.password:
        return False
    host, oport = host.lower(), 80 if oport is None else oport
    if port is not None and oport != port:
        return False
    from .operator import is_loopback  # here: operator imports this module

    bind = bind_host.strip("[]").lower()
    if host == bind:
        return True
    if (bind in WILDCARDS or is_loopback(bind)) and host in LOOPBACK_NAMES:
        return True
    if bind in WILDCARDS or not is_loopback(bind):
        # Off loopback a token guards the socket; the page's own address is whatever name the browser used.
        own = _host_port(host_header or "", 80)
        return own is not None and own == (host, oport)
    return False


def _too_deep(text: str, limit: int) -> bool:
    """True if the JSON text nests arrays/objects more than ``limit`` deep (strings skipped)."""
    if text.count("[") + text.count("{") <= limit:
        return False
    depth, in_string, escaped = 0, False, False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return True
        elif ch in "]}":
            depth -= 1
    return False


class _Client:
    """One connected page; sends are serialised so replies and broadcasts never interleave.

    ``v``: the state version its last state message brought it; ``queue``: the queue it was sent;
    ``watch``/``scene_v``: the robot it draws and the version of the drawing it has.
    """

    def __init__(self, ws: WebSocket):
        self.ws = ws
        self.lock = asyncio.Lock()
        self.v: int | None = None   # None: it has had no state yet
        self.queue: list | None = None
        self.allocator: str | None = None
        self.watch: int | None = None
        self.scene_v = 0

    async def send(self, text: str) -> None:
        async with self.lock:
            await self.ws.send_text(text)


def _error(message: str, **kw) -> dict:
    return {"type": "error", **kw, "message": message}


def _state_message(state: ConsoleState, client: _Client) -> dict | None:
    """What ``client`` has not seen of the state (None: nothing); a first message is the full state."""
    snap = state.snapshot(client.v)
    if not (snap["full"] or snap["robots"] or "reports" in snap or snap["queue"] != client.queue
            or snap["allocator"] != client.allocator):
        client.v = snap["version"]
        return None
    client.v, client.queue, client.allocator = snap["version"], snap["queue"], snap["allocator"]
    snap["robots"] = [{k: v for k, v in r.items() if v is not None} for r in snap["robots"]]   # absent = null
    return snap


def _scene_message(state: ConsoleState, client: _Client) -> dict | None:
    """The drawing of the robot ``client`` watches, if it changed since the one it has."""
    if client.watch is None:
        return None
    msg = state.scene(client.watch, client.scene_v)
    if msg is not None:
        client.scene_v = msg["version"]
    return msg


def handle(state: ConsoleState, text: str, client: _Client | None = None) -> dict | None:
    """Answer one message from a page: an action ("accepted" or "error"), or a watch (the robot's
    drawing, or None when it has none yet; ``client`` remembers what it watches)."""
    if len(text) > MAX_MESSAGE:
        return _error(f"message too large ({len(text)} characters; at most {MAX_MESSAGE})")
    if _too_deep(text, MAX_DEPTH):
        return _error(f"message nested too deeply (at most {MAX_DEPTH} levels of JSON arrays/objects)")
    try:
        msg = json.loads(text)
    except (ValueError, RecursionError):
        return _error("malformed message (not JSON)")
    if isinstance(msg, dict) and msg.get("type") == "watch" and client is not None:
        robot = msg.get("robot")
        if robot is not None and (isinstance(robot, bool) or not isinstance(robot, int)):
            return _error(f"watch: expected an integer robot id or null, got {_short(robot)}")
        client.watch, client.scene_v = robot, 0
        return _scene_message(state, client)
    if not isinstance(msg, dict) or msg.get("type") != "action":
        return {"type": "error", "message": "unknown message; expected an action (or a watch)"}
    robot = msg.get("robot")
    try:
        action, text = state.submit(robot, msg.get("request"), msg.get("object"), msg.get("x"), msg.get("y"))
    except ActionError as e:
        return {"type": "error", "robot": robot, "message": str(e)}
    return {"type": "accepted", "robot": robot, "action": action.to_json(), "message": f"robot {robot}: {text}"}


def create_app(state: ConsoleState, token: str | None = None, host: str = "127.0.0.1",
               port: int | None = None) -> FastAPI:
    """The app serving ``state``; ``token`` (if any) is required on ``/`` and ``/ws``.

    ``host``/``port``: where it listens, for the ``Origin`` check (`origin_allowed`).
    """
    clients: set[_Client] = set()
    dirty = asyncio.Event()

    def authorised(params) -> bool:
        return token is None or hmac.compare_digest(str(params.get("token", "")).encode(), token.encode())

    async def push(c: _Client) -> None:
        for msg in (_state_message(state, c), _scene_message(state, c)):
            if msg is not None:
                await c.send(json.dumps(msg, separators=(",", ":")))

    async def broadcast() -> None:
        """Each page what changed for it, at most once every MIN_INTERVAL_S."""
        while True:
            await dirty.wait()
            dirty.clear()
            state.acknowledge()
            targets = list(clients)
            results = await asyncio.gather(*(push(c) for c in targets), return_exceptions=True)
            for c, res in zip(targets, results):
                if isinstance(res, Exception):
                    clients.discard(c)
            await asyncio.sleep(MIN_INTERVAL_S)

    @contextlib.asynccontextmanager
    async def lifespan(app):
        loop = asyncio.get_running_loop()
        state.set_listener(lambda: loop.call_soon_threadsafe(dirty.set))
        task = asyncio.create_task(broadcast())
        try:
            yield
        finally:
            state.set_listener(None)
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    app = FastAPI(lifespan=lifespan, openapi_url=None, docs_url=None, redoc_url=None)

    @app.get("/", include_in_schema=False)
    async def page(request: Request) -> Response:
        if not authorised(request.query_params):
            return PlainTextResponse("403 Forbidden: this console needs ?token=…", status_code=403)
        return FileResponse(STATIC / "index.html", headers=NO_CACHE)

    @app.websocket("/ws")
    async def socket(ws: WebSocket) -> None:
        origin = ws.headers.get("origin")
        if not origin_allowed(origin, ws.headers.get("host"), host, port):
            log.warning("refused a websocket from origin %r (not this console's page)", origin)
            await ws.close(code=1008)  # before accept: the handshake is refused with HTTP 403
            return
        if not authorised(ws.query_params):
            await ws.close(code=1008)
            return
        await ws.accept()
        client = _Client(ws)
        first = _state_message(state, client)   # the full state; later messages are what changed after it
        clients.add(client)
        try:
            await client.send(json.dumps(first, separators=(",", ":")))
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    break
                text = msg.get("text")
                if text is None:
                    reply = _error("binary frames are not accepted; send the action as JSON text")
                else:
                    try:
                        reply = handle(state, text, client)
                    except Exception as e:  # a bug here must not drop the page's connection
                        log.exception("console: error handling a message")
                        reply = _error(f"internal error handling the message ({type(e).__name__}); see the server log")
                if reply is not None:
                    await client.send(json.dumps(reply, separators=(",", ":")))
        except WebSocketDisconnect:
            pass
        finally:
            clients.discard(client)

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    return app


__all__ = ["HARD_MAX_MESSAGE", "MAX_DEPTH", "MAX_MESSAGE", "MIN_INTERVAL_S", "STATIC", "create_app", "handle", "origin_allowed"]
