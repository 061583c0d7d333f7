"""POST /api/simulate and POST /api/inverse-dynamics.

One path for every model: the extension registry says which form a model runs in
(``extensions.simulator_form``): a model that declares speeds (the mobile robot, the differential
drive, a user's hovercraft) is simulated in its speed form, state (q, ν), from ``q0``/``nu0``
(or ``qdot0``, read by that form's start reader, ``extension_adapters.STARTS``); any other in
(q, q̇). The result gains the aliases the extensions name (a planar body's ``pose``). What a
model is called changes nothing.
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.quick_calls import CallTimes, timed
from lagrangelab.api.schemas import ModelSpec
from lagrangelab.app.service import ModelService
from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.extension_adapters import start_reader
from lagrangelab.core.numeric.integrators import INTEGRATORS, ROUND_TRIP
from lagrangelab.core.numeric.simulation import (
    inverse_dynamics,
    inverse_dynamics_csv,
    quick_loop_in_memory,
    simulate,
    time_steps,
    to_csv,
    to_json,
)
from lagrangelab.core.numeric.state_names import evaluate_quantities
from lagrangelab.core.numeric.switch import simulate_with_controller
from lagrangelab.core.symbolic.extensions import COORDINATES, output_aliases, simulator_form

router = APIRouter(prefix="/api", tags=["simulate"], route_class=OneHopRoute)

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
    q0: State | None = Field(default=None, description="Initial coordinates, or a list of them for a batch "
                                                       "(required unless the model has speeds; then zeros by default).")
    qdot0: State | None = Field(default=None, description="Initial rates, or a list of them for a batch.")
    nu0: State | None = Field(default=None, description="Models with speeds: the initial speeds ν (or, with "
                                                        "constraints, only the independent ones); default zeros.")
    pose0: State | None = Field(default=None, description="The mobile robot's name for q0 (X, Y, psi).")
    inputs: list[Expression] | None = Field(default=None, max_length=12, description="One expression of t, q, rates per model input (default zeros).")
    t_final: Seconds = Field(description="Duration in seconds; t_final/dt must be a whole number.")
    dt: Seconds = Field(description="Step (and sample spacing) in seconds.")
    integrator: Literal[INTEGRATORS] = "rk4"  # type: ignore[valid-type]
    rtol: Annotated[float, Field(ge=1e-13, le=1.0)] | None = Field(default=None, description="dop853 only (default 1e-10).")
    atol: Annotated[float, Field(gt=0, le=1.0)] | None = Field(default=None, description="dop853 only (default 1e-12).")
    samples: Annotated[int, Field(ge=2, le=200_001)] | None = Field(default=None, description="The most points to return, evenly spaced (first and last included).")
    format: Literal["json", "csv"] = "json"
    stabilization: Annotated[float, Field(ge=0, le=1e4, allow_inf_nan=False)] | None = Field(
        default=None, description="Constrained models: Baumgarte's ω in 1/s (drift decays like a critically damped "
                                  "oscillator of that rate; keep ω·dt well below 1). Default none.")
    controller: dict[str, Any] | None = Field(
        default=None, description="Feedback: {\"kind\": \"pd_gravity\" | \"computed_torque\", \"kp\", \"kd\", \"reference\": "
                                  "{\"q\", \"qdot\"?, \"qddot\"?}}, {\"kind\": \"expression\", \"tau\": [...]} or "
                                  "{\"kind\": \"lqr\", \"K\", \"x_eq\", \"u_eq\"?, \"actuated\"?} or "
                                  "{\"kind\": \"switch\", \"first\", \"then\", \"when\"} (see docs/simulation.md).")
    controller_params: dict[str, Number] | None = Field(
        default=None, description="Parameter overrides of the controller's model on top of 'params' (a model error: "
                                  "the controller believes these values, the plant has 'params').")
    quantities: dict[str, Expression] | None = Field(
        default=None, description="Expressions of the state to evaluate at every sample, by name (q, rates, t, the "
                                  "parameters, M_ij, Mdot_ij, C_ij, h_i, g_i, energy): answered under 'quantities'.")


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
    integrator: Literal[ROUND_TRIP] = Field(default="rk4", description="Integrator of the round trip.")  # type: ignore[valid-type]
    samples: Annotated[int, Field(ge=2, le=200_001)] | None = None
    plant_params: dict[str, Number] | None = Field(
        default=None, description="Round trip only: parameter overrides of the robot the torques are sent to (τ keeps "
                                  "'params'), e.g. a heavier payload: what a model error does to feed-forward control.")
    feedback: Annotated[list[Annotated[float, Field(ge=0, le=1e6, allow_inf_nan=False)]], Field(min_length=2, max_length=2)] | None = Field(
        default=None, description="Round trip only: PD gains [k_p, k_d] added to the feed-forward, "
                                  "τ = τ* + k_p (q* − q) + k_d (q̇* − q̇), on every coordinate.")
    format: Literal["json", "csv"] = "json"


def _start(body: SimulateRequest, form: str, num: Any) -> tuple[Any, Any]:
    """(q0, v0) of the request in ``form``: read by that form's start reader ((q0, ν0) for a
    model in speeds), else (q0, q̇0) as given."""
    if body.pose0 is not None and body.q0 is not None:
        raise ModelError("bad_shape", "Give the initial coordinates as 'q0' or as 'pose0', not both.", "pose0")
    q0 = body.q0 if body.pose0 is None else body.pose0
    reader = start_reader(form)
    if reader is not None:
        return reader(num, q0, body.nu0, body.qdot0)
    for name in ("nu0", "pose0"):
        if getattr(body, name) is not None:
            raise ModelError("bad_shape", f"'{name}' applies to models with speeds; this model has none (give q0 and qdot0).", name)
    for name in ("q0", "qdot0"):
        if getattr(body, name) is None:
            raise ModelError("bad_shape", f"'{name}' is required.", name)
    return body.q0, body.qdot0


def _validated(schema: type[BaseModel], payload: Any, *, as_fastapi: bool = False) -> Any:
    """``payload`` read by ``schema``; its errors as FastAPI reports a body's (under ``body``;
    ``as_fastapi``: a body that is no object worded as FastAPI words it, "… or object to extract
    fields from", as this route said when FastAPI read its body)."""
    try:
        return schema.model_validate(payload, from_attributes=as_fastapi or None)
    except ValidationError as exc:
        raise RequestValidationError([dict(e, loc=("body", *e["loc"])) for e in exc.errors()]) from None


