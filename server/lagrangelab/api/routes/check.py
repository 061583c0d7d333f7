"""POST /api/check: is a typed answer identically equal to the derived expression?

A lesson page also names the exercise and the attempt; from the third wrong answer on the reply
carries the exercise's worked solution (``solution``, HTML with TeX for KaTeX). That is a study
aid, not an exam guard: the count is kept by the browser.
"""

from fastapi import APIRouter

from lagrangelab.api.deps import LessonsDep, ServiceDep
from lagrangelab.api.schemas import CheckRequest
from lagrangelab.core.errors import ModelError

router = APIRouter(prefix="/api", tags=["check"])

#: the wrong answers after which an exercise's worked solution is sent
SOLUTION_AFTER = 3


@router.post("/check")
def create_check(body: CheckRequest, service: ServiceDep, lessons: LessonsDep) -> dict:
    """Check ``answer`` against ``target``; the feedback names the kind of difference."""
    result = service.check_answer(body.model, body.target, body.answer)  # in a worker, time-limited
    out = {"correct": result.correct, "feedback": result.feedback, "kind": result.kind}
    if body.exercise is not None and body.attempt is not None:
        wrong = body.attempt - 1 + (0 if result.correct else 1)  # wrong answers including this one
        if wrong >= SOLUTION_AFTER:
            try:
                _, block, secret = lessons.library().exercise(body.exercise)
            except ModelError:
                return out  # not a lesson exercise (or not one with a stable id): the check alone
            if "solution_html" in secret and block.get("model") == body.model and block.get("target") == body.target:
                out["solution"] = secret["solution_html"]
    return out
