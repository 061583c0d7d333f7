"""Server-sent events for a derivation: one ``step`` event per completed step, then ``done``."""

from __future__ import annotations

import json
import queue
import threading
from collections.abc import Iterator
from typing import Any

from ..mechanics.errors import ModelError
from ..mechanics.serialize import step_json
from ..service import service


def _event(name: str, data: Any) -> str:
    return f"event: {name}\ndata: {json.dumps(data)}\n\n"


def stream_derivation(spec: Any) -> Iterator[str]:
    """Run the derivation in a thread and yield its steps as they complete."""
    _, model = service.load(spec)  # validation errors surface before the stream starts
    names = model.latex_names
    events: queue.Queue = queue.Queue()

    def work() -> None:
        try:
            service.derive(spec, on_step=lambda s: events.put(("step", step_json(s, names))))
            events.put(("done", service.derive_json(spec)))
        except ModelError as err:
            events.put(("error", {"detail": err.as_dict()}))
        except Exception as exc:  # noqa: BLE001 - reported to the client, never a 500
            events.put(("error", {"detail": {"error": "bad_shape", "message": f"The derivation failed ({type(exc).__name__}).", "where": "model"}}))

    threading.Thread(target=work, daemon=True).start()
    total = 18
    count = 0
    while True:
        kind, data = events.get()
        if kind == "step":
            count += 1
            data = {"index": count, "total": total, **data}
        yield _event(kind, data)
        if kind in ("done", "error"):
            return
