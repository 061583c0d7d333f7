"""POST /api/check: is a typed answer identically equal to the derived expression?"""

from fastapi import APIRouter

from ...mechanics.check import check_answer
from ...service import service
from ..schemas import CheckRequest

router = APIRouter(prefix="/api", tags=["check"])


@router.post("/check")
def create_check(body: CheckRequest) -> dict:
    """Check ``answer`` against ``target``; the feedback names the kind of difference."""
    result = check_answer(service.derive(body.model), body.target, body.answer)
    return {"correct": result.correct, "feedback": result.feedback, "kind": result.kind}