async def _payload(request: Request, *, as_fastapi: bool = False) -> Any:
    """The request's JSON body (``parse_error`` when it is not JSON); ``as_fastapi``: read as
    FastAPI reads a body, as JSON only when the ``Content-Type`` names JSON, else its bytes
    (which no schema accepts), and an empty body is a missing one."""
    if as_fastapi:
        if not await request.body():
            raise RequestValidationError([{"type": "missing", "loc": ("body",), "msg": "Field required", "input": None}])
        if not _names_json(request.headers.get("content-type")):
            return await request.body()
    try:
        return await request.json()
    except ValueError:
        raise ModelError("parse_error", "The request body is not valid JSON.", "") from None


def _names_json(content_type: str | None) -> bool:
    """Whether a ``Content-Type`` names JSON (``application/json``, ``application/*+json``)."""
    if content_type is None:
        return False
    kind = content_type.split(";", 1)[0].strip().lower()
    return kind == "application/json" or (kind.startswith("application/") and kind.endswith("+json"))


def _run_simulation(service: ModelService, payload: Any) -> Any:
    body = _validated(SimulateRequest, payload)
    d = service.derive(body.model)
    form = simulator_form(d)
    num = service.numeric(body.model, body.params, form=form)
    q0, v0 = _start(body, form, num)
    options = {"t_final": body.t_final, "dt": body.dt, "integrator": body.integrator, "rtol": body.rtol,
               "atol": body.atol, "samples": body.samples, "stabilization": body.stabilization or 0.0}
    if body.controller is not None:
        result = simulate_with_controller(num, body.controller, q0, v0, body.inputs, _controller_pvals(service, body), **options)
    elif body.controller_params is not None:
        raise ModelError("bad_shape", "'controller_params' needs a 'controller'.", "controller_params")
    else:
        result = simulate(num, q0, v0, body.inputs, **options)
    if body.quantities is not None:
        result["quantities"] = evaluate_quantities(num, body.quantities, result)
    for alias, key in output_aliases(d).items():
        result[alias] = result[key]
    if body.format == "csv":
        return _csv_download(to_csv(result, num), num, "simulation")
    out = to_json(result)
    if form != COORDINATES:  # which inputs the expressions were (the speeds' forces or the model's own)
        out |= {"integrator": body.integrator, "input_names": [str(u) for u in num.form.inputs]}
    return out


def _controller_pvals(service: ModelService, body: SimulateRequest) -> tuple[float, ...] | None:
    """The parameter values of the controller's model (None: the plant's); a bad override is
    reported under ``controller_params``."""
    if body.controller_params is None:
        return None
    try:
        return service.numeric(body.model, {**(body.params or {}), **body.controller_params}).pvals
    except ModelError as err:
        err.where = "controller_params" + err.where.removeprefix("params") if err.where.startswith("params") else err.where
        raise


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
    payload = await _payload(request)
    if _quick(service, payload):
        return _run_simulation(service, payload)
    return await run_in_threadpool(_run_simulation, service, payload)


