"""The requests whose answers tests/golden/ holds for each built-in model, and what of an
answer is compared (timings and prose are left out: the prose may be reworded, the numbers
and expressions may not change)."""

from __future__ import annotations

from typing import Any

#: keys dropped from every answer before comparing
VOLATILE = {"seconds", "text", "version"}

MOBILE = {"mobile_robot", "differential_drive"}


def strip(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: strip(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def _zeros(n: int) -> list[float]:
    return [0.0] * n


def requests_for(mid: str) -> dict[str, tuple[str, Any]]:
    """name -> (path, JSON body or None for a GET) for the built-in ``mid``."""
    from lagrangelab.core.model.builtin import builtin_data

    data = builtin_data(mid)
    n = len(data["coordinates"])
    q = [0.3 + 0.1 * i for i in range(n)]
    qd = [0.2 - 0.15 * i for i in range(n)]
    out: dict[str, tuple[str, Any]] = {
        "model": (f"/api/models/{mid}", None),
        "derive": ("/api/derive", {"model": mid}),
    }
    if mid == "pendulum_xy":
        q, qd = [0.6, -0.8], [0.4, 0.3]
    if mid not in MOBILE:
        out["evaluate"] = ("/api/evaluate", {"model": mid, "q": q, "qdot": qd, "qddot": _zeros(n)})
    if mid == "mobile_robot":
        sim = {"model": mid, "nu0": [1.0, 0.1, 0.5], "pose0": [0.0, 0.0, 0.3],
               "inputs": ["2*sin(t)", "0.5", "0.1*cos(2*t)"], "t_final": 2.0, "dt": 0.01, "samples": 21}
    elif mid == "differential_drive":
        sim = {"model": mid, "nu0": [0.5, 0.0, 0.2], "pose0": [0.0, 0.0, 0.0],
               "inputs": ["0.2", "0.1"], "t_final": 2.0, "dt": 0.01, "samples": 21}
    elif mid == "pendulum_xy":
        sim = {"model": mid, "q0": q, "qdot0": qd, "t_final": 1.0, "dt": 0.01, "samples": 11}
    else:
        sim = {"model": mid, "q0": q, "qdot0": qd, "t_final": 1.0, "dt": 0.01, "samples": 11}
    for method in ("rk4", "dop853"):
        out[f"simulate_{method}"] = ("/api/simulate", sim | {"integrator": method})
    if mid not in ("pendulum_xy", "differential_drive"):
        traj = [f"{0.2 * (i + 1)}*sin({i + 1}*t)" for i in range(n)]
        out["inverse"] = ("/api/inverse-dynamics", {"model": mid, "trajectory": traj, "t_final": 1.0, "dt": 0.01,
                                                    "samples": 11, "round_trip": True})
    return out
