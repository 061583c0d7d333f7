"""What a route needs from its app, as FastAPI dependencies read from ``app.state``.

``create_app`` puts one service, one lesson store, one scene host and one class service on
``app.state``; a route names what it needs by an ``Annotated`` alias::

    @router.get("/models")
    def read_models(service: ServiceDep) -> list[dict]: ...

The functions are ``async`` so that FastAPI calls them on the event loop: a plain ``def``
dependency would send every request through the thread pool first, the cached hot paths
(``POST /api/derive`` of a cached model, ``POST /api/evaluate``) included.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from starlette.requests import HTTPConnection

from lagrangelab.app.service import ModelService
from lagrangelab.classes.service import ClassService
from lagrangelab.lessons.loader import LessonStore
from lagrangelab.scene.hub import SceneHost

__all__ = ["ClassesDep", "LessonsDep", "SceneHostDep", "ServiceDep", "get_classes", "get_lessons",
           "get_scene_host", "get_service"]


async def get_service(request: Request) -> ModelService:
    """The app's :class:`~lagrangelab.app.service.ModelService` (``app.state.service``)."""
    return request.app.state.service


async def get_lessons(request: Request) -> LessonStore:
    """The app's lesson store (``app.state.lessons``)."""
    return request.app.state.lessons


async def get_scene_host(connection: HTTPConnection) -> SceneHost:
    """The app's 3D scene host (``app.state.scene_host``); an ``HTTPConnection`` so that the
    websocket relay can ask for it too."""
    return connection.app.state.scene_host


async def get_classes(request: Request) -> ClassService:
    """The app's class service (``app.state.classes``): students, instructors, attempts."""
    return request.app.state.classes


ServiceDep = Annotated[ModelService, Depends(get_service)]
LessonsDep = Annotated[LessonStore, Depends(get_lessons)]
SceneHostDep = Annotated[SceneHost, Depends(get_scene_host)]
ClassesDep = Annotated[ClassService, Depends(get_classes)]
