"""What a route needs from its app, as FastAPI dependencies read from ``app.state``.

``create_app`` puts one service, one lesson store, one scene host and one class service on
``app.state``; a route names what it needs by an ``Annotated`` alias::

    @router.get("/models")
    def read_models(service: ServiceDep) -> list[dict]: ...

The functions are ``async`` so that FastAPI calls them on the event loop: a plain ``def``
dependency would send every request through the thread pool first, the cached hot paths
(``POST /api/derive`` of a cached model, ``POST /api/evaluate``) included.

Who asks: ``StudentDep`` is the request's :class:`StudentCookie`, whose :meth:`~StudentCookie.joined`
is the joined student (a :class:`~lagrangelab.classes.identity.Joined`, or ``None`` for anyone
else: a visitor, a bad or closed cookie, a removed student); ``InstructorDep`` is its
:class:`InstructorCookie`, whose :meth:`~InstructorCookie.id` is the instructor id, or 401
``not_signed_in``. A request without the cookie, or with one this server did not sign, is known
on the event loop (no thread, no database: the instructor's is 401 before its route runs); the
session and the student are read when the route asks, in the route's own thread. (Read in a
dependency of their own they took a thread hop of their own: under ``bench/load.py``'s class
load, each hop between the saturated event loop and the thread pool waited about 18 ms p50
each way, twice more per request.) The class services take these identities; no service method
reads a cookie.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from starlette.requests import HTTPConnection

from lagrangelab.api.cookies import INSTRUCTOR_COOKIE, STUDENT_COOKIE
from lagrangelab.app.service import ModelService
from lagrangelab.classes.identity import InstructorId, Joined
from lagrangelab.classes.service import ClassService
from lagrangelab.classes.sessions import INSTRUCTOR, STUDENT
from lagrangelab.classes.teaching import Teaching, not_signed_in
from lagrangelab.lessons.loader import LessonStore
from lagrangelab.scene.hub import SceneHost

__all__ = ["AddressDep", "ClassesDep", "InstructorCookie", "InstructorDep", "LessonsDep", "SceneHostDep", "ServiceDep",
           "StudentCookie", "StudentDep", "TeachingDep", "get_address", "get_classes", "get_instructor",
           "get_instructor_cookie", "get_lessons", "get_scene_host", "get_service", "get_student", "get_teaching"]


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


class StudentCookie:
    """A request's student cookie, resolved to its joined student when the route asks (in the
    route's own thread: the session, then the student and class, are read then, once)."""

    def __init__(self, classes: ClassService, cookie: str | None) -> None:
        self._classes, self._cookie = classes, cookie
        self._read = not cookie  # (no cookie: no one, known without reading)
        self._joined: Joined | None = None

    def joined(self) -> Joined | None:
        """The joined student of the cookie, or None (never an error of the cookie's)."""
        if not self._read:
            self._joined = self._classes.joined(self._classes.sessions.subject(STUDENT, self._cookie))
            self._read = True
        return self._joined


class InstructorCookie:
    """A request's instructor cookie, signed by this server; its instructor id when the route
    asks (in the route's own thread: the session is read then, once)."""

    def __init__(self, classes: ClassService, cookie: str) -> None:
        self._classes, self._cookie = classes, cookie
        self._id: InstructorId | None = None

    def id(self) -> InstructorId:
        """The signed-in instructor's id; 401 ``not_signed_in`` for a closed or expired session."""
        if self._id is None:
            subject = self._classes.sessions.subject(INSTRUCTOR, self._cookie)
            if subject is None:
                raise not_signed_in()
            self._id = int(subject)
        return self._id


async def get_student(request: Request) -> StudentCookie:
    """The request's :class:`StudentCookie` (without the cookie: one that is no one)."""
    return StudentCookie(request.app.state.classes, request.cookies.get(STUDENT_COOKIE))


async def get_instructor_cookie(request: Request) -> InstructorCookie:
    """The request's :class:`InstructorCookie`; 401 ``not_signed_in`` at once without one this
    server signed (no thread, no database)."""
    classes: ClassService = request.app.state.classes
    cookie = request.cookies.get(INSTRUCTOR_COOKIE)
    if cookie is None or not classes.sessions.signed(INSTRUCTOR, cookie):
        raise not_signed_in()
    return InstructorCookie(classes, cookie)


def get_instructor(request: Request) -> InstructorId:
    """The instructor id of the request's instructor cookie; 401 ``not_signed_in`` without one
    (the grid's event stream calls it at each poll: a session closed meanwhile ends it)."""
    return InstructorCookie(request.app.state.classes, request.cookies.get(INSTRUCTOR_COOKIE) or "").id()


ServiceDep = Annotated[ModelService, Depends(get_service)]
LessonsDep = Annotated[LessonStore, Depends(get_lessons)]
SceneHostDep = Annotated[SceneHost, Depends(get_scene_host)]
ClassesDep = Annotated[ClassService, Depends(get_classes)]
TeachingDep = Annotated[Teaching, Depends(get_teaching)]
AddressDep = Annotated[str, Depends(get_address)]
StudentDep = Annotated[StudentCookie, Depends(get_student)]
InstructorDep = Annotated[InstructorCookie, Depends(get_instructor_cookie)]
