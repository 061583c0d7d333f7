"""Compressed answers: what the app sends again and again is gzipped once, the rest quickly.

Two kinds of body leave the app:

* the same bytes over and over: a cached derivation (``POST /api/derive``), the rendered course
  and lesson pages. :func:`cached_response` gzips such a body once (level 6, :data:`ONCE_LEVEL`)
  and keeps the result beside it (:class:`GzipOnce`), so the fiftieth student of a lesson costs a
  dictionary lookup instead of a compression (a two-link arm's derivation, 47 kB, took 1.1 ms to
  gzip at level 5 on every request: more than the rest of its request). The first of them waits
  for that compression: level 9 made the six-axis arm's 4.7 MB answer 180 kB in 91 ms, level 6
  makes it 195 kB in 26 ms (planar n = 5, 1.4 MB: 66 kB in 27 ms, 73 kB in 9 ms), a tenth of
  its cold derive spent on 8 % fewer bytes;
* answers made for one request (a simulation, an evaluation): :class:`QuickGzip` compresses
  them at level 1 (a 25 kB simulation: 0.28 ms and 10.1 kB, where level 5 took 0.88 ms for 9.6 kB),
  by Starlette's rules but without its middleware's per-request objects.

A response that names its ``Content-Encoding`` already passes :class:`QuickGzip` untouched.
"""

from __future__ import annotations

import gzip
import threading
import zlib
from typing import Any

from starlette.concurrency import run_in_threadpool
from starlette.middleware.gzip import DEFAULT_EXCLUDED_CONTENT_TYPES
from starlette.requests import Request
from starlette.responses import Response
from starlette.types import ASGIApp, Message, Receive, Scope, Send

__all__ = ["GZIP_MIN_BYTES", "ONCE_LEVEL", "GzipOnce", "QuickGzip", "accepts_gzip", "cached_response"]

#: bodies shorter than this are sent as they are (the gzip header and a round trip cost more)
GZIP_MIN_BYTES = 1024
#: the gzip level of the bodies compressed once (the first request waits for it: see above)
ONCE_LEVEL = 6


class GzipOnce:
    """The gzip form of bodies sent many times, made once each (at most ``limit`` kept).

    Keyed by the body itself: a cached body is the same ``bytes`` object on every request, whose
    hash Python keeps, so a hit costs a lookup."""

    def __init__(self, limit: int = 512) -> None:
        self.limit = limit
        self.compressions = 0  #: how many bodies were compressed (the tests count them)
        self._cache: dict[bytes, bytes] = {}
        self._lock = threading.Lock()

    def __call__(self, body: bytes) -> bytes:
        hit = self._cache.get(body)
        if hit is None:
            hit = gzip.compress(body, compresslevel=ONCE_LEVEL, mtime=0)
            with self._lock:
                if len(self._cache) >= self.limit:
                    self._cache.clear()
                self._cache[body] = hit
                self.compressions += 1
        return hit


def accepts_gzip(request: Request) -> bool:
    """Whether the client said it takes gzip (``Accept-Encoding``)."""
    return "gzip" in request.headers.get("accept-encoding", "")


def cached_response(request: Request, body: bytes, media_type: str) -> Response:
    """``body`` (the same bytes on every request) as a response: gzipped once and for all when
    the client takes gzip and it is long enough, else as it is."""
    if len(body) >= GZIP_MIN_BYTES and accepts_gzip(request):
        squeeze: GzipOnce = request.app.state.gzip_once
        return Response(squeeze(body), media_type=media_type, headers={"Content-Encoding": "gzip", "Vary": "Accept-Encoding"})
    return Response(body, media_type=media_type)  # (QuickGzip adds the Vary header)


class QuickGzip:
    """Gzip at level 1 for the answers made per request, as Starlette's ``GZipMiddleware`` does
    it (the same bytes, headers and rules: bodies under :data:`GZIP_MIN_BYTES` as they are, a
    ``Vary: Accept-Encoding`` on the longer ones, never a response with its own
    ``Content-Encoding``, such as :func:`cached_response`'s, a 206, an event stream or the other
    excluded types; streamed bodies compressed chunk by chunk, a body of 128 kB or more in a
    worker thread), without its per-request objects: Starlette's parsed the request's and the
    response's headers into ``Headers`` objects and normalized its excluded types on every
    request, about a tenth of a short request's time in the app (issue 22, branch h57)."""

    def __init__(self, app: ASGIApp, minimum_size: int = GZIP_MIN_BYTES, level: int = 1,
                 thread_minimum_size: int = 128 * 1024) -> None:
        self.app = app
        self.minimum_size = minimum_size
        self.level = level
        self.thread_minimum_size = thread_minimum_size

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        accept = next((v for k, v in scope["headers"] if k == b"accept-encoding"), b"")
        await self.app(scope, receive, _Responder(self, send, b"gzip" in accept).send)


