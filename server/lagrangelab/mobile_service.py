"""Wires the mobile robot into a service: derivation extensions and simulators.

:func:`register` (called by :func:`~.composition.build_service`) sets, on the service it is given,

* ``extensions["mobile_robot"]`` = :func:`~.mechanics.mobile.extend_mobile` and
  ``extensions["differential_drive"]`` = :func:`~.mechanics.mobile.extend_differential_drive`
  (the body-frame steps and JSON blocks, applied after the generic derivation);
* ``simulators["mobile_robot"]`` and ``simulators["differential_drive"]`` =
  :func:`simulate_request` bound to that service (``nu0``/``pose0`` in place of ``q0``/``qdot0``);
* ``inverse_views["mobile_robot"]`` = :func:`inverse_view` (the body-frame ν and wrench of an
  inverse-dynamics answer).

Importing this module registers nothing. No web imports at module level (the CSV answer builds
its response lazily); the service is imported for type hints only, so ``service.py`` and this
module do not import each other.
"""

from __future__ import annotations

import functools
import re
from typing import TYPE_CHECKING, Any

from .mechanics.errors import ModelError
from .mechanics.mobile import extend_differential_drive, extend_mobile
from .mechanics.mobile_sim import body_frame_view, simulate_mobile, to_csv

if TYPE_CHECKING:
    from .service import ModelService

__all__ = ["inverse_view", "register", "simulate_request"]


def simulate_request(request: Any, svc: ModelService) -> Any:
    """``POST /api/simulate`` for the mobile robots: derive with ``svc`` (cached), then simulate.

    Returns the response dict, or a CSV response when ``format`` is ``"csv"``.
    """
    if not isinstance(request, dict):
        raise ModelError("bad_shape", "The request must be a JSON object.", "")
    if "model" not in request:
        raise ModelError("bad_shape", "'model' is required.", "model")
    d = svc.derive(request["model"])
    result = simulate_mobile(d, request)
    if request.get("format") == "csv":
        from starlette.responses import Response  # the web layer asked for it

        name = re.sub(r"[^A-Za-z0-9_-]", "_", d.model.name or "model")[:64]
        headers = {"Content-Disposition": f'attachment; filename="{name}_simulation.csv"'}
        return Response(to_csv(result, d), media_type="text/csv", headers=headers)
    return result


def inverse_view(num: Any, result: dict[str, Any]) -> None:
    """Add ``nu`` and ``wrench`` (F_x, F_y, M_z in the body frame) to an inverse-dynamics answer of
    the mobile robot, and to its round trip (the wrench applied, the replay's ν)."""
    view = body_frame_view(num, result["q"], result["qdot"], result["tau"])
    if view is None:
        return
    result.update(view)
    rt = result.get("round_trip")
    if rt is not None:
        replay = body_frame_view(num, rt["q"], rt["qdot"], rt["tau"])
        rt["nu"], rt["wrench"] = replay["nu"], replay["wrench"]


def register(svc: ModelService) -> None:
    """Register the extensions, simulators and inverse-dynamics view on ``svc``.

    The simulators are :func:`simulate_request` bound to ``svc`` (a simulator takes the request
    only), so they derive with the service they are registered on.
    """
    simulate = functools.partial(simulate_request, svc=svc)
    svc.extensions["mobile_robot"] = extend_mobile
    svc.extensions["differential_drive"] = extend_differential_drive
    svc.simulators["mobile_robot"] = simulate
    svc.simulators["differential_drive"] = simulate
    svc.inverse_views["mobile_robot"] = inverse_view
