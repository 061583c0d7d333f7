"""POST /api/simulate and POST /api/inverse-dynamics.

``simulate`` hands a model registered in ``service.simulators`` (the mobile robot, the
differential drive) to its own simulator before validating anything else, since those take
other fields (``nu0``, ``pose0``); every other request is validated by :class:`SimulateRequest`.
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ...mechanics.errors import ModelError
from ...mechanics.simulation import (
    inverse_dynamics,
    inverse_dynamics_csv,
    simulate,
    to_csv,
    to_json,
)
from ...service import ModelService
from ..deps import ServiceDep
from ..schemas import ModelSpec

router = APIRouter(prefix="/api", tags=["simulate"])

Number = Annotated[float, Field(allow_inf_nan=False)]
State = (Annotated[list[Number], Field(max_length=64)]
         | Annotated[list[Annotated[list[Number], Field(max_length=64)]], Field(max_length=1000)])
Expression = Annotated[str, Field(max_length=4000)] | Number
Seconds = Annotated[float, Field(gt=0, le=1e6, allow_inf_nan=False)]


class SimulateRequest(BaseModel):
    """Body of ``POST /api/simulate`` (see the contract)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{
        "model": "two_link_arm", "q0": [0.5, 0.0], "qdot0": [0.0, 0.0],
        "inputs": ["-20*(q1 - 1) - 4*q1_dot", "0"], "t_final": 2.0, "dt": 0.001, "integrator": "rk4", "samples": 5,
    }]})
    model: ModelSpec = Field(description="A built-in model id or a model in the model format.")
    params: dict[str, Number] | None = Field(default=None, description="Overrides of parameter defaults, by name.")
    q0: State = Field(description="Initial coordinates, or a list of them for a batch.")
    qdot0: State = Field(description="Initial rates, or a list of them for a batch.")
    inputs: list[Expression] | None = Field(default=None, max_length=12, description="One expression of t, q, rates per model input (default zeros).")
    t_final: Seconds = Field(description="Duration in seconds; t_final/dt must be a whole number.")
    dt: Seconds = Field(description="Step (and sample spacing) in seconds.")
    integrator: Literal["euler", "semi_implicit_euler", "rk4", "dop853"] = "rk4"
    rtol: Annotated[float, Field(ge=1e-13, le=1.0)] | None = Field(default=None, description="dop853 only (default 1e-10).")
    atol: Annotated[float, Field(gt=0, le=1.0)] | None = Field(default=None, description="dop853 only (default 1e-12).")
    samples: Annotated[int, Field(ge=2, le=200_001)] | None = Field(default=None, description="The most points to return, evenly spaced (first and last included).")
    format: Literal["json", "csv"] = "json"
    stabilization: Annotated[float, Field(ge=0, le=1e4, allow_inf_nan=False)] | None = Field(
        default=None, description="Constrained models: Baumgarte's ω in 1/s (drift decays like a critically damped "
                                  "oscillator of that rate; keep ω·dt well below 1). Default none.")


