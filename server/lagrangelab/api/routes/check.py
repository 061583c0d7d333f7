"""POST /api/check and POST /api/hint: is a typed answer identically equal to the derived
expression, and the exercise's hint when the server's rule allows it.

With ``exercise`` the model and target are the exercise's own (from the lessons, on the server),
and a joined student's attempt is stored before the answer is returned (``"recorded": true``).
Hints and worked solutions come only from here, by the rules of
:mod:`lagrangelab.classes.limits`: a joined student's recorded attempts and the class's
settings, or for a visitor who has not joined the wrong tries proven by the signed
``tries_token`` (the ``attempt`` number a browser sends is accepted and ignored).
"""

from fastapi import APIRouter

from lagrangelab.api.deps import ClassesDep, StudentDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.schemas import CheckRequest, HintRequest

router = APIRouter(prefix="/api", tags=["check"], route_class=OneHopRoute)


@router.post("/check")
def create_check(body: CheckRequest, classes: ClassesDep, student: StudentDep) -> dict:
    """Check ``answer`` against ``target``; the feedback names the kind of difference."""
    return classes.check(student.joined(), body.answer, body.exercise, body.model, body.target,
                         tries_token=body.tries_token)


@router.post("/hint")
def create_hint(body: HintRequest, classes: ClassesDep, student: StudentDep) -> dict:
    """The hint of ``exercise`` (HTML) once earned; 403 ``not_yet`` with how many more attempts."""
    return classes.hint(student.joined(), body.exercise, body.tries_token)
