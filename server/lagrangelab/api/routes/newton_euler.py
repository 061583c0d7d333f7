"""POST /api/derive/newton-euler: the joint torques by the recursive Newton-Euler route.

The model's Euler-Lagrange derivation comes from the service (cached, in its worker pool); the
recursion, the comparison and the operation counts run in a worker of the same pool, under the
same time limit as a derivation (a built-in under the built-ins' limit). Answers are cached by
model content and parameter values (:mod:`lagrangelab.app.newton_euler`).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field

from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.schemas import ModelSpec

router = APIRouter(prefix="/api", tags=["derive"], route_class=OneHopRoute)


class NewtonEulerRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: ModelSpec = Field(description="A built-in model id or a model with 'links' (a kinematic tree).")
    params: dict[str, float] | None = Field(default=None, description="Parameter values for the numeric check, by name.")


@router.post("/derive/newton-euler")
async def create_newton_euler(body: NewtonEulerRequest, service: ServiceDep) -> dict[str, Any]:
    """The recursion's steps, τ(q, q̇, q̈), whether it equals M q̈ + C q̇ + g, and what each route costs.

    422 ``bad_shape`` for a model that is not a kinematic tree or carries more than inertia and
    gravity (constraints, speeds, applied forces, extra potentials), naming which.
    """
    return await run_in_threadpool(service.newton_euler.answer, body.model, body.params)
