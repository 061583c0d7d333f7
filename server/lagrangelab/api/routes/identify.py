"""POST /api/identify: the base parameters from measured motions, by least squares.

``POST /api/identify/excite`` makes data to identify from: τ by inverse dynamics along a chosen
motion (a sum of sines per joint), plus friction and sensor noise (docs/identification.md).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.api.schemas import ExciteRequest, IdentifyRequest
from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.excitation import excite
from lagrangelab.core.numeric.identification import Friction, identify, samples_from_csv

router = APIRouter(prefix="/api", tags=["identify"], route_class=OneHopRoute)


@router.post("/identify")
def create_identification(body: IdentifyRequest, service: ServiceDep) -> dict[str, Any]:
    """Θ_b (and friction, rotor inertias) with covariance σ²(WᵀW)⁻¹, standard errors and cond(W)."""
    if (body.samples is None) == (body.csv is None):
        raise ModelError("bad_shape", "Give the samples either as 'samples' or as 'csv' (exactly one).", "samples")
    d = service.derive(body.model)
    values = d.model.defaults(body.params)
    if body.samples is not None:
        samples: Any = body.samples.model_dump()
    else:
        samples = samples_from_csv(body.csv or "", d.model.coordinate_names)
    f = body.friction or None
    friction = Friction(viscous=bool(f and f.viscous), coulomb=bool(f and f.coulomb), rotor=body.rotor_inertia)
    return identify(d, values, samples, friction)


@router.post("/identify/excite")
def create_excitation(body: ExciteRequest, service: ServiceDep) -> dict[str, Any]:
    """Samples for ``POST /api/identify``: τ by inverse dynamics along ``trajectory``, plus friction,
    rotor inertia and noise; with the true grouped parameters to compare the estimate with."""
    num = service.numeric(body.model, body.params)
    f = body.friction
    return excite(num, body.trajectory, t_final=body.t_final, dt=body.dt, samples=body.samples, noise=body.noise,
                  seed=body.seed, viscous=f.viscous if f else None, coulomb=f.coulomb if f else None, rotor=body.rotor_inertia)
