"""The viewer's transport: a Starlette app serving the page and one WebSocket per page.

Each WebSocket connection gets its own `Session` (made by the app's session factory) and
frees it when the page closes. The session's own code answers every message
(`Session.handle`); this module only moves text: it bounds message sizes, runs the session's
work in a worker thread (so one slow planner step does not stall other pages), and, while the
session is playing, sends one ``frames`` update per `Session.advance`, at most `MAX_RATE` per
second, paced by the page's acknowledgements (`Connection`).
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
"""Most session updates per second while playing (each sent when the page keeps up)."""
MAX_IN_FLIGHT = 2
"""Most ``frames`` updates sent to a page and not yet acknowledged as drawn."""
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


class Connection:
    """One page's socket: its messages to the session, and the play loop paced by the page.

    Every ``frames`` update gets a sequence number `seq`; the page acknowledges each one it
    has drawn (``{"type": "ack", "seq": N}``). While playing, the session advances at up to
    `MAX_RATE` updates per second whatever the page does, but an update is sent only while
    fewer than `MAX_IN_FLIGHT` are unacknowledged: the others are dropped (their plot rows
    travel with the next one sent), so a slow page sees fewer, newer frames and never a
    backlog. Pacing starts with the first ``ack`` (the page sends ``seq`` 0 on opening); a
    client that never acknowledges gets every update. Replies to the page's own messages
    are sent at once. A ``pause`` stops a running advance after its current control period.
    """

    def __init__(self, websocket: WebSocket, session: Session) -> None:
        self.websocket = websocket
        self.session = session
        self.lock = asyncio.Lock()
        """Held while the session works or a reply is sent: one at a time, in order."""
        self.wake = asyncio.Event()
        self.seq = 0
        """Number of the latest ``frames`` update sent."""
        self.acked = 0
        """Number of the latest ``frames`` update the page drew."""
        self.pending = False
        """True when the session has advanced past the latest update sent."""
        self.paced = False
        """True once the page has acknowledged (sent an ``ack``)."""

    @property
    def in_flight(self) -> int:
        """``frames`` updates sent and not yet drawn by the page."""
        return self.seq - self.acked

    async def send(self, replies: list[dict[str, Any]]) -> None:
        """Send replies in order, numbering ``frames`` updates (hold `lock`)."""
        for reply in replies:
            if reply.get("type") == "frames":
                self.seq += 1
                reply["seq"] = self.seq
                if not reply["seek"]:
                    self.pending = False
            await self.websocket.send_text(encode(reply))

    async def send_newest(self) -> None:
        """Send the session's newest state if it is newer than the page's (hold `lock`)."""
        if self.pending and (not self.paced or self.in_flight < MAX_IN_FLIGHT):
            await self.send([self.session.frames_message()])

    async def play(self) -> None:
        """While the session plays: advance, send when the page keeps up, at most
        `MAX_RATE` times a second."""
        loop = asyncio.get_running_loop()
        while True:
            await self.wake.wait()
            started = loop.time()
            async with self.lock:
                if not self.session.playing:
                    self.wake.clear()
                    continue
                await asyncio.to_thread(self.session.advance_lanes)
                self.pending = True
                await self.send_newest()
            await asyncio.sleep(max(0.0, 1.0 / MAX_RATE - (loop.time() - started)))

    def _ack(self, message: Any) -> bool:
        """Read an ``ack`` (True), or leave a message that is none to the session."""
        if not isinstance(message, dict) or message.get("type") != "ack":
            return False
        seq = message.get("seq")
        if isinstance(seq, bool) or not isinstance(seq, int):
            return False  # the session answers with the error
        self.acked = max(self.acked, min(seq, self.seq))
        self.paced = True
        return True

    async def receive(self) -> None:
        """Answer the page's messages until it closes."""
        while True:
            try:
                text = await _incoming(self.websocket)
            except ValueError as error:
                async with self.lock:
                    await self.send([{"type": "error", "message": str(error)}])
                continue
            if text is None:
                return
            try:
                message: Any = json.loads(text)
            except ValueError:
                message = text  # the session replies with the error
            if self._ack(message):
                async with self.lock:
                    await self.send_newest()
                continue
            if isinstance(message, dict) and message.get("type") == "pause":
                self.session.interrupt()
            async with self.lock:
                replies = await asyncio.to_thread(self.session.handle, message)
                await self.send(replies)
            if self.session.playing:
                self.wake.set()

    async def run(self) -> None:
        """Serve the page until it closes, then free the session."""
        player = asyncio.create_task(self.play())
        try:
            await self.receive()
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            player.cancel()
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError):
                await player
            async with self.lock:
                await asyncio.to_thread(self.session.close)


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
        try:
            await Connection(websocket, session).run()
        finally:
            sessions.pop(key, None)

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
