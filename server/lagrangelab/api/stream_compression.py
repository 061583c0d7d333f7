"""An event stream compressed event by event: each event flushed whole, none held for the next.

Starlette's gzip middleware leaves ``text/event-stream`` as it is (its gzip file would keep an
event back until more bytes came), so the streams went uncompressed: a planar four-link arm's
streamed outline (what the workbench asks for) was 683 kB, its steps and then the whole answer
again in ``done``; on a classroom's wireless network, at a few megabytes a second, that is a
good part of a second the loopback never shows. :func:`compressed_events` compresses each event
at :data:`~.compression.QUICK_LEVEL` and flushes it (zlib's ``Z_SYNC_FLUSH``, zstd's block
flush), so the client decodes every event as soon as it arrives: zstd for a client that takes
it, else gzip, else the events as they are.
"""

from __future__ import annotations

import zlib
from collections.abc import AsyncIterable, AsyncIterator, Iterable, Iterator

import zstandard
from starlette.requests import Request

from lagrangelab.api.compression import QUICK_LEVEL, accepts_gzip, accepts_zstd

__all__ = ["compressed_events"]

Events = Iterable[str | bytes] | AsyncIterable[str | bytes]


def compressed_events(request: Request, events: Events) -> tuple[Iterator[bytes] | AsyncIterator[bytes] | Events, dict[str, str]]:
    """(the stream's body, its headers): ``events`` (an iterator or an async one) compressed
    one by one for what ``request`` accepts, with the ``Content-Encoding`` that says so; as
    they are for a client that takes neither encoding."""
    headers = {"Vary": "Accept-Encoding"}
    if accepts_zstd(request.scope):
        squeeze: _Squeezer = _Zstd()
    elif accepts_gzip(request):
        squeeze = _Gzip()
    else:
        return events, headers
    headers["Content-Encoding"] = squeeze.encoding
    return (_each_async(events, squeeze) if isinstance(events, AsyncIterable) else _each(events, squeeze)), headers


class _Squeezer:
    encoding = ""

    def event(self, data: bytes) -> bytes:
        """``data`` (one whole event) compressed and flushed: all of it decodable now."""
        raise NotImplementedError

    def end(self) -> bytes:
        raise NotImplementedError


class _Gzip(_Squeezer):
    encoding = "gzip"

    def __init__(self) -> None:
        self._z = zlib.compressobj(QUICK_LEVEL, zlib.DEFLATED, 31)  # (wbits 31: a gzip header and trailer)

    def event(self, data: bytes) -> bytes:
        return self._z.compress(data) + self._z.flush(zlib.Z_SYNC_FLUSH)

    def end(self) -> bytes:
        return self._z.flush(zlib.Z_FINISH)


class _Zstd(_Squeezer):
    encoding = "zstd"

    def __init__(self) -> None:
        self._z = zstandard.ZstdCompressor(level=QUICK_LEVEL).compressobj()

    def event(self, data: bytes) -> bytes:
        return self._z.compress(data) + self._z.flush(zstandard.COMPRESSOBJ_FLUSH_BLOCK)

    def end(self) -> bytes:
        return self._z.flush(zstandard.COMPRESSOBJ_FLUSH_FINISH)


def _bytes(event: str | bytes) -> bytes:
    return event.encode() if isinstance(event, str) else event


def _each(events: Iterable[str | bytes], squeeze: _Squeezer) -> Iterator[bytes]:
    for event in events:
        yield squeeze.event(_bytes(event))
    yield squeeze.end()


async def _each_async(events: AsyncIterable[str | bytes], squeeze: _Squeezer) -> AsyncIterator[bytes]:
    async for event in events:
        yield squeeze.event(_bytes(event))
    yield squeeze.end()
