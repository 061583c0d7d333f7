"""POST /api/check: is a typed answer identically equal to the derived expression?

With ``exercise`` the model and target are the exercise's own (from the lessons, on the server),
and a joined student's attempt is stored before the answer is returned (``"recorded": true``).
"""

from fastapi import APIRouter, Request

from lagrangelab.api.cookies import STUDENT_COOKIE
from lagrangelab.api.deps import ClassesDep
from lagrangelab.api.schemas import CheckRequest

router = APIRouter(prefix="/api", tags=["check"])


@router.post("/check")
def create_check(body: CheckRequest, request: Request, classes: ClassesDep) -> dict:
    """Check ``answer`` against ``target``; the feedback names the kind of difference."""
    return classes.check(request.cookies.get(STUDENT_COOKIE), body.answer, body.exercise, body.model, body.target)
