"""The console's web app (FastAPI): the page, its static files and one websocket.

Routes: ``/`` the page, ``/static/…`` its script and style (code only, no
state), ``/ws`` the websocket. With a token, ``/`` and ``/ws`` need
``?token=…`` and answer 403 otherwise. Over the websocket the server sends
``{"type": "state", …}`` (`ConsoleState.snapshot`) on connect and after every
change, to every page; a page sends ``{"type": "action", "robot", "request",
"object", "x", "y"}`` and gets back ``{"type": "accepted", …}`` or
``{"type": "error", "message"}`` (the `validate_action` message).
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import logging
from pathlib import Path

from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, PlainTextResponse, Response
from fastapi.staticfiles import StaticFiles

from ..optim.subgoal import ActionError
from .state import ConsoleState

STATIC = Path(__file__).parent / "static"
NO_CACHE = {"Cache-Control": "no-store"}
log = logging.getLogger(__name__)


class _Client:
    """One connected page; sends are serialised so replies and broadcasts never interleave."""

    def __init__(self, ws: WebSocket):
        self.ws = ws
        self.lock = asyncio.Lock()

    async def send(self, text: str) -> None:
        async with self.lock:
            await self.ws.send_text(text)


def handle(state: ConsoleState, text: str) -> dict:
    """Answer one message from a page (an action) with an "accepted" or "error" reply."""
    try:
        msg = json.loads(text)
    except ValueError:
        return {"type": "error", "message": "malformed message (not JSON)"}
    if not isinstance(msg, dict) or msg.get("type") != "action":
        return {"type": "error", "message": "unknown message; expected an action"}
    robot = msg.get("robot")
    try:
        action, text = state.submit(robot, msg.get("request"), msg.get("object"), msg.get("x"), msg.get("y"))
    except ActionError as e:
        return {"type": "error", "robot": robot, "message": str(e)}
    return {"type": "accepted", "robot": robot, "action": action.to_json(), "message": f"robot {robot}: {text}"}


def create_app(state: ConsoleState, token: str | None = None) -> FastAPI:
    """The app serving ``state``; ``token`` (if any) is required on ``/`` and ``/ws``."""
    clients: set[_Client] = set()
    dirty = asyncio.Event()

    def authorised(params) -> bool:
        return token is None or hmac.compare_digest(str(params.get("token", "")).encode(), token.encode())

    async def broadcast() -> None:
        while True:
            await dirty.wait()
            dirty.clear()
            text = json.dumps(state.snapshot())
            targets = list(clients)
            results = await asyncio.gather(*(c.send(text) for c in targets), return_exceptions=True)
            for c, res in zip(targets, results):
                if isinstance(res, Exception):
                    clients.discard(c)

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
        if not authorised(ws.query_params):
            await ws.close(code=1008)  # before accept: the handshake is refused with HTTP 403
            return
        await ws.accept()
        client = _Client(ws)
        clients.add(client)
        try:
            await client.send(json.dumps(state.snapshot()))
            while True:
                reply = handle(state, await ws.receive_text())
                await client.send(json.dumps(reply))
        except WebSocketDisconnect:
            pass
        finally:
            clients.discard(client)

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    return app


__all__ = ["STATIC", "create_app", "handle"]
