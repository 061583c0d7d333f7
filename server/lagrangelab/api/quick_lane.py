"""A plain, short simulation or inverse dynamics answered before FastAPI's routing (issue 22, branch h57).

The lessons' plots, the workbench and a class's students send the same kind of simulation again
and again: one state, default parameters, a model whose numerics and loop are in memory
(``routes/simulate.py: _quick``), a call of well under a millisecond answered on the event loop;
likewise a plain inverse dynamics whose last run was short (``_plain_inverse`` and the app's
:class:`~lagrangelab.api.quick_calls.CallTimes`, recorded as the route records them).
Around it FastAPI's routing, its dependencies, its exception middlewares and its encoding of the
answer cost a fifth to a quarter of the request in the app (measured in one process, requests
alternating: 0.89 → 0.70 ms of CPU for a 2 s simulation of the two-link arm, 0.97 → 0.71 ms for the
workbench's pendulum, at load 24).

:class:`QuickLane` sits inside the app's other middlewares (the request log, the security
headers, the path guard, the body limit, the CSRF rule and the gzip all still apply) and answers
such a request itself: the body read once, ``_quick`` (or the call times) asked,
``_run_simulation`` (``_run_inverse``) called, the answer encoded as FastAPI encodes the route's (``TypeAdapter(Any).dump_json``: the same bytes)
and sent with the same headers. Anything else, and any request on which the lane meets an
exception before it has sent anything (a body that is no JSON, a refused state), goes on to the
route with its body replayed, so every error is the route's own, worded and shaped as before. A
test that overrides ``get_service`` (``app.dependency_overrides``) gets the route.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from pydantic import TypeAdapter
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from lagrangelab.api.deps import get_service
from lagrangelab.api.quick_calls import CallTimes, timed
from lagrangelab.api.routes.simulate import (
    _names_json,
    _plain_inverse,
    _quick,
    _run_inverse,
    _run_simulation,
)

__all__ = ["QUICK_PATHS", "QuickLane"]

#: how FastAPI encodes the answer of a route annotated ``-> Any``
_ANSWER_JSON = TypeAdapter(Any).dump_json


class QuickLane:
    """Answer a plain short ``POST /api/simulate`` without the router (see the module doc)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        answer_of = QUICK_PATHS.get(_local_path(scope)) if scope["type"] == "http" and scope.get("method") == "POST" else None
        if answer_of is None:
            await self.app(scope, receive, send)
            return
        app = scope.get("app")
        if app is None or get_service in getattr(app, "dependency_overrides", {}):
            await self.app(scope, receive, send)
            return
        messages, body = await _read_body(receive)
        if body is not None:
            answer = _answer(answer_of, app.state, scope, body)
            if answer is not None:
                headers = [(b"content-length", str(len(answer)).encode("latin-1")), (b"content-type", b"application/json")]
                await send({"type": "http.response.start", "status": 200, "headers": headers})
                await send({"type": "http.response.body", "body": answer})
                return
        await self.app(scope, _replay(messages, receive), send)


def _answer(answer_of: Callable[[Any, Scope, Any], Any], state: Any, scope: Scope, body: bytes) -> bytes | None:
    """The JSON answer of a quick call, or None: not one, or the lane met an error (the route
    then answers it, its errors included)."""
    try:
        answer = answer_of(state, scope, json.loads(body))
        return None if answer is None else _ANSWER_JSON(answer)
    except Exception:  # noqa: BLE001 - the route gives the error its own answer
        return None


def _simulation(state: Any, scope: Scope, payload: Any) -> Any:
    """``POST /api/simulate``'s answer when the route would run it on the event loop, else None."""
    return _run_simulation(state.service, payload) if _quick(state.service, payload) else None


def _inverse(state: Any, scope: Scope, payload: Any) -> Any:
    """``POST /api/inverse-dynamics``'s answer when the route would run it on the event loop (a
    plain call whose last run was short; this run's time recorded), else None. The route reads a
    body as JSON only under a JSON ``Content-Type``."""
    content_type = next((v for k, v in scope["headers"] if k == b"content-type"), None)
    if content_type is None or not _names_json(content_type.decode("latin-1")):
        return None
    call = _plain_inverse(payload)
    num = state.service.cached_numeric(payload.get("model")) if call is not None else None
    times: CallTimes = state.call_times
    if num is None or not times.quick(num, call):
        return None
    answer, spent = timed(_run_inverse, state.service, payload)
    times.record(num, call, spent)
    return answer


#: the routes the lane answers (local paths, without the app's root path), with their quick answers
QUICK_PATHS: dict[str, Callable[[Any, Scope, Any], Any]] = {"/api/simulate": _simulation, "/api/inverse-dynamics": _inverse}


async def _read_body(receive: Receive) -> tuple[list[Message], bytes | None]:
    """The messages read and the whole body (None: the client went away first)."""
    messages: list[Message] = []
    chunks: list[bytes] = []
    while True:
        message = await receive()
        messages.append(message)
        if message["type"] != "http.request":
            return messages, None
        chunks.append(message.get("body", b""))
        if not message.get("more_body", False):
            return messages, b"".join(chunks)


def _replay(messages: list[Message], then: Receive) -> Receive:
    """``receive`` giving ``messages`` again, then whatever comes next."""
    pending = list(messages)

    async def receive() -> Message:
        return pending.pop(0) if pending else await then()

    return receive


def _local_path(scope: Scope) -> str:
    path = scope.get("path", "") or "/"
    root = scope.get("root_path", "") or ""
    return path[len(root):] or "/" if root and path.startswith(root) else path
