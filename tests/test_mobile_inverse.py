"""The mobile robot's inverse dynamics in the body frame: the wrench (F_x, F_y, M_z) at B.

Reference: Newton-Euler about B written out by hand, with the body-frame velocities of the
trajectory computed here with sympy (u = cos ψ Ẋ + sin ψ Ẏ, v = −sin ψ Ẋ + cos ψ Ẏ, r = ψ̇):

    a_C = (u̇ − v r − x_bc r² − y_bc ṙ,  v̇ + u r − y_bc r² + x_bc ṙ),
    (F_x, F_y) = m a_C,   M_z = I_z ṙ + m (x_bc a_Cy − y_bc a_Cx).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from fastapi.testclient import TestClient

from lagrangelab.api.app import create_app
from lagrangelab.app.service import ModelService
from lagrangelab.core.numeric.simulation import inverse_dynamics

PARAMS = {"m": 7.0, "I_z": 0.8, "x_bc": 0.3, "y_bc": -0.15}
TRAJECTORY = ["0.5*t + 0.3*sin(t)", "0.4*(1 - cos(0.7*t))", "0.6*sin(0.9*t)"]  # speeding, swerving


def _by_hand(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = sp.Symbol("t")
    X, Y, psi = (sp.sympify(e) for e in TRAJECTORY)
    u = sp.cos(psi) * X.diff(t) + sp.sin(psi) * Y.diff(t)
    v = -sp.sin(psi) * X.diff(t) + sp.cos(psi) * Y.diff(t)
    r = psi.diff(t)
    m, Iz, xb, yb = (PARAMS[k] for k in ("m", "I_z", "x_bc", "y_bc"))
    ax = u.diff(t) - v * r - xb * r**2 - yb * r.diff(t)
    ay = v.diff(t) + u * r - yb * r**2 + xb * r.diff(t)
    wrench = [m * ax, m * ay, Iz * r.diff(t) + m * (xb * ay - yb * ax)]
    f = sp.lambdify(t, [u, v, r] + wrench, "numpy")
    cols = np.stack([np.broadcast_to(np.asarray(c, dtype=float), times.shape) for c in f(times)], axis=1)
    return cols[:, :3], cols[:, 3:]


def test_body_frame_wrench_is_newton_euler_about_b(service: ModelService) -> None:
    num = service.numeric("mobile_robot", PARAMS)
    result = inverse_dynamics(num, TRAJECTORY, t_final=6.0, dt=0.01, samples=61)
    nu, wrench = _by_hand(result["t"])
    np.testing.assert_allclose(result["nu"], nu, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(result["wrench"], wrench, rtol=1e-10, atol=1e-10)


@pytest.fixture(scope="module")
def client() -> TestClient:
    return TestClient(create_app())


def test_a_steady_turn_needs_constant_forces_over_http(client: TestClient) -> None:
    # u = 1 m/s, r = 0.5 rad/s, v = 0: B on a circle of radius 2
    body = {"model": "mobile_robot", "trajectory": ["2*sin(0.5*t)", "2*(1 - cos(0.5*t))", "0.5*t"],
            "t_final": 4.0, "dt": 0.01, "samples": 5, "round_trip": True}
    out = client.post("/api/inverse-dynamics", json=body).json()
    m, xb, yb = 10.0, 0.2, 0.1  # the built-in's defaults
    expected = [-m * xb * 0.25, m * 1.0 * 0.5 - m * yb * 0.25, m * 0.5 * (xb * 1.0)]
    np.testing.assert_allclose(out["wrench"], [expected] * 5, atol=1e-12)
    np.testing.assert_allclose(out["nu"], [[1.0, 0.0, 0.5]] * 5, atol=1e-12)
    np.testing.assert_allclose(out["round_trip"]["wrench"], [expected] * 5, atol=1e-9)
    csv = client.post("/api/inverse-dynamics", json=body | {"format": "csv"}).text.split("\n")
    assert csv[0].startswith("t,X,Y,psi,") and ",u,v,r,F_x,F_y,M_z," in csv[0]
    # other models have no body frame
    other = client.post("/api/inverse-dynamics", json={"model": "pendulum", "trajectory": ["sin(t)"], "t_final": 1, "dt": 0.1}).json()
    assert "wrench" not in other and "nu" not in other
