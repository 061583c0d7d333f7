"""``QuickGzip`` (api/compression.py) sends what Starlette's ``GZipMiddleware`` at level 1 sends.

The app's per-request gzip is a lean copy of Starlette's middleware (no ``Headers`` objects per
request); the reference is Starlette's own middleware at the same level and minimum size, fed
the same responses: the messages each passes on (status, headers in order, bodies) must be
equal, for short and long bodies, with and without ``Accept-Encoding: gzip``, a response with its
own encoding, an excluded type, a 206, a ``Vary`` header already set, a streamed body and one
long enough to be compressed in a worker thread.
"""

from __future__ import annotations

import gzip
import json
import zlib
from concurrent.futures import ThreadPoolExecutor

import anyio
import pytest
from starlette.middleware.gzip import GZipMiddleware

from lagrangelab.api.compression import GZIP_MIN_BYTES, QuickGzip

LONG = json.dumps({"t": [k * 0.01 for k in range(3000)]}).encode()


def _app(status: int, headers: list[tuple[bytes, bytes]], chunks: list[bytes]):
    async def app(scope, receive, send):
        await send({"type": "http.response.start", "status": status, "headers": list(headers)})
        for i, chunk in enumerate(chunks):
            await send({"type": "http.response.body", "body": chunk, "more_body": i < len(chunks) - 1})
    return app


def _through(middleware, app, accept: bytes | None) -> list[dict]:
    sent: list[dict] = []

    async def receive():
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message):
        sent.append({k: (list(v) if k == "headers" else v) for k, v in message.items()})

    headers = [(b"host", b"testserver")] + ([(b"accept-encoding", accept)] if accept is not None else [])
    scope = {"type": "http", "method": "GET", "path": "/", "headers": headers}
    with ThreadPoolExecutor(1) as pool:  # (the suite may run an event loop in this thread)
        pool.submit(anyio.run, middleware(app), scope, receive, send).result()
    return sent


def _json(body: bytes, *extra: tuple[bytes, bytes]) -> list[tuple[bytes, bytes]]:
    return [(b"content-length", str(len(body)).encode()), (b"content-type", b"application/json"), *extra]


CASES = {
    "short": (200, _json(b'{"a":1}'), [b'{"a":1}']),
    "long": (200, _json(LONG), [LONG]),
    "just long enough": (200, _json(LONG[:GZIP_MIN_BYTES]), [LONG[:GZIP_MIN_BYTES]]),
    "own encoding": (200, _json(gzip.compress(LONG), (b"content-encoding", b"gzip")), [gzip.compress(LONG)]),
    "event stream": (200, [(b"content-type", b"text/event-stream")], [b"data: 1\n\n" * 200, b"data: 2\n\n" * 200, b""]),
    "image": (200, [(b"content-type", b"image/png"), (b"content-length", str(len(LONG)).encode())], [LONG]),
    "partial": (206, _json(LONG), [LONG]),
    "vary already": (200, _json(LONG, (b"vary", b"Cookie")), [LONG]),
    "streamed": (200, [(b"content-type", b"text/csv")], [LONG[:5000], LONG[5000:], b""]),
    "in a thread": (200, _json(LONG * 50), [LONG * 50]),
}


@pytest.mark.parametrize("accept", [b"gzip, deflate", b"br", None])
@pytest.mark.parametrize("case", sorted(CASES))
def test_quick_gzip_sends_what_starlettes_middleware_sends(case: str, accept: bytes | None) -> None:
    app = _app(*CASES[case])
    ours = _through(QuickGzip, app, accept)
    theirs = _through(lambda a: GZipMiddleware(a, minimum_size=GZIP_MIN_BYTES, compresslevel=1), app, accept)
    assert ours == theirs


def test_a_long_answer_decodes_to_the_answer() -> None:
    sent = _through(QuickGzip, _app(*CASES["long"]), b"gzip")
    headers = dict(sent[0]["headers"])
    assert headers[b"content-encoding"] == b"gzip" and headers[b"vary"] == b"Accept-Encoding"
    assert int(headers[b"content-length"]) == len(sent[1]["body"]) < len(LONG) / 2
    assert zlib.decompress(sent[1]["body"], 16 + zlib.MAX_WBITS) == LONG
