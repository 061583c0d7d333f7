"""POST /api/evaluate: M, C, g and the energies as numbers at a state."""

from __future__ import annotations

import numpy as np
from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool

from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.schemas import EvaluateRequest
from lagrangelab.core.errors import ModelError

router = APIRouter(prefix="/api", tags=["evaluate"], route_class=OneHopRoute)


def _vector(values: list[float] | None, n: int, name: str) -> np.ndarray:
    if values is None or len(values) != n:
        raise ModelError("bad_shape", f"'{name}' must have {n} numbers (one per coordinate).", name)
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ModelError("bad_shape", f"'{name}' must hold finite numbers.", name)
    return arr


@router.post("/evaluate")
async def create_evaluation(body: EvaluateRequest, service: ServiceDep) -> dict:
    """Evaluate the derived quantities; with ``qddot`` also τ (inverse), with ``tau`` also q̈ (forward).

    With the model's numerics already compiled the evaluation (tens of µs) runs on the event
    loop; deriving or compiling first (the functions are lambdified on first use) happens in a
    worker thread.
    """
    num = service.cached_numeric(body.model, body.params)
    if num is not None and num.core.built(*_needed(num, body)):
        return evaluate(num, body)
    return await run_in_threadpool(lambda: evaluate(service.numeric(body.model, body.params), body))


def _needed(num, body: EvaluateRequest) -> list[str]:
    """The compiled functions :func:`evaluate` will call for this request."""
    names = ["M", "C", "g", "K", "V"]
    constrained = bool(num.derivation.multipliers)
    if body.qddot is not None or (body.tau is not None and not constrained):
        names.append("h")  # τ = M q̈ + h, or q̈ = M⁻¹(τ − h)
    if body.tau is not None and constrained:
        names += ["Mflat", "hflat", "A", "Adq"]  # the KKT solve
    return names


def evaluate(num, body: EvaluateRequest) -> dict:
    """The numbers of an evaluate request from compiled numerics."""
    n = num.n
    q = _vector(body.q, n, "q")
    qd = _vector(body.qdot, n, "qdot")
    n_in = len(num.derivation.model.inputs)
    u = np.zeros(n_in) if body.inputs is None else _vector(body.inputs, n_in, "inputs")
    out = {
        "M": num.mass_matrix(q).tolist(),
        "C": num.coriolis_matrix(q, qd).tolist(),
        "g": num.gravity(q).tolist(),
        "kinetic_energy": num.kinetic_energy(q, qd),
        "potential_energy": num.potential_energy(q),
    }
    if body.qddot is not None:
        qdd = _vector(body.qddot, n, "qddot")
        out["tau"] = num.inverse(q, qd, qdd, body.t, u).tolist()
    if body.tau is not None:
        tau = _vector(body.tau, n, "tau")
        if num.input_direct:
            u = tau
        M = num.mass_matrix(q)
        if not np.all(np.isfinite(M)) or np.linalg.cond(M) > 1e12:
            raise ModelError("singular_mass_matrix", "The mass matrix is singular at this configuration.", "q")
        if num.derivation.multipliers:
            # M q̈ + h = τ + Aᵀλ with A q̈ + Ȧ q̇ = 0: the KKT system gives q̈ and λ together.
            qdd, lam = num.accelerations(np.array([body.t]), q[None, :], qd[None, :], u[None, :])
            out["qddot"] = qdd[0].tolist()
            out["multipliers"] = lam[0].tolist() if lam is not None else []
        else:
            out["qddot"] = np.linalg.solve(M, num.generalized_input(u) - num.bias(q, qd, body.t, u)).tolist()
    return out
