"""The viewer's transport: a Starlette app serving the page and one WebSocket per page.

Each WebSocket connection gets its own `Session` (made by the app's session factory) and
frees it when the page closes. The session's own code answers every message
(`Session.handle`); this module only moves text: it bounds message sizes, runs the session's
work in a worker thread (so one slow planner step does not stall other pages), and, while the
session is playing, sends one ``frames`` update per `Session.advance`, at most `MAX_RATE` per
second.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import sys
import threading
from collections.abc import Callable, Collection, Iterable
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.responses import FileResponse, JSONResponse
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from training.viewer.guard import HostGuard, allowed_hosts
from training.viewer.session import Session

STATIC = Path(__file__).parent / "static"
MAX_RATE = 60.0
"""Most ``frames`` updates per second sent to one page while playing."""
MAX_MESSAGE = 256 * 1024
"""Longest message accepted from a page [characters]; a longer one gets an `error` reply."""
MAX_FRAME = 16 * MAX_MESSAGE
"""Longest WebSocket message the transport reads [bytes]; a longer one closes the socket
(1009), as the transport cannot skip it unread."""
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def _finite(value: Any) -> Any:
    """`value` with every NaN or infinity replaced by None (JSON has neither)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def encode(reply: dict[str, Any]) -> str:
    """A reply as JSON text the page can parse."""
    try:
        return json.dumps(reply, allow_nan=False, separators=(",", ":"))
    except ValueError:
        return json.dumps(_finite(reply), allow_nan=False, separators=(",", ":"))


def _same_origin(websocket: WebSocket) -> bool:
    """True when the page that opened the socket was served by this server (or sent no
    Origin, as a non-browser client); the `Host` itself is checked by `HostGuard`."""
    origin = websocket.headers.get("origin")
    if origin is None:
        return True
    return urlsplit(origin).netloc.lower() == websocket.headers.get("host", "").lower()


async def _incoming(websocket: WebSocket) -> str | None:
    """The next text message of the socket (None once it closed).

    Raises:
        ValueError: A binary message or one longer than `MAX_MESSAGE`, with the reply's text.
    """
    message = await websocket.receive()
    if message["type"] == "websocket.disconnect":
        return None
    if message.get("text") is None:
        raise ValueError("binary messages are not read: send JSON text")
    text = message["text"]
    if len(text) > MAX_MESSAGE:
        raise ValueError(f"message longer than {MAX_MESSAGE} characters")
    return text


def create_app(
    make_session: Callable[[], Session], hosts: Collection[str] | None = None
) -> Starlette:
    """The viewer app: ``/`` the page, ``/static`` its files, ``/ws`` a session per socket,
    ``/status`` the number of open sessions.

    Args:
        make_session: Builds a new page's session (called in a worker thread).
        hosts: The `Host` values answered (`guard.allowed_hosts`); None leaves them to
            `ViewerServer`, which sets them once it knows its port (until then, none).
    """
    sessions: dict[int, Session] = {}

    async def index(_: Any) -> FileResponse:
        return FileResponse(STATIC / "index.html")

    async def status(_: Any) -> JSONResponse:
        return JSONResponse({"sessions": len(sessions)})

    async def socket(websocket: WebSocket) -> None:
        if not _same_origin(websocket):
            await websocket.close(code=1008)
            return
        await websocket.accept()
        try:
            session = await asyncio.to_thread(make_session)
        except (ValueError, TypeError, OSError) as error:
            await websocket.send_text(encode({"type": "error", "message": str(error)}))
            await websocket.close()
            return
        key = id(session)
        sessions[key] = session
        lock = asyncio.Lock()
        wake = asyncio.Event()

        async def send(replies: list[dict[str, Any]]) -> None:
            for reply in replies:
                await websocket.send_text(encode(reply))

        async def play() -> None:
            loop = asyncio.get_running_loop()
            while True:
                await wake.wait()
                started = loop.time()
                async with lock:
                    if not session.playing:
                        wake.clear()
                        continue
                    replies = await asyncio.to_thread(session.advance)
                try:
                    await send(replies)
                except (WebSocketDisconnect, RuntimeError):
                    return  # the page is gone; the receiving side frees the session
                await asyncio.sleep(max(0.0, 1.0 / MAX_RATE - (loop.time() - started)))

        player = asyncio.create_task(play())
        try:
            while True:
                try:
                    text = await _incoming(websocket)
                except ValueError as error:
                    await send([{"type": "error", "message": str(error)}])
                    continue
                if text is None:
                    break
                async with lock:
                    replies = await asyncio.to_thread(session.handle, text)
                await send(replies)
                if session.playing:
                    wake.set()
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            player.cancel()
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError):
                await player
            async with lock:
                sessions.pop(key, None)
                await asyncio.to_thread(session.close)

    routes = [
        Route("/", index), Route("/status", status), WebSocketRoute("/ws", socket),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]  # fmt: skip
    app = Starlette(routes=routes,
                    middleware=[Middleware(HostGuard, hosts=lambda: app.state.hosts)])  # fmt: skip
    app.state.sessions = sessions
    app.state.hosts = None if hosts is None else frozenset(h.lower() for h in hosts)
    return app


def warn_if_public(host: str) -> None:
    """Warn on stderr when `host` is not a loopback address."""
    if host not in LOCAL_HOSTS:
        print(f"mrcap: warning: serving on {host}: anyone who can reach this address can use "
              "the viewer and its folder", file=sys.stderr)  # fmt: skip


class ViewerServer:
    """The app served by uvicorn in a background thread (for the command, tests and scripts).

    Args:
        app: The app of `create_app`.
        host: Address to bind; loopback unless told otherwise.
        port: Port; 0 picks a free one.
        allow: More `Host` names the app answers beside the bound address and ``localhost``
            (`guard.allowed_hosts`), when `create_app` was given none.
    """

    def __init__(self, app: Starlette, host: str = "127.0.0.1", port: int = 0,
                 allow: Iterable[str] = ()) -> None:  # fmt: skip
        import uvicorn

        config = uvicorn.Config(app, host=host, port=port, log_level="warning",
                                ws="websockets-sansio", ws_max_size=MAX_FRAME,
                                lifespan="off")  # fmt: skip
        self.server = uvicorn.Server(config)
        self.app = app
        self.allow = tuple(allow)
        self.host = host
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def start(self, timeout: float = 30.0) -> ViewerServer:
        """Start serving; returns once the socket listens (or raises after `timeout` s)."""
        self.thread.start()
        ready = threading.Event()
        for _ in range(int(timeout / 0.05)):
            if self.server.started:
                ready.set()
                break
            if not self.thread.is_alive():
                break
            ready.wait(0.05)
        if not ready.is_set():
            raise OSError(f"the viewer server did not start on {self.host}")
        if self.app.state.hosts is None:
            self.app.state.hosts = allowed_hosts(self.host, self.port, self.allow)
        return self

    @property
    def port(self) -> int:
        """The port it listens on."""
        return self.server.servers[0].sockets[0].getsockname()[1]

    @property
    def url(self) -> str:
        """The page's address."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def stop(self) -> None:
        """Stop serving and wait for the thread (at most 10 s)."""
        self.server.should_exit = True
        self.thread.join(timeout=10.0)


__all__ = [
    "MAX_FRAME",
    "MAX_MESSAGE",
    "MAX_RATE",
    "STATIC",
    "ViewerServer",
    "create_app",
    "encode",
    "warn_if_public",
]
