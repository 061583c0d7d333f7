"""Wires the mobile robot into the shared service: derivation extensions and simulators.

Importing this module registers, on :data:`~.service.service`,

* ``extensions["mobile_robot"]`` = :func:`~.mechanics.mobile.extend_mobile` and
  ``extensions["differential_drive"]`` = :func:`~.mechanics.mobile.extend_differential_drive`
  (the body-frame steps and JSON blocks, applied after the generic derivation);
* ``simulators["mobile_robot"]`` and ``simulators["differential_drive"]`` =
  :func:`simulate_request` (``nu0``/``pose0`` in place of ``q0``/``qdot0``);
* ``inverse_views["mobile_robot"]`` = :func:`inverse_view` (the body-frame ν and wrench of an
  inverse-dynamics answer).

``api/app.py`` imports it once. No web imports at module level (the CSV answer builds its
response lazily).
"""

from __future__ import annotations

import re
from typing import Any

from .mechanics.errors import ModelError
from .mechanics.mobile import extend_differential_drive, extend_mobile
from .mechanics.mobile_sim import body_frame_view, simulate_mobile, to_csv
from .service import ModelService, service

__all__ = ["inverse_view", "register", "simulate_request"]


def simulate_request(request: Any, svc: ModelService | None = None) -> Any:
    """``POST /api/simulate`` for the mobile robots: derive (cached), then simulate.

    Returns the response dict, or a CSV response when ``format`` is ``"csv"``.
    """
    svc = svc or service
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


def register(svc: ModelService | None = None) -> None:
    """Register the extensions and simulators on ``svc`` (the shared service by default)."""
    svc = svc or service
    svc.extensions["mobile_robot"] = extend_mobile
    svc.extensions["differential_drive"] = extend_differential_drive
    svc.simulators["mobile_robot"] = simulate_request
    svc.simulators["differential_drive"] = simulate_request
    svc.inverse_views["mobile_robot"] = inverse_view


register()
