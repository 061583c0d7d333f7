"""Compressed answers: what the app sends again and again is compressed once, the rest quickly.

Two kinds of body leave the app:

* the same bytes over and over: a cached derivation (``POST /api/derive``), the rendered course
  and lesson pages. :func:`cached_response` gzips such a body once (level 6, :data:`ONCE_LEVEL`)
  and keeps the result beside it (:class:`GzipOnce`), so the fiftieth student of a lesson costs a
  dictionary lookup instead of a compression (a two-link arm's derivation, 47 kB, took 1.1 ms to
  gzip at level 5 on every request: more than the rest of its request). The first of them waits
  for that compression: level 9 made the six-axis arm's 4.7 MB answer 180 kB in 91 ms, level 6
  makes it 195 kB in 26 ms (planar n = 5, 1.4 MB: 66 kB in 27 ms, 73 kB in 9 ms), a tenth of
  its cold derive spent on 8 % fewer bytes. A client that takes zstd gets it zstd'ed once
  (:class:`ZstdOnce`, :data:`ZSTD_ONCE_LEVEL`): smaller still, in a third of the time;
* answers made for one request (a simulation, an evaluation): :class:`QuickCompression`
  compresses them with zstd at level 1 for a client that names ``zstd`` in ``Accept-Encoding``
  (a browser on HTTPS or on localhost: Chromium 123+, Firefox 126+; httpx with ``zstandard``;
  Chromium names only gzip and deflate over plain HTTP to another host), else with gzip at level 1 (a 25 kB simulation:
  0.28 ms and 10.1 kB, where level 5 took 0.88 ms for 9.6 kB). zstd at level 1 makes the two-link
  arm's 2 s simulation (23.4 kB) 8.6 kB in 0.05-0.06 ms where gzip makes 9.8 kB in 0.12 ms, and
  its inverse dynamics (34.6 kB) 13.6 kB in 0.08 ms for gzip's 16.5 kB in 0.25 ms; the client
  unpacks it in a third of gzip's time (branch h69, docs/performance.md). On the loopback or a
  fast LAN, where the bytes saved cost next to nothing to send, that compression was the largest
  part of what HTTP added to a quick call.

A response that names its ``Content-Encoding`` already passes :class:`QuickCompression` untouched.
"""

from __future__ import annotations

import gzip
import threading

import anyio.to_thread
import zstandard
from starlette.middleware.gzip import GZipMiddleware, IdentityResponder
from starlette.requests import Request
from starlette.responses import Response
from starlette.types import ASGIApp, Receive, Scope, Send

__all__ = ["GZIP_MIN_BYTES", "ONCE_LEVEL", "QUICK_LEVEL", "ZSTD_ONCE_LEVEL", "ZSTD_THREADED_BYTES", "GzipOnce", "QuickCompression", "ZstdOnce",
           "accepts_gzip", "accepts_zstd", "cached_response", "compressed_already"]

#: bodies shorter than this are sent as they are (the gzip header and a round trip cost more)
GZIP_MIN_BYTES = 1024
#: the gzip level of the bodies compressed once (the first request waits for it: see above)
ONCE_LEVEL = 6
#: the zstd level of the bodies compressed once for a client that takes zstd: smaller and
#: faster than gzip's :data:`ONCE_LEVEL` (the six-axis arm's 4.6 MB answer: 113 kB in 12.5 ms,
#: where gzip 6 makes 190 kB in 37 ms; planar n = 5's 1.4 MB: 46 kB in 4.4 ms against 70 kB in
#: 11.9 ms; level 3 is faster still but makes 216 kB of the six-axis arm)
ZSTD_ONCE_LEVEL = 6
#: the size from which a body compressed once is compressed by one thread per core: a UR5's
#: 31 MB answer 0.68 MB in 51 ms where one thread makes 0.65 MB in 102 ms (the request waits for
#: it; the derivation's worker is idle by then); a 4.7 MB body gains nothing (zstd's jobs are
#: several MB each at this level)
ZSTD_THREADED_BYTES = 8 << 20
#: the gzip and the zstd level of the answers made per request (:class:`QuickCompression`)
QUICK_LEVEL = 1


class GzipOnce:
    """The gzip form of bodies sent many times, made once each (at most ``limit`` kept).

    Keyed by the body itself: a cached body is the same ``bytes`` object on every request, whose
    hash Python keeps, so a hit costs a lookup."""

    #: the ``Content-Encoding`` of what it makes
    encoding = "gzip"

    def __init__(self, limit: int = 512) -> None:
        self.limit = limit
        self.compressions = 0  #: how many bodies were compressed (the tests count them)
        self._cache: dict[bytes, bytes] = {}
        self._lock = threading.Lock()

    def __call__(self, body: bytes) -> bytes:
        hit = self._cache.get(body)
        if hit is None:
            hit = self.compress(body)
            with self._lock:
                if len(self._cache) >= self.limit:
                    self._cache.clear()
                self._cache[body] = hit
                self.compressions += 1
        return hit

    def holds(self, body: bytes) -> bool:
        """Whether the compressed form of ``body`` is made already."""
        return body in self._cache

    def compress(self, body: bytes) -> bytes:
        return gzip.compress(body, compresslevel=ONCE_LEVEL, mtime=0)