class InverseDynamicsRequest(BaseModel):
    """Body of ``POST /api/inverse-dynamics``."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{
        "model": "pendulum", "trajectory": ["0.8*sin(2*t)"], "t_final": 6.0, "dt": 0.005, "samples": 7,
        "round_trip": True, "plant_params": {"m": 1.5}, "feedback": [100, 20],
    }]})
    model: ModelSpec
    params: dict[str, Number] | None = None
    trajectory: list[Expression] = Field(max_length=64, description="q*(t): one expression of t per coordinate.")
    t_final: Seconds
    dt: Seconds
    round_trip: bool = Field(default=False, description="Also replay the computed τ open loop and report the drift.")
    integrator: Literal["rk4", "dop853"] = Field(default="rk4", description="Integrator of the round trip.")
    samples: Annotated[int, Field(ge=2, le=200_001)] | None = None
    plant_params: dict[str, Number] | None = Field(
        default=None, description="Round trip only: parameter overrides of the robot the torques are sent to (τ keeps "
                                  "'params'), e.g. a heavier payload: what a model error does to feed-forward control.")
    feedback: Annotated[list[Annotated[float, Field(ge=0, le=1e6, allow_inf_nan=False)]], Field(min_length=2, max_length=2)] | None = Field(
        default=None, description="Round trip only: PD gains [k_p, k_d] added to the feed-forward, "
                                  "τ = τ* + k_p (q* − q) + k_d (q̇* − q̇), on every coordinate.")
    format: Literal["json", "csv"] = "json"


def _model_name(spec: Any) -> str | None:
    if isinstance(spec, str):
        return spec
    if isinstance(spec, dict) and isinstance(spec.get("name"), str):
        return spec["name"]
    return None


def _run_simulation(service: ModelService, payload: Any) -> Any:
    if isinstance(payload, dict):
        custom = service.simulators.get(_model_name(payload.get("model")) or "")
        if custom is not None:
            return custom(payload)
    try:
        body = SimulateRequest.model_validate(payload)
    except ValidationError as exc:
        raise RequestValidationError([dict(e, loc=("body", *e["loc"])) for e in exc.errors()]) from None
    num = service.numeric(body.model, body.params)
    result = simulate(
        num, body.q0, body.qdot0, body.inputs, t_final=body.t_final, dt=body.dt,
        integrator=body.integrator, rtol=body.rtol, atol=body.atol, samples=body.samples,
        stabilization=body.stabilization or 0.0,
    )
    if body.format == "csv":
        return _csv_download(to_csv(result, num), num, "simulation")
    return to_json(result)


def _csv_download(text: str, num: Any, what: str) -> Response:
    name = re.sub(r"[^A-Za-z0-9_-]", "_", num.derivation.model.name or "model")[:64]
    headers = {"Content-Disposition": f'attachment; filename="{name}_{what}.csv"'}
    return Response(text, media_type="text/csv", headers=headers)


@router.post(
    "/simulate",
    openapi_extra={"requestBody": {"required": True, "content": {"application/json": {"schema": SimulateRequest.model_json_schema()}}}},
    responses={200: {"content": {"text/csv": {}}, "description": "JSON arrays, or CSV when format is 'csv'."}},
)
async def create_simulation(request: Request, service: ServiceDep) -> Any:
    """Integrate the forward dynamics from q0, q̇0 (one state or a batch); samples at t = k·dt."""
    try:
        payload = await request.json()
    except ValueError:
        raise ModelError("parse_error", "The request body is not valid JSON.", "") from None
    return await run_in_threadpool(_run_simulation, service, payload)


@router.post(
    "/inverse-dynamics",
    responses={200: {"content": {"text/csv": {}}, "description": "JSON arrays, or CSV when format is 'csv'."}},
)
def create_inverse_dynamics(body: InverseDynamicsRequest, service: ServiceDep) -> Any:
    """τ = M(q) q̈ + h(q, q̇, t) along a trajectory q*(t) given as expressions of t."""
    num = service.numeric(body.model, body.params)
    result = inverse_dynamics(
        num, body.trajectory, t_final=body.t_final, dt=body.dt, round_trip=body.round_trip,
        integrator=body.integrator, samples=body.samples, plant=_plant(service, body),
        feedback=tuple(body.feedback) if body.feedback is not None else None,
    )
    view = service.inverse_views.get(num.derivation.model.name or "")
    if view is not None:
        view(num, result)
    if body.format == "csv":
        return _csv_download(inverse_dynamics_csv(result, num), num, "inverse_dynamics")
    return to_json(result)


def _plant(service: ModelService, body: InverseDynamicsRequest) -> Any:
    """The numerics of the robot the round trip's torques are sent to (None: the model itself);
    a bad override is reported under ``plant_params``."""
    if body.plant_params is None:
        return None
    try:
        return service.numeric(body.model, {**(body.params or {}), **body.plant_params})
    except ModelError as err:
        err.where = "plant_params" + err.where.removeprefix("params") if err.where.startswith("params") else err.where
        raise
