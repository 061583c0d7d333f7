"""POST /api/derive: the step-by-step derivation (JSON, or server-sent events), in full or as an
outline; POST /api/derive/part: one deferred part of an outline in full."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response, StreamingResponse

from lagrangelab.api.compression import cached_response, compressed_already
from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.schemas import DerivePartRequest, DeriveRequest
from lagrangelab.api.stream_compression import compressed_events
from lagrangelab.api.streaming import stream_derivation
from lagrangelab.app.service import ModelService

router = APIRouter(prefix="/api", tags=["derive"], route_class=OneHopRoute)


def _stream(request: Request, service: ModelService, spec: object, detail: str) -> StreamingResponse:
    """The derivation's events, each compressed and flushed as it comes (``api/stream_compression.py``)."""
    body, headers = compressed_events(request, stream_derivation(service, spec, detail))
    return StreamingResponse(body, media_type="text/event-stream", headers=headers)


@router.post("/derive")
async def create_derivation(request: Request, body: DeriveRequest, service: ServiceDep,
                            stream: bool = Query(False, description="Answer as server-sent events, one per step.")):
    """Derive the model's equations of motion, step by step (cached by model content).

    A cached derivation is answered on the event loop (a dictionary lookup: the hot path when a
    class opens the same lesson at once), compressed once per derivation and encoding (the first
    of each in a worker thread); anything else runs in a worker thread. ``"detail": "outline"`` sends large expressions by their size and summary,
    each with the path ``POST /api/derive/part`` prints it from.
    """
    if stream:
        return await run_in_threadpool(_stream, request, service, body.model, body.detail)
    hit = service.cached_json_bytes(body.model, body.detail)
    if hit is None:  # derived and its first gzip made (0.1 s for a 4.7 MB answer) off the event loop, in one thread hop
        return await run_in_threadpool(_derived, request, service, body.model, body.detail)
    if not compressed_already(request, hit):  # (the first client of its encoding: compressed in a thread)
        return await run_in_threadpool(cached_response, request, hit, "application/json")
    return cached_response(request, hit, "application/json")


def _derived(request: Request, service: ModelService, spec: object, detail: str) -> Response:
    """The answer of a derivation not cached yet (in a worker thread: it waits for the pool)."""
    return cached_response(request, service.derive_json_bytes(spec, detail), "application/json")


@router.post("/derive/part")
async def derivation_part(body: DerivePartRequest, service: ServiceDep) -> Any:
    """One part of a derivation in full, as the full answer has it at that path: a ``deferred``
    path of the outline (an expression, a matrix entry with its ``sympy`` text, an equation, a
    christoffel item) or ``steps/<id>`` (a whole step). Printed once and cached."""
    return await run_in_threadpool(service.derive_part, body.model, body.path)
