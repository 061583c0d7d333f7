"""uvicorn's HTTP protocol, with each response leaving in one write instead of two.

uvicorn writes a response's status line and headers to the socket when the app sends
``http.response.start``, and its body when the app sends ``http.response.body``: two ``send``
calls, two TCP segments (the socket has ``TCP_NODELAY``), and a client that reads the headers,
goes back to sleep and is woken again for the body. Measured with two servers side by side, the
requests alternating between them (load average 11-12 on the 2-core box, 200 each, p50): ``GET
/api/health`` 2.36 → 2.00 ms with ``http.client``, 1.67 → 1.64 ms with httpx; the simulations
and inverse dynamics moved less than the spread. A small gain, for a small answer.

:class:`CoalescedWrites` holds a write back until the next one and sends the two as one, at once:
the start (status line and headers) goes out with the body, and nothing waits for it (holding
every write until the end of the event-loop turn would put each answer behind the other
requests' work of that turn under a class's load). A write with nothing after it (a stream's
chunk, a body sent in parts) goes out alone when the turn ends. ``close`` and ``write_eof``
send what is held first. The bytes on the wire are the same; only how they are cut changes.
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
    """A transport that holds one write back until the next: a held write goes out joined to the
    write that follows it (at once), or alone when the event-loop turn ends. So a response's
    start (held) and its body leave in one write, with no wait; a lone write (a stream's chunk)
    waits at most for the end of the turn. Anything else (reading, ``get_extra_info``,
    ``is_closing``, ``abort``) is the wrapped transport's."""

    def __init__(self, transport: asyncio.Transport, loop: asyncio.AbstractEventLoop) -> None:
        self.transport = transport
        self._loop = loop
        self._held: bytes | None = None
        self._flush_due = False

    def write(self, data: bytes | bytearray | memoryview) -> None:
        if not data:
            return
        if self._held is None:
            self._held = bytes(data)
            if not self._flush_due:
                self._flush_due = True
                self._loop.call_soon(self._end_of_turn)
            return
        held, self._held = self._held, None
        if not self.transport.is_closing():
            self.transport.write(held + data)

    def writelines(self, chunks: Any) -> None:
        self.write(b"".join(chunks))

    def _end_of_turn(self) -> None:
        self._flush_due = False
        self.flush()

    def flush(self) -> None:
        """Write the held bytes now, if any (nothing if the transport is closing)."""
        held, self._held = self._held, None
        if held is not None and not self.transport.is_closing():
            self.transport.write(held)

    def get_write_buffer_size(self) -> int:
        return self.transport.get_write_buffer_size() + len(self._held or b"")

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
