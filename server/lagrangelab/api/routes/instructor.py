"""The instructor's endpoints: sign-in, classes, the live grid, settings, grades, wrong answers,
a student's history, managing students, the join code, co-instructors and deadlines.

Each takes the instructor from ``InstructorDep`` (``api/deps.py``: without an instructor cookie
this server signed it is 401 ``not_signed_in`` before the route runs; the session is read, and a
closed one is 401, when the route asks for ``instructor.id()``, its first call) and calls
:class:`~lagrangelab.classes.teaching.Teaching` (``TeachingDep``); another instructor's class is
404 ``unknown_class``, exactly as a code that does not exist.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator, Callable
from typing import Any

from fastapi import APIRouter, Query, Request, Response
from fastapi.responses import StreamingResponse
from starlette.concurrency import run_in_threadpool

from lagrangelab.api.cookies import close_session, open_session
from lagrangelab.api.deps import AddressDep, ClassesDep, InstructorDep, TeachingDep, get_instructor
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.schemas import (
    AssignmentRequest,
    ClassSettingsRequest,
    CoInstructorRequest,
    LoginRequest,
    MergeRequest,
    NewClassRequest,
    StudentEditRequest,
)
from lagrangelab.api.stream_compression import compressed_events
from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.sessions import INSTRUCTOR

router = APIRouter(prefix="/api/instructor", tags=["instructor"], route_class=OneHopRoute)

#: the events stream looks for changes this often, and sends a comment when idle this long
POLL_S = 1.0
HEARTBEAT_S = 15.0
NO_STORE = {"cache-control": "no-store"}


@router.post("/login")
def create_login(body: LoginRequest, request: Request, response: Response, classes: ClassesDep,
                 address: AddressDep) -> dict[str, Any]:
    """Sign in; 401 ``bad_credentials``, 429 ``too_many_attempts`` past 10 failures a minute."""
    answer, instructor = classes.teaching.login(body.email, body.password, address)
    open_session(request, response, classes.sessions, INSTRUCTOR, str(instructor))
    return answer


@router.post("/logout")
def delete_login(request: Request, response: Response, classes: ClassesDep) -> dict[str, Any]:
    close_session(request, response, classes.sessions, INSTRUCTOR)
    return {"signed_out": True}


@router.get("/me")
def read_instructor(teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    """Who is signed in (401 ``not_signed_in`` if nobody)."""
    return teaching.whoami(instructor.id())


@router.get("/classes")
def read_classes(response: Response, teaching: TeachingDep, instructor: InstructorDep) -> list[dict[str, Any]]:
    response.headers.update(NO_STORE)
    return teaching.classes(instructor.id())


@router.post("/classes", status_code=201)
def create_class(body: NewClassRequest, teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    return teaching.create_class(instructor.id(), body.title)


@router.get("/classes/{code}")
def read_class(code: str, response: Response, teaching: TeachingDep, instructor: InstructorDep,
               since: str | None = Query(default=None, max_length=80,
                                         description="The cursor of the last grid: unchanged → only {changed: false}"),
               removed: bool = Query(default=False, description="Also list removed (and merged) students.")) -> dict[str, Any]:
    """The grid of students × exercises with its ``cursor``; poll with ``?since=<cursor>``."""
    response.headers.update(NO_STORE)
    return teaching.grid(instructor.id(), code, since, removed)


@router.patch("/classes/{code}")
def update_class(code: str, body: ClassSettingsRequest, teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    """Change ``max_attempts`` (null: no limit), ``hint_after``, ``solution_after``, ``join_open``,
    ``student_id_rule``, ``archived``."""
    return teaching.update_class(instructor.id(), code, body.model_dump(include=body.model_fields_set))


@router.get("/classes/{code}/grades.csv", response_class=Response)
def read_grades(code: str, teaching: TeachingDep, instructor: InstructorDep,
                fmt: str = Query(default="plain", alias="format", max_length=16,
                                    description="plain, canvas (gradebook import) or moodle (grade import)")) -> Response:
    """One row a student: the full grade file, or Canvas's or Moodle's import form."""
    name, text = teaching.grades(instructor.id(), code, fmt)
    return Response(text, media_type="text/csv; charset=utf-8",
                    headers={"content-disposition": f'attachment; filename="{name}"', **NO_STORE})


@router.get("/classes/{code}/exercises/{exercise_id}")
def read_exercise(code: str, exercise_id: str, teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    """Attempts, students who solved it, and the most common wrong answers with their kind."""
    return teaching.exercise(instructor.id(), code, exercise_id)


@router.get("/classes/{code}/students/{student_id}")
def read_student(code: str, student_id: str, response: Response, teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    """A student (removed ones too) and every attempt of theirs in time order; 404 ``unknown_student``."""
    response.headers.update(NO_STORE)
    return teaching.student(instructor.id(), code, student_id)


@router.patch("/classes/{code}/students/{student_id}")
def update_student(code: str, student_id: str, body: StudentEditRequest, teaching: TeachingDep,
                   instructor: InstructorDep) -> dict[str, Any]:
    """Rename a student and/or set their student number; 409 ``name_taken``."""
    return teaching.edit_student(instructor.id(), code, student_id, body.model_dump(include=body.model_fields_set))


@router.delete("/classes/{code}/students/{student_id}")
def delete_student(code: str, student_id: str, teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    """Remove a student: their attempts are kept and marked, they can no longer resume."""
    return teaching.remove_student(instructor.id(), code, student_id)


@router.post("/classes/{code}/students/{student_id}/resume-key")
def create_resume_key(code: str, student_id: str, response: Response,
                      teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    """A new resume key for the student (to hand over); the old one stops working."""
    response.headers.update(NO_STORE)
    return teaching.new_resume_key(instructor.id(), code, student_id)


@router.post("/classes/{code}/students/{student_id}/merge")
def merge_student(code: str, student_id: str, body: MergeRequest, teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    """Merge this duplicate into ``into`` (same class): attempts move, the duplicate is removed."""
    return teaching.merge_student(instructor.id(), code, student_id, body.into)


@router.post("/classes/{code}/code")
def rotate_code(code: str, teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    """A new join code; the old one is 404 ``unknown_class`` from now on."""
    return teaching.rotate_code(instructor.id(), code)


@router.get("/classes/{code}/instructors")
def read_instructors(code: str, teaching: TeachingDep, instructor: InstructorDep) -> list[dict[str, str]]:
    """The owner and the co-instructors: ``[{"email", "role"}]``."""
    return teaching.instructors(instructor.id(), code)


@router.post("/classes/{code}/instructors")
def create_instructor(code: str, body: CoInstructorRequest, teaching: TeachingDep, instructor: InstructorDep) -> list[dict[str, str]]:
    """Add a co-instructor (an existing account; 404 ``unknown_instructor``)."""
    return teaching.add_instructor(instructor.id(), code, body.email)


@router.delete("/classes/{code}/instructors/{email}")
def delete_instructor(code: str, email: str, teaching: TeachingDep, instructor: InstructorDep) -> list[dict[str, str]]:
    """Take a co-instructor off the class."""
    return teaching.remove_instructor(instructor.id(), code, email)


@router.get("/classes/{code}/assignments")
def read_assignments(code: str, teaching: TeachingDep, instructor: InstructorDep) -> list[dict[str, Any]]:
    """``[{"slug", "title", "due", "due_utc", "time_zone"}]``, earliest due first."""
    return teaching.list_assignments(instructor.id(), code)


@router.put("/classes/{code}/assignments/{slug}")
def update_assignment(code: str, slug: str, body: AssignmentRequest, teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    """Assign a lesson with its due time; 404 ``unknown_lesson``, 422 for an unknown time zone."""
    return teaching.assign(instructor.id(), code, slug, body.due, body.time_zone)


@router.delete("/classes/{code}/assignments/{slug}")
def delete_assignment(code: str, slug: str, teaching: TeachingDep, instructor: InstructorDep) -> dict[str, Any]:
    return teaching.unassign(instructor.id(), code, slug)


@router.get("/classes/{code}/events", response_class=StreamingResponse)
async def read_class_events(code: str, request: Request, teaching: TeachingDep) -> StreamingResponse:
    """Server-sent events: ``grid`` (as ``GET /classes/{code}``) at once and whenever it changes,
    ``error`` (the error body) when the session ends. Each replica polls the database, so a
    change stored by any replica arrives."""
    def grid(cursor: str | None = None) -> dict[str, Any]:  # the session is looked up at each poll
        return teaching.grid(get_instructor(request), code, cursor)

    first = await run_in_threadpool(grid)  # 401/404 before the stream starts
    body, headers = compressed_events(request, _grid_events(grid, first))  # (each event flushed whole)
    return StreamingResponse(body, media_type="text/event-stream",
                             headers={"x-accel-buffering": "no", **NO_STORE, **headers})


async def _grid_events(grid: Callable[[str | None], dict[str, Any]], first: dict[str, Any]) -> AsyncIterator[str]:
    yield f"event: grid\ndata: {json.dumps(first)}\n\n"
    cursor, idle = first["cursor"], 0.0
    while True:
        await asyncio.sleep(POLL_S)
        try:
            update = await run_in_threadpool(grid, cursor)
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
