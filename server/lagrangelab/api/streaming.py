"""Server-sent events for a derivation: one ``step`` event per completed step, then ``done``.

The derivation itself runs where :meth:`ModelService.derive` runs it (a worker process with a
time limit when the app has started its pool); the steps travel back over the worker's pipe as
JSON and are relayed here as they arrive (the first as soon as the worker has it, long before the
derivation is done). A cached derivation replays its steps, as cached, at once. Past
the time limit the stream ends with an ``error`` event carrying the contract's error body
(``timeout``), since the 200 status has already been sent; a full answer past the server's
size limit (``--max-answer-mb``) likewise, ``too_large``, after the steps printed before its
estimate passed the limit.

Events::

    event: step   data: {"index": 1, "total": 18, "id": "kinematics", "title", "text", "equations"}
    event: done   data: <the whole derivation, as POST /api/derive returns it>
    event: error  data: {"detail": {"error", "message", "where"}}
"""

from __future__ import annotations

import json
import logging
import queue
import threading
from collections.abc import Iterator
from typing import Any

from lagrangelab.app.service import ModelService
from lagrangelab.core.errors import ModelError
from lagrangelab.core.symbolic.derivation import STEP_IDS

log = logging.getLogger("lagrangelab")

#: How long the stream waits for the next event before it sends an SSE comment (keeps
#: proxies from closing an idle connection); the derivation's own limit ends the stream.
HEARTBEAT_S = 10.0


def _event(name: str, data: Any) -> str:
    return f"event: {name}\ndata: {json.dumps(data)}\n\n"


def _step(index: int, total: int, step: dict[str, Any] | bytes) -> str | bytes:
    """A ``step`` event: the step's JSON (a dict, or the compact JSON text a worker printed,
    written in as it is after the index and total: a large step is not parsed and dumped
    again here) with its index and the number of steps."""
    if isinstance(step, bytes):
        return b'event: step\ndata: {"index":%d,"total":%d,' % (index, total) + step[1:] + b"\n\n"
    return _event("step", {"index": index, "total": total, **step})


def _done(text: bytes) -> bytes:
    """The ``done`` event: the answer's cached text as it is (compact JSON, ASCII: one line), not
    parsed and dumped again (the six-axis arm's outline is 1.3 MB)."""
    return b"event: done\ndata: " + text + b"\n\n"


def stream_derivation(service: ModelService, spec: Any, detail: str = "full") -> Iterator[str | bytes]:
    """Validate ``spec`` now (a bad model is a 4xx before any byte is sent), then return an
    iterator that derives it with ``service`` in the background and yields its steps as they
    complete (``detail``: ``full``, or ``outline`` for the steps and the answer as outlines)."""
    service.load(spec)
    return _events(service, spec, detail)


def _events(service: ModelService, spec: Any, detail: str) -> Iterator[str | bytes]:
    events: queue.Queue = queue.Queue()

    def work() -> None:
        try:
            service.ensure(spec, on_step_json=lambda sj: events.put(("step", sj)), detail=detail)
            events.put(("done", service.derive_json_bytes(spec, detail)))
        except ModelError as err:
            events.put(("error", {"detail": err.as_dict()}))
        except Exception as exc:
            log.exception("streamed derivation failed")
            events.put(("error", {"detail": {"error": "bad_shape", "message": f"The derivation failed ({type(exc).__name__}).", "where": "model"}}))

    threading.Thread(target=work, daemon=True, name="lagrangelab-stream").start()
    total = len(STEP_IDS)
    count = 0
    while True:
        try:
            kind, data = events.get(timeout=HEARTBEAT_S)
        except queue.Empty:
            yield ": still deriving\n\n"
            continue
        if kind == "step":
            count += 1
            yield _step(count, max(total, count), data)
            continue
        yield _done(data) if kind == "done" else _event(kind, data)
        if kind in ("done", "error"):
            return
