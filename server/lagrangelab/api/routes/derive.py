"""POST /api/derive: the step-by-step derivation (JSON, or server-sent events)."""

from __future__ import annotations

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response, StreamingResponse

from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.schemas import DeriveRequest
from lagrangelab.api.streaming import stream_derivation
from lagrangelab.app.service import ModelService

router = APIRouter(prefix="/api", tags=["derive"])


def _stream(service: ModelService, spec: object) -> StreamingResponse:
    return StreamingResponse(stream_derivation(service, spec), media_type="text/event-stream")


@router.post("/derive")
async def create_derivation(body: DeriveRequest, service: ServiceDep, request: Request,
                            stream: bool = Query(False, description="Answer as server-sent events, one per step.")):
    """Derive the model's equations of motion, step by step (cached by model content).

    A cached derivation is answered on the event loop (a dictionary lookup: the hot path when a
    class opens the same lesson at once); anything else runs in a worker thread. A client that
    accepts gzip gets the answer compressed once per derivation and cached (the same JSON; the
    app's GZipMiddleware leaves a response that is already encoded alone).
    """
    if stream:
        return await run_in_threadpool(_stream, service, body.model)
    if _accepts_gzip(request):
        packed = service.cached_json_gzip(body.model)
        if packed is None:
            packed = await run_in_threadpool(service.derive_json_gzip, body.model)
        return Response(packed, media_type="application/json",
                        headers={"Content-Encoding": "gzip", "Vary": "Accept-Encoding"})
    hit = service.cached_json_bytes(body.model)
    if hit is None:
        hit = await run_in_threadpool(service.derive_json_bytes, body.model)
    return Response(hit, media_type="application/json")


def _accepts_gzip(request: Request) -> bool:
    """Whether the request's Accept-Encoding takes gzip (as Starlette's GZipMiddleware reads it)."""
    return "gzip" in request.headers.get("accept-encoding", "")
