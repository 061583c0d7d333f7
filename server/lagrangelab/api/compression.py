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
  them at level 1 (a 25 kB simulation: 0.28 ms and 10.1 kB, where level 5 took 0.88 ms for 9.6 kB).

A response that names its ``Content-Encoding`` already passes :class:`QuickGzip` untouched.
"""

from __future__ import annotations

import gzip
import threading

from starlette.middleware.gzip import GZipMiddleware
from starlette.requests import Request
from starlette.responses import Response
from starlette.types import ASGIApp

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


class QuickGzip(GZipMiddleware):
    """Starlette's gzip middleware at level 1 for the answers made per request (never an event
    stream; a response with its own ``Content-Encoding``, such as :func:`cached_response`'s, is
    passed on as it is)."""

    def __init__(self, app: ASGIApp) -> None:
        super().__init__(app, minimum_size=GZIP_MIN_BYTES, compresslevel=1)
