"""POST /api/lqr: the LQR gain of a model about an equilibrium at rest."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool

from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.schemas import LqrRequest
from lagrangelab.core.numeric.lqr import lqr
from lagrangelab.core.numeric.output import to_json
from lagrangelab.core.symbolic.extensions import simulator_form

router = APIRouter(prefix="/api", tags=["control"], route_class=OneHopRoute)


@router.post("/lqr")
async def create_lqr(body: LqrRequest, service: ServiceDep) -> Any:
    """K, S, the closed-loop eigenvalues, A and B about (q_eq, 0, u_eq); 422 ``not_equilibrium``."""

    def solve() -> Any:
        # the form a simulation runs in, so a model in speeds is refused as its controllers are
        num = service.numeric(body.model, body.params, form=simulator_form(service.derive(body.model)))
        return to_json(lqr(num, body.q_eq, body.Q, body.R, body.u_eq, body.actuated))

    return await run_in_threadpool(solve)
