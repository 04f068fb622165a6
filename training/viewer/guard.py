"""Which requests reach the viewer: an allowlist of `Host` values, checked on every request.

A page on another site cannot read the viewer's answers, but with DNS rebinding its own name
can come to point at 127.0.0.1: the browser then sends the viewer that name as `Host` (and as
the WebSocket's `Origin`), so the same-origin check alone lets it in. The viewer therefore
answers only requests whose `Host` is one it serves under: the bound address and
``localhost`` with the port, and any name given with ``--allow-host``. Others get 403 (HTTP)
or a refused handshake (WebSocket).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterable
from typing import Any

from starlette.responses import PlainTextResponse

WILDCARDS = ("0.0.0.0", "::", "")
"""Bind addresses that mean every interface."""


def _bracketed(name: str) -> str:
    return f"[{name}]" if ":" in name and not name.startswith("[") else name


def allowed_hosts(host: str, port: int, extra: Iterable[str] = ()) -> frozenset[str]:
    """The `Host` header values the viewer bound to `host`:`port` answers.

    Args:
        host: The bound address (or name) of ``--host``.
        port: The port it listens on.
        extra: More names (``--allow-host``), each with or without a port; without one it
            gets `port`.

    Returns:
        Lower-case ``name:port`` values (and the bare name when `port` is 80, which
        browsers leave out). A wildcard bind (``0.0.0.0``, ``::``) adds the loopback
        addresses, not the machine's other names: name those with `extra`.
    """
    names = {host, "localhost"}
    if host in WILDCARDS:
        names |= {"127.0.0.1", "::1"}
        names.discard(host)
    out = set()
    for name in names:
        out.add(f"{_bracketed(name)}:{port}")
        if port == 80:
            out.add(_bracketed(name))
    for name in extra:
        name = name.strip()
        has_port = name.rsplit(":", 1)[-1].isdigit() and (
            name.startswith("[") or name.count(":") == 1
        )
        out.add(name if has_port else f"{_bracketed(name)}:{port}")
    return frozenset(n.lower() for n in out)


def request_host(scope: dict[str, Any]) -> str:
    """The lower-case `Host` header of an ASGI request (empty when it has none)."""
    for key, value in scope.get("headers", ()):
        if key == b"host":
            return value.decode("latin-1").strip().lower()
    return ""


class HostGuard:
    """ASGI middleware: only requests whose `Host` is in `hosts()` reach the app.

    Args:
        app: The ASGI app guarded.
        hosts: The allowed `Host` values, read on each request (the server sets them once
            it knows its port); None or empty refuses every request.
    """

    def __init__(self, app: Any, hosts: Callable[[], Collection[str] | None]) -> None:
        self.app = app
        self.hosts = hosts

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] in ("http", "websocket"):
            allowed = self.hosts() or ()
            host = request_host(scope)
            if host not in allowed:
                if scope["type"] == "http":
                    response = PlainTextResponse(f"host {host!r} is not served here", 403)
                    await response(scope, receive, send)
                else:  # closing before accepting refuses the handshake (HTTP 403)
                    await send({"type": "websocket.close", "code": 1008})
                return
        await self.app(scope, receive, send)


__all__ = ["HostGuard", "allowed_hosts", "request_host"]