class _Responder:
    """One response through :class:`QuickGzip` (``gzip``: the client takes it; else only the
    ``Vary`` header is added to a long body, as Starlette's identity responder does)."""

    def __init__(self, owner: QuickGzip, send: Send, gzip: bool) -> None:
        self.owner = owner
        self.downstream = send
        self.gzip = gzip
        self.start: Message | None = None
        self.passing = False  # sent as it is (its own encoding, a 206, an excluded type)
        self.started = False
        self.compressor: Any = None

    async def send(self, message: Message) -> None:
        kind = message["type"]
        if self.passing:
            await self.downstream(message)
        elif kind == "http.response.start":
            headers = message.setdefault("headers", [])
            self.passing = message["status"] == 206 or _keeps_its_encoding(headers)
            if self.passing:
                await self.downstream(message)
            else:
                self.start = message
        elif kind == "http.response.body" and not self.started:
            self.started = True
            await self._first_body(message)
        elif kind == "http.response.body":
            message["body"] = await self._compress(message.get("body", b""), message.get("more_body", False))
            await self.downstream(message)
        elif kind == "http.response.pathsend":
            await self._send_start()
            await self.downstream(message)
        else:  # (early hints, trailers)
            await self.downstream(message)

    async def _first_body(self, message: Message) -> None:
        body = message.get("body", b"")
        more = message.get("more_body", False)
        if len(body) < self.owner.minimum_size and not more:
            await self._send_start()
            await self.downstream(message)
            return
        squeezed = await self._compress(body, more)
        assert self.start is not None
        headers = self.start["headers"]
        vary = next((v for k, v in headers if k == b"vary"), None)
        _set_header(headers, b"vary", b"Accept-Encoding" if vary is None else vary + b", Accept-Encoding")
        if squeezed != body:
            _set_header(headers, b"content-encoding", b"gzip")
            if more or self.start.get("trailers", False):
                headers[:] = [(k, v) for k, v in headers if k != b"content-length"]
            else:
                _set_header(headers, b"content-length", str(len(squeezed)).encode("latin-1"))
            message["body"] = squeezed
        await self._send_start()
        await self.downstream(message)

    async def _send_start(self) -> None:
        if self.start is not None:
            start, self.start = self.start, None
            await self.downstream(start)

    async def _compress(self, body: bytes, more: bool) -> bytes:
        if not self.gzip:
            return body
        if len(body) >= self.owner.thread_minimum_size:  # (a long compression would hold the event loop)
            return await run_in_threadpool(self._deflate, body, more)
        return self._deflate(body, more)

    def _deflate(self, body: bytes, more: bool) -> bytes:
        if self.compressor is None:
            self.compressor = zlib.compressobj(self.owner.level, zlib.DEFLATED, 16 + zlib.MAX_WBITS)
        return self.compressor.compress(body) + self.compressor.flush(zlib.Z_SYNC_FLUSH if more else zlib.Z_FINISH)


#: the media types sent as they are (Starlette's list: compressed already, or an event stream)
_EXCLUDED = frozenset(DEFAULT_EXCLUDED_CONTENT_TYPES)


def _keeps_its_encoding(headers: list[tuple[bytes, bytes]]) -> bool:
    """Whether a response with these headers passes uncompressed: it names its own
    ``Content-Encoding``, or its media type (or ``type/*``) is excluded."""
    media = None
    for k, v in headers:
        if k == b"content-encoding":
            return True
        if k == b"content-type" and media is None:
            media = v.decode("latin-1").partition(";")[0].strip().lower()
    media = media or ""
    kinds = {media, media.partition("/")[0] + "/*"}
    if media.startswith("application/grpc+"):
        kinds.add("application/grpc")
    return not kinds.isdisjoint(_EXCLUDED)


def _set_header(headers: list[tuple[bytes, bytes]], key: bytes, value: bytes) -> None:
    """``key: value`` in place of the first ``key`` header (the others removed), else added last
    (what Starlette's ``MutableHeaders`` does)."""
    found = [i for i, (k, _) in enumerate(headers) if k == key]
    for i in reversed(found[1:]):
        del headers[i]
    if found:
        headers[found[0]] = (key, value)
    else:
        headers.append((key, value))