class ZstdOnce(GzipOnce):
    """:class:`GzipOnce` with zstd at :data:`ZSTD_ONCE_LEVEL`, for a client that takes it."""

    encoding = "zstd"

    def compress(self, body: bytes) -> bytes:
        threads = -1 if len(body) >= ZSTD_THREADED_BYTES else 0  # (-1: one per core)
        return zstandard.ZstdCompressor(level=ZSTD_ONCE_LEVEL, threads=threads).compress(body)


def accepts_gzip(request: Request) -> bool:
    """Whether the client said it takes gzip (``Accept-Encoding``)."""
    return "gzip" in request.headers.get("accept-encoding", "")


def cached_response(request: Request, body: bytes, media_type: str) -> Response:
    """``body`` (the same bytes on every request) as a response: compressed once and for all
    when it is long enough, with zstd when the client takes it (:func:`accepts_zstd`), else
    with gzip when it takes that; else as it is."""
    squeeze = _squeezer(request, body)
    if squeeze is not None:
        return Response(squeeze(body), media_type=media_type,
                        headers={"Content-Encoding": squeeze.encoding, "Vary": "Accept-Encoding"})
    return Response(body, media_type=media_type)  # (QuickCompression adds the Vary header)


def compressed_already(request: Request, body: bytes) -> bool:
    """Whether :func:`cached_response` of ``body`` has nothing to compress (its compressed form
    for this client made, or none wanted): on the event loop it answers at once; else the
    caller compresses in a thread (a 4.6 MB derivation: 12-37 ms)."""
    squeeze = _squeezer(request, body)
    return squeeze is None or squeeze.holds(body)


def _squeezer(request: Request, body: bytes) -> GzipOnce | None:
    """What compresses ``body`` once for this client (None: sent as it is)."""
    if len(body) < GZIP_MIN_BYTES:
        return None
    if accepts_zstd(request.scope):
        return request.app.state.zstd_once  # type: ignore[no-any-return]
    return request.app.state.gzip_once if accepts_gzip(request) else None


def accepts_zstd(scope: Scope) -> bool:
    """Whether the request's ``Accept-Encoding`` names ``zstd`` with a weight above zero
    (``zstd;q=0`` refuses it)."""
    for key, value in scope["headers"]:
        if key != b"accept-encoding":
            continue
        for item in value.decode("latin-1").split(","):
            name, _, params = item.partition(";")
            if name.strip().lower() != "zstd":
                continue
            weight = params.strip().lower()
            if not weight.startswith("q="):
                return True
            try:
                return float(weight[2:]) > 0
            except ValueError:
                return False
    return False


class QuickCompression(GZipMiddleware):
    """The answers made per request compressed at :data:`QUICK_LEVEL`: zstd for a client that
    takes it (:func:`accepts_zstd`), else Starlette's gzip middleware (gzip when the client takes
    it). Under :data:`GZIP_MIN_BYTES`, an event stream, an excluded type, a 206 or a response with
    its own ``Content-Encoding`` (:func:`cached_response`'s) pass as they are, by Starlette's
    rules, which both encodings share (its ``IdentityResponder``)."""

    def __init__(self, app: ASGIApp) -> None:
        super().__init__(app, minimum_size=GZIP_MIN_BYTES, compresslevel=QUICK_LEVEL)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and accepts_zstd(scope):
            responder = ZstdResponder(self.app, self.minimum_size, thread_minimum_size=self.thread_minimum_size,
                                      exclude_content_types=self.exclude_content_types)
            await responder(scope, receive, send)
            return
        await super().__call__(scope, receive, send)


class ZstdResponder(IdentityResponder):
    """Starlette's responder with zstd (a whole body as one frame that names its size; a stream
    as one frame, each chunk flushed as a block); a chunk of ``thread_minimum_size`` or more is
    compressed in a worker thread (anyio's default limiter), as Starlette compresses gzip."""

    content_encoding = "zstd"

    def __init__(self, app: ASGIApp, minimum_size: int, *, thread_minimum_size: int,
                 exclude_content_types: tuple[str, ...]) -> None:
        super().__init__(app, minimum_size, exclude_content_types=exclude_content_types)
        self.thread_minimum_size = thread_minimum_size
        self._stream: zstandard.ZstdCompressionObj | None = None

    async def apply_compression(self, body: bytes, *, more_body: bool) -> bytes:
        if len(body) >= self.thread_minimum_size:
            return await anyio.to_thread.run_sync(self._compress, body, more_body)
        return self._compress(body, more_body)

    def _compress(self, body: bytes, more_body: bool) -> bytes:
        if self._stream is None and not more_body:
            return zstandard.ZstdCompressor(level=QUICK_LEVEL).compress(body)
        if self._stream is None:
            self._stream = zstandard.ZstdCompressor(level=QUICK_LEVEL).compressobj()
        flush = zstandard.COMPRESSOBJ_FLUSH_BLOCK if more_body else zstandard.COMPRESSOBJ_FLUSH_FINISH
        return self._stream.compress(body) + self._stream.flush(flush)
