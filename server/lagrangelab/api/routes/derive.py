"""POST /api/derive: the step-by-step derivation (JSON, or server-sent events)."""

from __future__ import annotations

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import StreamingResponse

from lagrangelab.api.compression import cached_response
from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.schemas import DeriveRequest
from lagrangelab.api.streaming import stream_derivation
from lagrangelab.app.service import ModelService

router = APIRouter(prefix="/api", tags=["derive"])


def _stream(service: ModelService, spec: object) -> StreamingResponse:
    return StreamingResponse(stream_derivation(service, spec), media_type="text/event-stream")


@router.post("/derive")
async def create_derivation(request: Request, body: DeriveRequest, service: ServiceDep,
                            stream: bool = Query(False, description="Answer as server-sent events, one per step.")):
    """Derive the model's equations of motion, step by step (cached by model content).

    A cached derivation is answered on the event loop (a dictionary lookup: the hot path when a
    class opens the same lesson at once), gzipped once per derivation; anything else runs in a
    worker thread.
    """
    if stream:
        return await run_in_threadpool(_stream, service, body.model)
    hit = service.cached_json_bytes(body.model)
    if hit is None:  # derived (and its first gzip made: 0.1 s for a 4.7 MB answer) off the event loop
        hit = await run_in_threadpool(service.derive_json_bytes, body.model)
        return await run_in_threadpool(cached_response, request, hit, "application/json")
    return cached_response(request, hit, "application/json")
