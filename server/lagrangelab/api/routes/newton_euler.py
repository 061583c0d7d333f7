"""POST /api/derive/newton-euler: the joint torques by the recursive Newton-Euler route.

The model's Euler-Lagrange derivation comes from the service (cached, in its worker pool); the
recursion, the comparison and the operation counts run in a worker of the same pool, under the
same time limit as a derivation (a built-in under the built-ins' limit). Answers are cached by
model content and parameter values.
"""

from __future__ import annotations

import json
import threading
from collections import OrderedDict
from typing import Any

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field

from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.schemas import ModelSpec
from lagrangelab.app.service import ModelService
from lagrangelab.core.output.newton_euler_json import newton_euler_job, newton_euler_json
from lagrangelab.core.symbolic.newton_euler import refusal

router = APIRouter(prefix="/api", tags=["derive"])

_CACHE: OrderedDict[str, dict[str, Any]] = OrderedDict()
_CACHE_SIZE = 64
_LOCK = threading.Lock()


class NewtonEulerRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: ModelSpec = Field(description="A built-in model id or a model with 'links' (a kinematic tree).")
    params: dict[str, float] | None = Field(default=None, description="Parameter values for the numeric check, by name.")


def _compute(service: ModelService, spec: Any, params: dict[str, float] | None) -> dict[str, Any]:
    key, model = service.load(spec)
    err = refusal(model)
    if err is not None:
        raise err
    model.defaults(params)  # bad parameter names or values: refused before any work
    cache_key = key + json.dumps(params or {}, sort_keys=True)
    with _LOCK:
        hit = _CACHE.get(cache_key)
    if hit is not None:
        return hit
    if service.pool is None:
        d = service.derive(spec)
        out = newton_euler_json(d, d.model.defaults(params))
    else:
        timeout = service.builtin_timeout_s if isinstance(spec, str) else None
        out = service.pool.run(newton_euler_job, (service.derivation_blob(spec), params), timeout_s=timeout)
    with _LOCK:
        _CACHE[cache_key] = out
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return out


@router.post("/derive/newton-euler")
async def create_newton_euler(body: NewtonEulerRequest, service: ServiceDep) -> dict[str, Any]:
    """The recursion's steps, τ(q, q̇, q̈), whether it equals M q̈ + C q̇ + g, and what each route costs.

    422 ``bad_shape`` for a model that is not a kinematic tree or carries more than inertia and
    gravity (constraints, speeds, applied forces, extra potentials), naming which.
    """
    return await run_in_threadpool(_compute, service, body.model, body.params)
