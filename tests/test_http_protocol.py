"""Each response leaves in one write (api/http_protocol.py): the same bytes, cut once."""

from __future__ import annotations

import asyncio
import json
import socket

import httpx

from lagrangelab.api.app import create_app
from lagrangelab.api.http_protocol import CoalescedWrites
from lagrangelab.app.config import Settings
from live_server import serve


class FakeTransport:
    def __init__(self) -> None:
        self.writes: list[bytes] = []
        self.closed = False
        self.eof = False

    def write(self, data: bytes) -> None:
        assert not self.closed, "written after close"
        self.writes.append(data)

    def is_closing(self) -> bool:
        return self.closed

    def close(self) -> None:
        self.closed = True

    def write_eof(self) -> None:
        self.eof = True

    def get_write_buffer_size(self) -> int:
        return 0

    def get_extra_info(self, name: str, default: object = None) -> object:
        return {"peername": ("127.0.0.1", 1)}.get(name, default)


def test_a_write_is_held_until_the_next_and_sent_with_it_in_order() -> None:
    async def run() -> FakeTransport:
        raw = FakeTransport()
        t = CoalescedWrites(raw, asyncio.get_running_loop())  # type: ignore[arg-type]
        t.write(b"HTTP/1.1 200 OK\r\n\r\n")  # a response's start: held
        t.write(b"")
        assert raw.writes == [] and t.get_write_buffer_size() == 19
        t.writelines([b"{", b"}"])  # its body: both at once, without waiting for the turn to end
        assert raw.writes == [b"HTTP/1.1 200 OK\r\n\r\n{}"] and t.get_write_buffer_size() == 0
        t.write(b"data: 1\n\n")  # a streamed chunk with nothing after it: alone, when the turn ends
        assert len(raw.writes) == 1
        await asyncio.sleep(0)
        assert raw.writes[1:] == [b"data: 1\n\n"]
        t.write(b"last")
        t.write_eof()  # sends what is held first
        assert raw.writes[2:] == [b"last"] and raw.eof
        t.write(b"bye")
        t.close()  # the same for close
        await asyncio.sleep(0)
        assert raw.writes[-1] == b"bye" and raw.closed
        assert t.get_extra_info("peername") == ("127.0.0.1", 1)  # the rest is the transport's
        return raw

    raw = asyncio.run(run())
    assert len(raw.writes) == 4


def test_a_served_response_arrives_whole_in_one_read(tmp_path) -> None:
    """Over a real socket (``serve`` uses the protocol, as ``lagrangelab serve`` does): the
    status line, the headers and the body of a JSON answer come in the first read; a second
    request on the same connection too; the answers are what the app says."""
    app = create_app(Settings(workers=0, data_dir=str(tmp_path / "data")))
    with serve(app) as port:
        with socket.create_connection(("127.0.0.1", port), timeout=20) as s:
            for _ in range(2):
                s.sendall(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
                data = _read_response(s)
                head, _, body = data.partition(b"\r\n\r\n")
                length = int(next(h.split(b":")[1] for h in head.split(b"\r\n") if h.lower().startswith(b"content-length")))
                assert len(body) == length and json.loads(body)["status"] == "ok"
                assert b"content-security-policy" in head.lower()
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60) as c:
            r = c.post("/api/simulate", json={"model": "pendulum", "q0": [0.5], "qdot0": [0.0], "t_final": 2.0, "dt": 0.01, "samples": 201})
            assert r.status_code == 200 and r.headers["content-encoding"] == "gzip" and len(r.json()["t"]) == 201
            bad = c.post("/api/simulate", content=b"{", headers={"content-type": "application/json"})
            assert bad.status_code == 422 and bad.json()["detail"]["error"] == "parse_error"


def _read_response(s: socket.socket) -> bytes:
    """The first read of the socket, which must hold the whole (small) response."""
    first = s.recv(65536)
    head, sep, body = first.partition(b"\r\n\r\n")
    assert sep, "the headers came without the body's blank line"
    length = int(next(h.split(b":")[1] for h in head.split(b"\r\n") if h.lower().startswith(b"content-length")))
    assert len(body) == length, f"the body came in another write ({len(body)} of {length} bytes with the headers)"
    return first


def test_a_websocket_upgrade_still_talks_both_ways() -> None:
    """The upgrade hands the websocket protocol the socket's own transport (the 3D scene's relay
    is a websocket): frames go both ways, and the HTTP requests of the same server still answer."""
    from starlette.applications import Starlette
    from starlette.responses import PlainTextResponse
    from starlette.routing import Route, WebSocketRoute
    from starlette.websockets import WebSocket
    from websockets.sync.client import connect

    async def echo(ws: WebSocket) -> None:
        await ws.accept()
        for _ in range(3):
            await ws.send_text("echo " + await ws.receive_text())
        await ws.close()

    app = Starlette(routes=[WebSocketRoute("/ws", echo), Route("/plain", lambda request: PlainTextResponse("x" * 2000))])
    with serve(app) as port:
        with connect(f"ws://127.0.0.1:{port}/ws", open_timeout=20) as ws:
            for k in range(3):
                ws.send(f"frame {k}")
                assert ws.recv(timeout=20) == f"echo frame {k}"
        assert httpx.get(f"http://127.0.0.1:{port}/plain", timeout=20).text == "x" * 2000
