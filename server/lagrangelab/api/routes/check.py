"""POST /api/check: is a typed answer identically equal to the derived expression?"""

from fastapi import APIRouter

from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.schemas import CheckRequest

router = APIRouter(prefix="/api", tags=["check"])


@router.post("/check")
def create_check(body: CheckRequest, service: ServiceDep) -> dict:
    """Check ``answer`` against ``target``; the feedback names the kind of difference."""
    result = service.check_answer(body.model, body.target, body.answer)  # in a worker, time-limited
    return {"correct": result.correct, "feedback": result.feedback, "kind": result.kind}
