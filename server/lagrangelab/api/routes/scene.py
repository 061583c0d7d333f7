"""The 3D scenes through the app's own port.

- ``GET /scene/{id}/``: the viser client page (``index.html`` of the installed viser, so the
  versions match); ``GET /scene/{id}`` redirects there.
- ``WS /scene/{id}``: the client dials ``ws://<host>/scene/{id}`` (its page path without the
  trailing slash); this relays every frame to the app's viser server on the same path, which is
  how the hub knows which model the tab shows.
- ``POST /api/scenes`` ``{"model": {...}}``: a custom model's scene id and page URL.
- ``GET /api/scenes``: the scene ids.

The routes use the app's :class:`~lagrangelab.scene.hub.SceneHost` (``app.state.scene_host``,
built by ``create_app`` on the app's service); its viser server starts on first use and the
app's lifespan (``api/lifespan.py``) stops it.
"""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path
from typing import Any

import viser
import websockets
from fastapi import APIRouter, WebSocket
from fastapi.responses import FileResponse, RedirectResponse
from pydantic import BaseModel, Field

from lagrangelab.api.deps import SceneHostDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.scene.hub import SCENE_PREFIX

router = APIRouter(tags=["scene"], route_class=OneHopRoute)

VISER_INDEX = Path(viser.__file__).parent / "client" / "build" / "index.html"


class SceneRequest(BaseModel):
    model: dict[str, Any] = Field(description="A model in the model format.")


@router.get("/api/scenes")
def read_scenes(host: SceneHostDep) -> list[dict[str, str]]:
    """Every scene id with its page URL."""
    return [{"id": i, "url": f"{SCENE_PREFIX}{i}/"} for i in host.catalog.ids()]


@router.post("/api/scenes")
def create_scene(body: SceneRequest, host: SceneHostDep) -> dict[str, str]:
    """Register a custom model's scene: ``{"id": "custom-<hash>", "url": "/scene/custom-<hash>/"}``."""
    scene_id = host.catalog.add_custom(body.model)
    return {"id": scene_id, "url": f"{SCENE_PREFIX}{scene_id}/"}


@router.get("/scene/{model_id}", include_in_schema=False)
def redirect_scene(model_id: str, host: SceneHostDep) -> RedirectResponse:
    host.catalog.spec(model_id)
    return RedirectResponse(f"{SCENE_PREFIX}{model_id}/", status_code=307)


@router.get("/scene/{model_id}/")
def read_scene(model_id: str, host: SceneHostDep) -> FileResponse:
    """The viser client for one model's scene (it connects back to ``/scene/{model_id}``)."""
    host.catalog.spec(model_id)  # unknown → 404 in the contract's shape
    host.ensure()
    return FileResponse(VISER_INDEX, media_type="text/html")


@router.websocket("/scene/{model_id}")
async def relay_scene(ws: WebSocket, model_id: str, host: SceneHostDep) -> None:
    """Relay the tab's websocket to the viser server, keeping the path (it names the model)."""
    try:
        host.catalog.spec(model_id)
    except Exception:  # noqa: BLE001 - an unknown scene (or any failure to find it) closes the socket
        await ws.close(code=1008)
        return
    port = await asyncio.to_thread(lambda: host.port)
    proto = next((p for p in ws.scope.get("subprotocols", []) if p.startswith("viser-v")), None)
    await ws.accept(subprotocol=proto)
    url = f"ws://127.0.0.1:{port}{SCENE_PREFIX}{model_id}"
    try:
        async with websockets.connect(url, subprotocols=[proto] if proto else None, max_size=None,
                                      compression=None, open_timeout=10) as upstream:
            await _pump(ws, upstream)
    except (OSError, websockets.exceptions.WebSocketException):
        pass
    with contextlib.suppress(Exception):
        await ws.close()


async def _pump(ws: WebSocket, upstream: Any) -> None:
    async def to_viser() -> None:
        while True:
            msg = await ws.receive()
            if msg["type"] == "websocket.disconnect":
                return
            if msg.get("bytes") is not None:
                await upstream.send(msg["bytes"])
            elif msg.get("text") is not None:
                await upstream.send(msg["text"])

    async def to_browser() -> None:
        async for msg in upstream:
            if isinstance(msg, bytes):
                await ws.send_bytes(msg)
            else:
                await ws.send_text(msg)

    tasks = [asyncio.create_task(to_viser()), asyncio.create_task(to_browser())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
