"""`ConsoleOperator`: a person answering help requests in a browser.

It implements the `Operator` protocol (``simulated = False``) on top of a
uvicorn server that runs in its own thread and event loop, so ``await ask()``
works from any loop or thread: the request is registered in a thread-safe
`ConsoleState`, every page is told, and the coroutine resolves when a page
sends an action that passes `validate_action`.
"""

from __future__ import annotations

import asyncio
import ipaddress
import logging
import threading
import time
from urllib.parse import quote

import uvicorn

from ..human.operator import Answer, HelpRequest
from ..optim.subgoal import HighLevelAction
from ..scene.spec import Scene
from .server import HARD_MAX_MESSAGE, create_app
from .state import ConsoleState

log = logging.getLogger(__name__)


def is_loopback(host: str) -> bool:
    """True for "localhost" and loopback addresses (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _listen(host: str, port: int):
    """A listening TCP socket on (host, port); raises OSError with the reason (uvicorn's own bind exits the process)."""
    import socket

    family = socket.AF_INET6 if ":" in host.strip("[]") else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host.strip("[]"), port))
        sock.listen(128)
    except OSError:
        sock.close()
        raise
    sock.set_inheritable(True)
    return sock


class ConsoleOperator:
    """The browser console as an `Operator`. ``port=0`` picks a free port.

    A non-loopback ``host`` needs a ``token``; with a token the page and the
    websocket want ``?token=…`` (`url` includes it). ``allocator`` orders the
    page's queue of requests (default first come, first served; see
    `ConsoleState`); the person answers its head first.
    """

    simulated = False

    def __init__(self, host: str = "127.0.0.1", port: int = 8000, token: str | None = None, allocator=None):
        if token is not None and (not isinstance(token, str) or not token):
            raise ValueError("token: expected a non-empty string")
        if not is_loopback(host) and token is None:
            raise ValueError(f"host {host!r} is not a loopback address: pass a token so strangers cannot steer robots")
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(f"port: expected 0 … 65535, got {port!r}")
        self.host, self.port, self.token = host, port, token
        self.state = ConsoleState() if allocator is None else ConsoleState(allocator=allocator)
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None

    # -- lifecycle -----------------------------------------------------------
    @property
    def serving(self) -> bool:
        return self._server is not None and self._server.started and not self._server.should_exit

    @property
    def url(self) -> str:
        """Address of the page (with the token); the port is the bound one after `start`."""
        host = {"0.0.0.0": "127.0.0.1", "::": "::1"}.get(self.host, self.host)
        if ":" in host:
            host = f"[{host.strip('[]')}]"
        query = f"?token={quote(self.token, safe='')}" if self.token else ""
        return f"http://{host}:{self.port}/{query}"

    def start(self, timeout: float = 10.0) -> "ConsoleOperator":
        """Serve in a background thread; returns once the server accepts connections."""
        if self._thread is not None:
            raise RuntimeError("console already started")
        config = uvicorn.Config(None, host=self.host, port=self.port, log_level="warning",
                                timeout_graceful_shutdown=2, ws_max_size=HARD_MAX_MESSAGE)
        sock = _listen(self.host, self.port)   # an OSError (port in use, no such address) reaches the caller
        self.port = sock.getsockname()[1]
        # The app learns the bound port for its Origin check.
        config.app = create_app(self.state, self.token, host=self.host, port=self.port)
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, kwargs={"sockets": [sock]},
                                        name=f"rtc-console:{self.port}", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                self.stop()
                sock.close()
                raise RuntimeError(f"console server did not start on {self.host}:{self.port}")
            time.sleep(0.01)
        log.info("operator console at %s", self.url)
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Shut the server down; open `ask` calls fail with RuntimeError."""
        self.state.fail_all(RuntimeError("the operator console stopped"))
        server, thread = self._server, self._thread
        if server is None or thread is None:
            return
        server.should_exit = True
        thread.join(timeout)
        if thread.is_alive():
            server.force_exit = True
            thread.join(timeout)
        self._server = self._thread = None

    def __enter__(self) -> "ConsoleOperator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- the Operator protocol ---------------------------------------------------
    async def ask(self, request: HelpRequest) -> Answer:
        """Wait (on the caller's loop) for a valid action for ``request`` from a page; the wait is measured."""
        if not self.serving:
            raise RuntimeError("the operator console is not serving; call start() first")
        future = self.state.open_request(request)
        t0 = time.monotonic()
        try:
            action = await asyncio.wrap_future(future)
            return Answer(action, time.monotonic() - t0, "person")
        finally:
            future.cancel()  # no-op once answered; withdraws the request if the caller gave up

    def update(self, robot: int, phase: str, scene: Scene, plan=(), *, opening: float | None = None,
               order: int | None = None) -> None:
        """Show ``robot`` in ``phase`` (one of `PHASES`: "planning", "executing", "backing-off", "waiting",
        "done", "failed") with its live scene.

        ``plan`` is the current plan's (n, 2) end-effector points (m); ``opening``
        the finger opening drawn, 0 … 1 (open by default); ``order`` the order it works on.
        """
        self.state.update(robot, phase, scene, plan, opening, order)

    def progress(self, robot: int, iteration: int, cost: float, order_s: float, order: int | None = None) -> None:
        """Show ``robot``'s planner iteration count, best total cost and its order's time so far (s)."""
        self.state.progress(robot, iteration, cost, order_s, order)

    def set_allocator(self, allocator) -> None:
        """Order the queue with ``allocator([(robot, request time s, gain), …]) -> [robot, …]``."""
        self.state.set_allocator(allocator)

    def label(self, robot: int, label: str | None) -> None:
        """Name ``robot`` on the page next to its id (e.g. its scene file's name); None removes it."""
        self.state.set_label(robot, label)

    def report(self, robot: int, action: HighLevelAction, outcome: str) -> None:
        """Show on every page what became of ``action`` (e.g. "failed: o3 did not move")."""
        self.state.report(robot, action, outcome)


__all__ = ["ConsoleOperator", "is_loopback"]
