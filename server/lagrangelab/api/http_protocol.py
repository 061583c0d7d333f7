"""uvicorn's HTTP protocol, with each response leaving in one write instead of two.

uvicorn writes a response's status line and headers to the socket when the app sends
``http.response.start``, and its body when the app sends ``http.response.body``: two ``send``
calls, two TCP segments (the socket has ``TCP_NODELAY``), and a client that reads the headers,
goes back to sleep and is woken again for the body. On the project's 2-core box under load
that second wake-up was most of what a small answer waited for (``GET /api/health``: 3.5 ms p50
against 0.9 ms with one write, load 10; the request's own server time is 0.1 ms).

:class:`CoalescedWrites` keeps what is written during one turn of the event loop and hands it to
the socket's transport as one write at the end of that turn (``loop.call_soon``), so the start and
the body of a response made at once go out together; a streamed response (an event stream, a
chunked body) still leaves chunk by chunk, one turn later at most. ``close`` and ``write_eof``
send what is kept first. The bytes on the wire are the same; only how they are cut changes.
:class:`CoalescingHTTPProtocol` is the protocol uvicorn would pick (``http="auto"``: httptools
when installed, else h11) on such a transport; a websocket upgrade is handed the socket's own
transport (the websocket protocol writes frames as it likes).
"""

from __future__ import annotations

import asyncio
from typing import Any, cast

from uvicorn.protocols.http.auto import AutoHTTPProtocol

__all__ = ["CoalescedWrites", "CoalescingHTTPProtocol"]


class CoalescedWrites:
    """A transport that writes through ``transport`` once per event-loop turn: the bytes written
    during a turn are joined and written together when the turn ends (in order). Anything else
    (reading, ``get_extra_info``, ``is_closing``, ``abort``) is the wrapped transport's."""

    def __init__(self, transport: asyncio.Transport, loop: asyncio.AbstractEventLoop) -> None:
        self.transport = transport
        self._loop = loop
        self._pending: list[bytes] = []

    def write(self, data: bytes | bytearray | memoryview) -> None:
        if not data:
            return
        if not self._pending:
            self._loop.call_soon(self.flush)
        self._pending.append(bytes(data))

    def writelines(self, chunks: Any) -> None:
        for chunk in chunks:
            self.write(chunk)

    def flush(self) -> None:
        """Write what is kept now (one write); nothing if the transport is closing."""
        if not self._pending:
            return
        data = self._pending[0] if len(self._pending) == 1 else b"".join(self._pending)
        self._pending.clear()
        if not self.transport.is_closing():
            self.transport.write(data)

    def get_write_buffer_size(self) -> int:
        return self.transport.get_write_buffer_size() + sum(len(b) for b in self._pending)

    def write_eof(self) -> None:
        self.flush()
        self.transport.write_eof()

    def close(self) -> None:
        self.flush()
        self.transport.close()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.transport, name)


class CoalescingHTTPProtocol(AutoHTTPProtocol):  # type: ignore[valid-type,misc]
    """uvicorn's ``http="auto"`` protocol writing through :class:`CoalescedWrites`
    (``uvicorn.run(app, http=CoalescingHTTPProtocol)``)."""

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(cast(asyncio.Transport, CoalescedWrites(transport, asyncio.get_running_loop())))

    def handle_websocket_upgrade(self, *args: Any) -> None:
        wrapped: Any = getattr(self, "transport", None)
        if isinstance(wrapped, CoalescedWrites):
            wrapped.flush()
            setattr(self, "transport", wrapped.transport)  # noqa: B010 - the websocket protocol gets the socket's own
        super().handle_websocket_upgrade(*args)
