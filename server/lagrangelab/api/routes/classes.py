"""A student in a class: POST /api/class/join, GET /api/me, POST /api/class/leave."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response

from lagrangelab.api.cookies import close_session, open_session
from lagrangelab.api.deps import AddressDep, ClassesDep, StudentDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.schemas import JoinRequest
from lagrangelab.classes.sessions import STUDENT

router = APIRouter(prefix="/api", tags=["classes"], route_class=OneHopRoute)


@router.post("/class/join")
def create_membership(body: JoinRequest, request: Request, response: Response, classes: ClassesDep,
                      address: AddressDep) -> dict[str, Any]:
    """Join a class by its code (or continue as yourself with ``resume_key``); sets the student cookie."""
    answer, joined = classes.join(body.code, body.name, body.resume_key, body.model_dump()["progress"],
                                  address=address, student_number=body.student_number)
    open_session(request, response, classes.sessions, STUDENT, joined.student.id)
    response.headers["cache-control"] = "no-store"
    return answer


@router.get("/me")
def read_me(response: Response, classes: ClassesDep, student: StudentDep) -> dict[str, Any]:
    """The joined student's class and own progress (401 ``not_joined`` otherwise)."""
    response.headers["cache-control"] = "no-store"
    return classes.me(student.joined())


@router.post("/class/leave")
def delete_membership(request: Request, response: Response, classes: ClassesDep) -> dict[str, Any]:
    """Sign this browser out of its class (the answers stay recorded)."""
    close_session(request, response, classes.sessions, STUDENT)
    return {"left": True}
