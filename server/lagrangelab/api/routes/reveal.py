"""POST /api/reveal: a student opens a gated derivation before attempting its exercise.

A derive block that shows an exercise's answer is served with ``gate`` (the exercise's id) and
the page keeps it closed until the student has attempted that exercise, or presses Reveal. Reveal
calls this endpoint: for a joined student the reveal is recorded (the instructor sees the exercise
as "revealed"), for anyone else it is a no-op. An id that is not an exercise of the course is a
404 ``unknown_exercise``.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field

from lagrangelab.api.deps import ClassesDep, StudentDep
from lagrangelab.api.one_hop import OneHopRoute

router = APIRouter(prefix="/api", tags=["lessons"], route_class=OneHopRoute)


class RevealRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    exercise: str = Field(max_length=80, description="The id of the exercise whose gated derivation is opened.")


@router.post("/reveal")
def create_reveal(body: RevealRequest, classes: ClassesDep, student: StudentDep) -> dict[str, Any]:
    """Open the derivation gated by ``exercise``: ``{"recorded": true}`` for a joined student
    (stored before the answer), ``{"recorded": false}`` otherwise."""
    return {"exercise": body.exercise, "recorded": classes.reveal(student.joined(), body.exercise)}
