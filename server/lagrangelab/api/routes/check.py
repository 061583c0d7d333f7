"""POST /api/check: is a typed answer identically equal to the derived expression?

With ``exercise`` the model and target are the exercise's own (from the lessons, on the server),
and a joined student's attempt is stored before the answer is returned (``"recorded": true``).
From the third wrong answer on the reply carries the exercise's worked solution (``solution``,
HTML with TeX for KaTeX): a study aid, not an exam guard (a student who has not joined counts
their attempts in the browser).
"""

from fastapi import APIRouter, Request

from lagrangelab.api.cookies import STUDENT_COOKIE
from lagrangelab.api.deps import ClassesDep, LessonsDep
from lagrangelab.api.schemas import CheckRequest
from lagrangelab.core.errors import ModelError

router = APIRouter(prefix="/api", tags=["check"])

#: the wrong answers after which an exercise's worked solution is sent
SOLUTION_AFTER = 3


@router.post("/check")
def create_check(body: CheckRequest, request: Request, classes: ClassesDep, lessons: LessonsDep) -> dict:
    """Check ``answer`` against ``target``; the feedback names the kind of difference."""
    out = classes.check(request.cookies.get(STUDENT_COOKIE), body.answer, body.exercise, body.model, body.target)
    if body.exercise is not None and _wrong_answers(out, body.attempt) >= SOLUTION_AFTER:
        solution = _solution(lessons, body)
        if solution is not None:
            out["solution"] = solution
    return out


def _wrong_answers(out: dict, attempt: int | None) -> int:
    """Wrong answers so far, this one included: the server's count for a joined student, else the
    browser's ``attempt``."""
    if out.get("recorded"):
        return int(out.get("attempts", 0)) - (1 if out["correct"] else 0)
    if attempt is None:
        return 0
    return attempt - 1 + (0 if out["correct"] else 1)


def _solution(lessons: object, body: CheckRequest) -> str | None:
    try:
        _, block, secret = lessons.library().exercise(body.exercise)
    except ModelError:
        return None  # not a lesson exercise (or not one with a stable id)
    same = (body.model is None or block.get("model") == body.model) and (body.target is None or block.get("target") == body.target)
    return secret.get("solution_html") if same else None
