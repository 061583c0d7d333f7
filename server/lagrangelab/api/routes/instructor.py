"""The instructor's endpoints: sign-in, classes, the live grid, settings, grades, wrong answers.

Without the instructor cookie each is 401 ``not_signed_in``; another instructor's class is 404
``unknown_class``, exactly as a code that does not exist.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from typing import Any

from fastapi import APIRouter, Query, Request, Response
from fastapi.responses import StreamingResponse
from starlette.concurrency import run_in_threadpool

from lagrangelab.api.cookies import INSTRUCTOR_COOKIE, clear_session_cookie, set_session_cookie
from lagrangelab.api.deps import ClassesDep
from lagrangelab.api.schemas import ClassSettingsRequest, LoginRequest, NewClassRequest
from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.service import ClassService
from lagrangelab.classes.sessions import INSTRUCTOR

router = APIRouter(prefix="/api/instructor", tags=["instructor"])

#: the events stream looks for changes this often, and sends a comment when idle this long
POLL_S = 1.0
HEARTBEAT_S = 15.0
NO_STORE = {"cache-control": "no-store"}


def _cookie(request: Request) -> str | None:
    return request.cookies.get(INSTRUCTOR_COOKIE)


@router.post("/login")
def create_login(body: LoginRequest, request: Request, response: Response, classes: ClassesDep) -> dict[str, Any]:
    """Sign in; 401 ``bad_credentials``, 429 ``too_many_attempts`` past 10 failures a minute."""
    address = request.client.host if request.client else "unknown"
    answer, cookie = classes.login(body.email, body.password, address, _cookie(request))
    set_session_cookie(request, response, INSTRUCTOR, cookie)
    return answer


@router.post("/logout")
def delete_login(request: Request, response: Response, classes: ClassesDep) -> dict[str, Any]:
    classes.logout(_cookie(request))
    clear_session_cookie(request, response, INSTRUCTOR)
    return {"signed_out": True}


@router.get("/me")
def read_instructor(request: Request, classes: ClassesDep) -> dict[str, Any]:
    """Who is signed in (401 ``not_signed_in`` if nobody)."""
    return classes.whoami(_cookie(request))


@router.get("/classes")
def read_classes(request: Request, response: Response, classes: ClassesDep) -> list[dict[str, Any]]:
    response.headers.update(NO_STORE)
    return classes.classes(_cookie(request))


@router.post("/classes", status_code=201)
def create_class(body: NewClassRequest, request: Request, classes: ClassesDep) -> dict[str, Any]:
    return classes.create_class(_cookie(request), body.title)


@router.get("/classes/{code}")
def read_class(code: str, request: Request, response: Response, classes: ClassesDep,
               since: str | None = Query(default=None, max_length=80,
                                         description="The cursor of the last grid: unchanged → only {changed: false}")) -> dict[str, Any]:
    """The grid of students × exercises with its ``cursor``; poll with ``?since=<cursor>``."""
    response.headers.update(NO_STORE)
    return classes.grid(_cookie(request), code, since)


@router.patch("/classes/{code}")
def update_class(code: str, body: ClassSettingsRequest, request: Request, classes: ClassesDep) -> dict[str, Any]:
    """Change ``max_attempts`` (null: no limit) and/or ``hint_after``."""
    return classes.update_class(_cookie(request), code, body.model_dump(include=body.model_fields_set))


@router.get("/classes/{code}/grades.csv", response_class=Response)
def read_grades(code: str, request: Request, classes: ClassesDep) -> Response:
    """``student,student_id,<exercise ids…>,solved,percent``, one row a student."""
    name, text = classes.grades(_cookie(request), code)
    return Response(text, media_type="text/csv; charset=utf-8",
                    headers={"content-disposition": f'attachment; filename="{name}"', **NO_STORE})


@router.get("/classes/{code}/exercises/{exercise_id}")
def read_exercise(code: str, exercise_id: str, request: Request, classes: ClassesDep) -> dict[str, Any]:
    """Attempts, students who solved it, and the most common wrong answers with their kind."""
    return classes.exercise(_cookie(request), code, exercise_id)


@router.get("/classes/{code}/events", response_class=StreamingResponse)
async def read_class_events(code: str, request: Request, classes: ClassesDep) -> StreamingResponse:
    """Server-sent events: ``grid`` (as ``GET /classes/{code}``) at once and whenever it changes,
    ``error`` (the error body) when the session ends. Each replica polls the database, so a
    change stored by any replica arrives."""
    cookie = _cookie(request)
    first = await run_in_threadpool(classes.grid, cookie, code)  # 401/404 before the stream starts
    return StreamingResponse(_grid_events(classes, cookie, code, first), media_type="text/event-stream",
                             headers={"x-accel-buffering": "no", **NO_STORE})


async def _grid_events(classes: ClassService, cookie: str | None, code: str, grid: dict[str, Any]) -> AsyncIterator[str]:
    yield f"event: grid\ndata: {json.dumps(grid)}\n\n"
    cursor, idle = grid["cursor"], 0.0
    while True:
        await asyncio.sleep(POLL_S)
        try:
            update = await run_in_threadpool(classes.grid, cookie, code, cursor)
        except ClassError as err:
            yield f"event: error\ndata: {json.dumps({'detail': err.as_dict()})}\n\n"
            return
        if update["changed"]:
            cursor, idle = update["cursor"], 0.0
            yield f"event: grid\ndata: {json.dumps(update)}\n\n"
        else:
            idle += POLL_S
            if idle >= HEARTBEAT_S:
                idle = 0.0
                yield ": no change\n\n"
