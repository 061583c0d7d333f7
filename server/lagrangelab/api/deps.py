"""What a route needs from its app, as FastAPI dependencies read from ``app.state``.

``create_app`` puts one service, one lesson store, one scene host and one class service on
``app.state``; a route names what it needs by an ``Annotated`` alias::

    @router.get("/models")
    def read_models(service: ServiceDep) -> list[dict]: ...

The functions are ``async`` so that FastAPI calls them on the event loop: a plain ``def``
dependency would send every request through the thread pool first, the cached hot paths
(``POST /api/derive`` of a cached model, ``POST /api/evaluate``) included. :func:`get_student`
answers None on the event loop for a request without the student cookie and reads the class
database in the thread pool only for one with it; :func:`get_instructor` is a plain ``def``
(its routes need the cookie anyway): it runs in the thread pool, as the class routes do.

Who asks: ``StudentDep`` is the joined student of the student cookie (a
:class:`~lagrangelab.classes.identity.Joined`, or ``None`` for anyone else: a visitor, a bad or
closed cookie, a removed student); ``InstructorDep`` is the instructor id of the instructor
cookie, and a request without a valid one is 401 ``not_signed_in`` before its route runs. The
class services take these identities; no service method reads a cookie.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from fastapi.concurrency import run_in_threadpool
from starlette.requests import HTTPConnection

from lagrangelab.api.cookies import INSTRUCTOR_COOKIE, STUDENT_COOKIE
from lagrangelab.app.service import ModelService
from lagrangelab.classes.identity import InstructorId, Joined
from lagrangelab.classes.service import ClassService
from lagrangelab.classes.sessions import INSTRUCTOR, STUDENT
from lagrangelab.classes.teaching import Teaching, not_signed_in
from lagrangelab.lessons.loader import LessonStore
from lagrangelab.scene.hub import SceneHost

__all__ = ["AddressDep", "ClassesDep", "InstructorDep", "LessonsDep", "SceneHostDep", "ServiceDep", "StudentDep",
           "TeachingDep", "get_address", "get_classes", "get_instructor", "get_lessons", "get_scene_host",
           "get_service", "get_student", "get_teaching"]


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


async def get_teaching(request: Request) -> Teaching:
    """The instructors' side of the class service (``app.state.classes.teaching``)."""
    return request.app.state.classes.teaching


async def get_address(request: Request) -> str:
    """The client's address (what the join and sign-in throttles count by)."""
    return request.client.host if request.client else "unknown"


async def get_student(request: Request) -> Joined | None:
    """The joined student of the request's student cookie, or None (never an error). Without
    the cookie (a visitor: most requests) that is known on the event loop, with no thread and
    no database; with one, the session and the student are read in the thread pool."""
    cookie = request.cookies.get(STUDENT_COOKIE)
    if not cookie:
        return None
    classes: ClassService = request.app.state.classes
    return await run_in_threadpool(lambda: classes.joined(classes.sessions.subject(STUDENT, cookie)))


def get_instructor(request: Request) -> InstructorId:
    """The instructor id of the request's instructor cookie; 401 ``not_signed_in`` without one.
    (The grid's event stream calls it again at each poll: a session closed meanwhile ends it.)"""
    classes: ClassService = request.app.state.classes
    subject = classes.sessions.subject(INSTRUCTOR, request.cookies.get(INSTRUCTOR_COOKIE))
    if subject is None:
        raise not_signed_in()
    return int(subject)


ServiceDep = Annotated[ModelService, Depends(get_service)]
LessonsDep = Annotated[LessonStore, Depends(get_lessons)]
SceneHostDep = Annotated[SceneHost, Depends(get_scene_host)]
ClassesDep = Annotated[ClassService, Depends(get_classes)]
TeachingDep = Annotated[Teaching, Depends(get_teaching)]
AddressDep = Annotated[str, Depends(get_address)]
StudentDep = Annotated[Joined | None, Depends(get_student)]
InstructorDep = Annotated[InstructorId, Depends(get_instructor)]