#: the fields a request may have and still be answered on the event loop (:func:`_quick`)
_QUICK_FIELDS = frozenset({"model", "q0", "qdot0", "t_final", "dt", "integrator", "samples", "format"})


def _quick(service: ModelService, payload: Any) -> bool:
    """Whether ``payload`` is a plain run (one state, no inputs, default parameters, JSON) of a
    model in its coordinates whose numerics and loop are in memory and which is short (a
    compiled loop, or a Python loop of at most a millisecond such as the workbench's pendulum:
    ``loop_choice.quick_loop_in_memory``): then it is answered on the event loop (a class running
    the lesson's simulation), since on a busy server the hop to a worker thread and back cost
    several times the run itself, and a Python loop holds the GIL wherever it runs."""
    if not isinstance(payload, dict) or not payload.keys() <= _QUICK_FIELDS or payload.get("format", "json") != "json":
        return False
    q0, dt, t_final = payload.get("q0"), payload.get("dt"), payload.get("t_final")
    if not isinstance(q0, list) or any(isinstance(x, list) for x in q0):
        return False  # (a batch, or none)
    if not isinstance(dt, (int, float)) or not isinstance(t_final, (int, float)) or isinstance(dt, bool) or isinstance(t_final, bool):
        return False
    num = service.cached_numeric(payload.get("model"))
    if num is None or simulator_form(num.derivation) != COORDINATES:
        return False
    try:
        steps = time_steps(t_final, dt)
    except ModelError:
        return False  # (the worker thread's run reports it)
    return quick_loop_in_memory(num, str(payload.get("integrator", "rk4")), steps)


@router.post(
    "/inverse-dynamics",
    openapi_extra={"requestBody": {"required": True, "content": {"application/json": {"schema": InverseDynamicsRequest.model_json_schema()}}}},
    responses={200: {"content": {"text/csv": {}}, "description": "JSON arrays, or CSV when format is 'csv'."}},
)
async def create_inverse_dynamics(request: Request, service: ServiceDep) -> Any:
    """τ = M(q) q̈ + h(q, q̇, t) along a trajectory q*(t) given as expressions of t."""
    payload = await _payload(request, as_fastapi=True)
    call = _plain_inverse(payload)
    num = service.cached_numeric(payload.get("model")) if call is not None else None
    times: CallTimes = request.app.state.call_times
    if num is not None and times.quick(num, call):
        answer, spent = timed(_run_inverse, service, payload)  # (api/quick_calls.py: why on the event loop)
    else:
        answer, spent = await run_in_threadpool(timed, _run_inverse, service, payload)
        num = service.cached_numeric(payload.get("model")) if call is not None else None
    if num is not None:
        times.record(num, call, spent)
    return answer


#: the fields a plain inverse dynamics may have (:func:`_plain_inverse`)
_PLAIN_INVERSE = frozenset({"model", "trajectory", "t_final", "dt", "samples", "round_trip", "integrator", "format"})


def _plain_inverse(payload: Any) -> tuple | None:
    """The call of a plain inverse dynamics (default parameters, no plant or feedback, JSON, a
    trajectory of at most 1000 characters): what sets its work besides the model, the key of
    :class:`~lagrangelab.api.quick_calls.CallTimes`; None for any other request (always a thread)."""
    if not isinstance(payload, dict) or not payload.keys() <= _PLAIN_INVERSE or payload.get("format", "json") != "json":
        return None
    trajectory = payload.get("trajectory")
    if not isinstance(trajectory, list) or not all(isinstance(e, (str, int, float)) for e in trajectory):
        return None
    if sum(len(str(e)) for e in trajectory) > 1000:
        return None
    rest = tuple(payload.get(k) for k in ("t_final", "dt", "samples", "round_trip", "integrator"))
    if not all(v is None or isinstance(v, (str, int, float)) for v in rest):
        return None
    return tuple(map(str, trajectory)), tuple(map(repr, rest))


def _run_inverse(service: ModelService, payload: Any) -> Any:
    body = _validated(InverseDynamicsRequest, payload, as_fastapi=True)
    num = service.numeric(body.model, body.params)
    result = inverse_dynamics(
        num, body.trajectory, t_final=body.t_final, dt=body.dt, round_trip=body.round_trip,
        integrator=body.integrator, samples=body.samples, plant=_plant(service, body),
        feedback=(body.feedback[0], body.feedback[1]) if body.feedback is not None else None,
    )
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
