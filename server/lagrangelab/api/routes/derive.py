"""POST /api/derive: the step-by-step derivation (JSON, or server-sent events)."""

from __future__ import annotations

import json

from fastapi import APIRouter, Query
from fastapi.responses import Response, StreamingResponse

from ...service import service
from ..schemas import DeriveRequest
from ..streaming import stream_derivation

router = APIRouter(prefix="/api", tags=["derive"])


@router.post("/derive")
def create_derivation(body: DeriveRequest, stream: bool = Query(False, description="Answer as server-sent events, one per step.")):
    """Derive the model's equations of motion, step by step (cached by model content)."""
    if stream:
        return StreamingResponse(stream_derivation(body.model), media_type="text/event-stream")
    # the cached JSON text: a hot path when a class opens the same lesson at once
    return Response(service.derive_json_bytes(body.model), media_type="application/json")


_ = json
