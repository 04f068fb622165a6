"""The viewer's transport: one session per socket, hostile messages answered, sessions freed."""

from __future__ import annotations

import json
import time

import pytest

pytest.importorskip("starlette", reason="the viewer needs its extra: pip install -e '.[viewer]'")
pytest.importorskip("httpx", reason="the viewer tests need httpx: pip install -e '.[viewer]'")

from starlette.testclient import TestClient  # noqa: E402

from mrcap_env.scenario.presets import make_scenario  # noqa: E402
from training.cli.main import main  # noqa: E402
from training.viewer.server import MAX_MESSAGE, create_app, encode  # noqa: E402
from training.viewer.session import Session  # noqa: E402


@pytest.fixture
def client(tmp_path):
    scenario = make_scenario("exp2", planner={"N": 6, "Ts": 4.0})
    app = create_app(lambda: Session(scenario, tmp_path), hosts={"testserver"})
    with TestClient(app) as c:
        yield c


def _until(ws, kind: str, limit: int = 50) -> dict:
    for _ in range(limit):
        reply = json.loads(ws.receive_text())
        if reply["type"] == kind:
            return reply
    raise AssertionError(f"no {kind!r} reply in {limit} messages")


def test_the_page_and_its_files_are_served(client) -> None:
    page = client.get("/")
    assert page.status_code == 200 and "viewer.js" in page.text
    assert client.get("/static/viewer.js").status_code == 200
    assert client.get("/static/../session.py").status_code == 404


def test_hostile_messages_get_errors_and_the_session_lives_on(client, tmp_path) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.send_text(json.dumps({"type": "hello"}))
        assert _until(ws, "scene")["name"] == "exp2"
        for text in ("", "null", "{]", '{"type": 5}', "x" * (MAX_MESSAGE + 1),
                     json.dumps({"type": "replay", "name": "../../etc/passwd"}),
                     json.dumps({"type": "save", "name": "/tmp/evil.yaml"}),
                     json.dumps({"type": "edit", "obstacles": [[0, 0, 0.1]] * 1000}),
                     json.dumps({"type": "step", "count": "all"})):  # fmt: skip
            ws.send_text(text)
            reply = _until(ws, "error")
            assert reply["message"] and "\n" not in reply["message"]
        ws.send_text(json.dumps({"type": "step", "count": 2}))
        assert _until(ws, "frames")["lanes"][0]["frame"]["i"] == 2
    assert list(tmp_path.iterdir()) == []


def test_each_page_gets_its_own_session_and_closing_frees_it(client) -> None:
    with client.websocket_connect("/ws") as a, client.websocket_connect("/ws") as b:
        a.send_text(json.dumps({"type": "step", "count": 3}))
        b.send_text(json.dumps({"type": "step", "count": 1}))
        assert _until(a, "frames")["lanes"][0]["frame"]["i"] == 3
        assert _until(b, "frames")["lanes"][0]["frame"]["i"] == 1
        assert client.get("/status").json() == {"sessions": 2}
    for _ in range(200):  # the server frees a session once it sees the socket close
        if client.get("/status").json()["sessions"] == 0:
            break
    assert client.get("/status").json() == {"sessions": 0}


def test_play_streams_updates_until_the_goal(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.send_text(json.dumps({"type": "speed", "value": 50}))
        ws.send_text(json.dumps({"type": "play"}))
        for _ in range(2000):
            reply = _until(ws, "frames")
            if not reply["playing"] and reply["lanes"][0]["frame"]["status"] != "running":
                break
        assert reply["lanes"][0]["frame"]["status"] == "success"


def test_a_page_from_another_site_is_refused(client) -> None:
    with pytest.raises(Exception):  # noqa: B017  (the handshake is closed with 1008)
        with client.websocket_connect("/ws", headers={"origin": "http://evil.example"}) as ws:
            ws.receive_text()


def test_replies_are_strict_json() -> None:
    assert json.loads(encode({"a": float("nan"), "b": [float("inf"), 1.0]})) == {
        "a": None, "b": [None, 1.0]}  # fmt: skip


def test_view_refuses_a_bad_source_in_one_line(capsys) -> None:
    assert main(["view", "no-such-scenario.yaml", "--port", "0"]) == 2
    assert "no-such-scenario.yaml" in capsys.readouterr().err
    assert main(["view", "exp2", "--policy", "nope", "--port", "0"]) == 2
    assert "unknown policy 'nope'" in capsys.readouterr().err
    assert main(["view", "exp2", "--policy", "bc:/etc", "--port", "0"]) == 2
    assert "outside the folder" in capsys.readouterr().err


def test_view_serves_on_loopback_and_prints_its_url(tmp_path) -> None:
    """`mrcap view` in its own process: the URL it prints answers; other hosts warn."""
    import subprocess
    import sys
    import urllib.request
    from pathlib import Path

    from training.viewer.server import warn_if_public

    root = Path(__file__).resolve().parents[3]
    command = [sys.executable, "-m", "training.cli.main", "view", "exp2", "--port", "0",
               "--folder", str(tmp_path)]  # fmt: skip
    process = subprocess.Popen(command, cwd=root, stdout=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()
        assert line.startswith("mrcap view: http://127.0.0.1:"), line
        url = line.split()[2]
        with urllib.request.urlopen(f"{url}status", timeout=30) as response:
            assert json.loads(response.read()) == {"sessions": 0}
    finally:
        process.terminate()
        process.wait(timeout=30)
    import io
    from contextlib import redirect_stderr

    err = io.StringIO()
    with redirect_stderr(err):
        warn_if_public("127.0.0.1")
        warn_if_public("0.0.0.0")
    assert err.getvalue().count("warning") == 1 and "0.0.0.0" in err.getvalue()


# --------------------------------------------------------------------------- hostile input


REBIND = "rebind.example:8765"
"""A name a DNS-rebinding page would send as `Host` (and `Origin`)."""


def test_a_foreign_host_is_refused_over_http_and_websocket(client, tmp_path) -> None:
    assert client.get("/", headers={"host": REBIND}).status_code == 403
    assert client.get("/status", headers={"host": REBIND}).status_code == 403
    with pytest.raises(Exception):  # noqa: B017  (the handshake is refused)
        headers = {"host": REBIND, "origin": f"http://{REBIND}"}
        with client.websocket_connect("/ws", headers=headers) as ws:
            ws.send_text(json.dumps({"type": "save", "name": "pwned.yaml"}))
            ws.receive_text()
    assert list(tmp_path.iterdir()) == []
    assert client.get("/").status_code == 200  # the allowed host still is


def test_binary_and_oversized_messages_get_errors_and_the_session_lives_on(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.send_bytes(b"\x00\x01binary")
        assert "binary" in _until(ws, "error")["message"]
        ws.send_text(json.dumps({"type": "files", "pad": "x" * (MAX_MESSAGE + 10)}))
        assert "longer than" in _until(ws, "error")["message"]
        ws.send_text(json.dumps({"type": "step", "count": 2}))
        assert _until(ws, "frames")["lanes"][0]["frame"]["i"] == 2


@pytest.fixture
def served(tmp_path):
    """The app served by uvicorn on a free loopback port (the real transport)."""
    from training.viewer.server import ViewerServer

    scenario = make_scenario("exp2", planner={"N": 6, "Ts": 4.0})
    server = ViewerServer(create_app(lambda: Session(scenario, tmp_path))).start()
    yield server
    server.stop()


def _handshake(port: int, host: str) -> int:
    """The HTTP status of a WebSocket handshake sent with `host` as Host and Origin."""
    import http.client

    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    connection.putrequest("GET", "/ws", skip_host=True)
    for key, value in (("Host", host), ("Origin", f"http://{host}"), ("Upgrade", "websocket"),
                       ("Connection", "Upgrade"), ("Sec-WebSocket-Version", "13"),
                       ("Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ==")):  # fmt: skip
        connection.putheader(key, value)
    connection.endheaders()
    status = connection.getresponse().status
    connection.close()
    return status


def _get(port: int, host: str) -> int:
    import http.client

    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    connection.request("GET", "/status", headers={"Host": host})
    status = connection.getresponse().status
    connection.close()
    return status


def test_the_served_viewer_answers_only_its_own_host_names(served) -> None:
    port = served.port
    assert _get(port, f"127.0.0.1:{port}") == 200
    assert _get(port, f"localhost:{port}") == 200
    assert _get(port, f"LOCALHOST:{port}") == 200
    for host in (REBIND, f"rebind.example:{port}", f"127.0.0.1:{port + 1}", "127.0.0.1", ""):
        assert _get(port, host) == 403, host
    assert _handshake(port, f"localhost:{port}") == 101
    assert _handshake(port, f"rebind.example:{port}") == 403


def test_the_served_socket_answers_binary_and_oversized_frames(served) -> None:
    import asyncio

    import websockets

    async def talk() -> list[dict]:
        replies = []
        async with websockets.connect(f"ws://127.0.0.1:{served.port}/ws", max_size=None) as ws:
            for frame in (b"\x00" * 10, "x" * 200_000, "x" * (MAX_MESSAGE + 1),
                          json.dumps({"type": "step", "count": 1})):  # fmt: skip
                await ws.send(frame)
                replies.append(json.loads(await asyncio.wait_for(ws.recv(), 30)))
        return replies

    binary, big, oversized, step = asyncio.run(talk())
    assert binary["type"] == "error" and "binary" in binary["message"]
    assert big["type"] == "error" and big["message"] == "not a JSON message"
    assert oversized["type"] == "error" and "longer than" in oversized["message"]
    assert step["type"] == "frames" and step["lanes"][0]["frame"]["i"] == 1


def test_allowed_hosts_name_the_bound_address_localhost_and_the_extra_names() -> None:
    from training.viewer.guard import allowed_hosts

    assert allowed_hosts("127.0.0.1", 8765) == {"127.0.0.1:8765", "localhost:8765"}
    assert allowed_hosts("::1", 9000) == {"[::1]:9000", "localhost:9000"}
    wide = allowed_hosts("0.0.0.0", 8765, ["Box.lan", "10.0.0.5:8765"])
    assert wide == {"127.0.0.1:8765", "[::1]:8765", "localhost:8765", "box.lan:8765",
                    "10.0.0.5:8765"}  # fmt: skip
    assert "localhost" in allowed_hosts("127.0.0.1", 80)


@pytest.mark.parametrize("port", ["-1", "70000", "http"])
def test_view_refuses_a_bad_port_in_one_line(port, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["view", "exp2", "--port", port])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "--port" in err and "Error" not in err.replace("error:", "")


# --------------------------------------------------------------------------- pacing


def test_updates_wait_for_the_pages_acks_and_no_row_is_lost(client) -> None:
    """At most MAX_IN_FLIGHT updates wait undrawn; the rows of dropped ones travel with the
    next one sent, so the page still plots every control period once."""
    from training.viewer.server import MAX_IN_FLIGHT

    with client.websocket_connect("/ws") as ws:
        ws.send_text(json.dumps({"type": "ack", "seq": 0}))  # this client is paced
        ws.send_text(json.dumps({"type": "hello"}))
        hello = _until(ws, "frames")
        assert hello["history"] and len(hello["lanes"][0]["rows"]) == 1
        ws.send_text(json.dumps({"type": "ack", "seq": hello["seq"]}))
        ws.send_text(json.dumps({"type": "play"}))
        updates = [_until(ws, "frames") for _ in range(MAX_IN_FLIGHT)]  # the reply, then the
        time.sleep(0.5)  # updates the page may leave undrawn; the session plays on unsent
        ws.send_text(json.dumps({"type": "pause"}))
        paused = _until(ws, "frames")
        assert not paused["playing"]
        rows = [r for m in [hello, *updates, paused] for r in m["lanes"][0]["rows"]]
        assert paused["seq"] == updates[-1]["seq"] + 1 == 2 + MAX_IN_FLIGHT
        t = [row[0] for row in rows]
        assert t == sorted(t) and len(t) == len(set(t)) == paused["lanes"][0]["count"]
        assert len(t) > 3 + MAX_IN_FLIGHT  # it advanced while the page did not ack
        ws.send_text(json.dumps({"type": "play"}))
        first = _until(ws, "frames")
        ws.send_text(json.dumps({"type": "ack", "seq": first["seq"] + 5}))  # beyond: clamped
        more = [_until(ws, "frames") for _ in range(MAX_IN_FLIGHT)]
        assert [m["seq"] for m in more] == list(range(first["seq"] + 1, first["seq"] + 3))
        ws.send_text(json.dumps({"type": "ack", "seq": "x"}))
        assert "seq" in _until(ws, "error")["message"]
