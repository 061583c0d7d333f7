"""The differential-drive robot: the mobile robot's body with no side slip of B.

Sign convention under test: ``lam`` is the lateral tyre force on the body, applied at B along the
body's +y axis. The engine's equations carry −Aᵀλ with A = [−sin ψ, cos ψ, 0], i.e.
M q̈ + C q̇ = Q + Aᵀλ, and Aᵀλ = λ (−sin ψ, cos ψ, 0) is exactly that force.

References, none using the engine's speeds or :mod:`lagrangelab.core.symbolic.planar_body`: the reduced equations typed from the
task; ``KanesMethod`` with u, r independent and v dependent (v = 0); and an scipy DOP853
integration of Newton-Euler about C in the inertial frame, with λ solved together with the
accelerations from the differentiated constraint.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from fastapi.testclient import TestClient
from scipy.integrate import solve_ivp
from sympy.physics import mechanics as me

from lagrangelab.api.app import create_app
from lagrangelab.core.model.builtin import load_builtin
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.symbolic.derivation import derive_equations
from mechanics_reference import R, assert_identically_zero

m, Iz, xb, yb, b, rho = (R(n) for n in ("m", "I_z", "x_bc", "y_bc", "b", "rho"))
u, v, r, ud, vd, rd = (R(n) for n in ("u", "v", "r", "u_dot", "v_dot", "r_dot"))
tR, tL, lam = R("tau_R"), R("tau_L"), R("lam")
P = {"m": 10.0, "I_z": 0.5, "x_bc": 0.2, "y_bc": 0.1, "b": 0.25, "rho": 0.05}

REDUCED = [m * (ud - xb * r**2) - m * yb * rd, Iz * rd + m * (xb * u * r - yb * ud) + m * rd * (xb**2 + yb**2)]
DRIVING = [(tR + tL) / rho, b * (tR - tL) / rho]
LATERAL = m * (u * r + xb * rd - yb * r**2)


def plain(e):
    e = sp.sympify(e) if not isinstance(e, sp.MatrixBase) else e
    return e.xreplace({s: R(s.name) for s in e.free_symbols})


@pytest.fixture(scope="module")
def derivation():
    return derive_equations(load_builtin("differential_drive"))


@pytest.fixture(scope="module")
def red(derivation):
    return derivation.extensions["planar_body"].reduced


@pytest.fixture(scope="module")
def client() -> TestClient:
    return TestClient(create_app())


# ---- symbolic -----------------------------------------------------------------------------------


def test_engine_constraint_and_sign(derivation):
    d = derivation
    psi = d.model.q[2]
    A = d.constraint_matrix
    assert (A - sp.Matrix([[-sp.sin(psi), sp.cos(psi), 0]])).applyfunc(sp.expand) == sp.zeros(1, 3)
    assert [str(s) for s in d.multipliers] == ["lam"]
    lam_m = d.multipliers[0]
    for k in range(3):  # the engine's equations carry −Aᵀλ
        assert sp.expand(sp.diff(d.equations[k], lam_m) + A[0, k]) == 0


def test_applied_wrench_and_multiplier(red):
    F = [plain(e) for e in red.applied]
    assert_identically_zero(F[0] - (tR + tL) / rho, "F_x")
    assert sp.expand(F[1] - lam) == 0, "the multiplier is the whole lateral force"
    assert_identically_zero(F[2] - b * (tR - tL) / rho, "M_z")
    assert_identically_zero(plain(red.lateral_force) - LATERAL, "lambda")
    assert sp.expand(plain(red.constraint_body) - v) == 0


def test_reduced_equations(red):
    for k in range(2):
        assert_identically_zero(plain(red.inertial[k]) - REDUCED[k], f"reduced {k + 1}")
        assert_identically_zero(plain(red.driving[k]) - DRIVING[k], f"driving {k + 1}")
    assert all(red.checks.values()), red.checks


def test_kanes_method_nonholonomic(red):
    """KanesMethod: speeds u, r independent, v dependent with v = 0; wheel forces at the wheels."""
    X, Y, psi = me.dynamicsymbols("X Y psi")
    uu, vv, rr = me.dynamicsymbols("u v r")
    N = me.ReferenceFrame("N")
    B = N.orientnew("B", "Axis", [psi, N.z])
    B.set_ang_vel(N, rr * N.z)
    O = me.Point("O")
    O.set_vel(N, 0)
    Pb = O.locatenew("P", X * N.x + Y * N.y)
    Pb.set_vel(N, uu * B.x + vv * B.y)
    C = Pb.locatenew("C", xb * B.x + yb * B.y)
    C.v2pt_theory(Pb, N, B)
    right = Pb.locatenew("right", -b * B.y)
    left = Pb.locatenew("left", b * B.y)
    right.v2pt_theory(Pb, N, B)
    left.v2pt_theory(Pb, N, B)
    body = me.RigidBody("chassis", C, B, m, (me.inertia(B, 0, 0, Iz), C))
    kde = [X.diff() - (uu * sp.cos(psi) - vv * sp.sin(psi)), Y.diff() - (uu * sp.sin(psi) + vv * sp.cos(psi)), psi.diff() - rr]
    kane = me.KanesMethod(N, q_ind=[X, Y, psi], u_ind=[uu, rr], u_dependent=[vv], kd_eqs=kde, velocity_constraints=[vv])
    fr, frstar = kane.kanes_equations([body], [(right, tR / rho * B.x), (left, tL / rho * B.x)])
    t = me.dynamicsymbols._t
    sub = {uu.diff(t): ud, rr.diff(t): rd, vv.diff(t): 0, uu: u, rr: r, vv: 0}
    # Kane: Fr + Fr* = 0, Fr the generalized active forces, −Fr* the inertia terms
    lhs = (-(fr + frstar)).xreplace(sub)
    for k in range(2):
        assert_identically_zero(lhs[k] - (plain(red.inertial[k]) - plain(red.driving[k])), f"Kane reduced {k + 1}")


# ---- simulation against Newton-Euler with the multiplier -----------------------------------------


def _newton_reference(nu0, pose0, torques, t):
    """Newton-Euler about C in the inertial frame; λ n (n = body y) at B, solved with the
    accelerations from d/dt(n·Ḃ) = 0. Returns states (X, Y, ψ, Ẋ, Ẏ, ψ̇) and λ at ``t``."""
    mm, I, x, y, bb, rh = P["m"], P["I_z"], P["x_bc"], P["y_bc"], P["b"], P["rho"]

    def cross(a, c):
        return a[0] * c[1] - a[1] * c[0]

    def solve(tt, s):
        _X, _Y, psi, Xd, Yd, w = s
        cs, sn = math.cos(psi), math.sin(psi)
        e, n = (cs, sn), (-sn, cs)
        rc = (x * cs - y * sn, x * sn + y * cs)  # B → C, inertial
        TR, TL = torques(tt)
        FR, FL = TR / rh, TL / rh
        # unknowns Ẍ, Ÿ, ψ̈, λ
        A = np.array([
            [mm, 0, -mm * rc[1], -n[0]],
            [0, mm, mm * rc[0], -n[1]],
            [0, 0, I, -cross((-rc[0], -rc[1]), n)],
            [n[0], n[1], 0, 0],
        ])
        pR = (-bb * n[0] - rc[0], -bb * n[1] - rc[1])
        pL = (bb * n[0] - rc[0], bb * n[1] - rc[1])
        rhs = np.array([
            (FR + FL) * e[0] + mm * w * w * rc[0],
            (FR + FL) * e[1] + mm * w * w * rc[1],
            cross(pR, e) * FR + cross(pL, e) * FL,
            w * (e[0] * Xd + e[1] * Yd),
        ])
        return np.linalg.solve(A, rhs)

    def rhs(tt, s):
        a = solve(tt, s)
        return [s[3], s[4], s[5], a[0], a[1], a[2]]

    psi0 = pose0[2]
    s0 = list(pose0) + [nu0[0] * math.cos(psi0), nu0[0] * math.sin(psi0), nu0[2]]
    sol = solve_ivp(rhs, (0, t[-1]), s0, t_eval=t, rtol=1e-12, atol=1e-12, method="DOP853")
    lams = np.array([solve(tt, s)[3] for tt, s in zip(t, sol.y.T)])
    return sol.y.T, lams


@pytest.mark.parametrize("integrator", ["rk4", "dop853"])
def test_simulation_against_newton_euler(client, integrator):
    req = {
        "model": "differential_drive", "nu0": [0.8, 0.0, 0.4], "pose0": [0.2, 0.1, 0.3],
        "inputs": ["0.2 + 0.1*sin(t)", "0.15*cos(2*t)"], "t_final": 4.0, "dt": 0.002, "integrator": integrator,
    }
    res = client.post("/api/simulate", json=req)
    assert res.status_code == 200, res.text
    out = res.json()
    t = np.array(out["t"])
    ref, lam_ref = _newton_reference(req["nu0"], req["pose0"], lambda tt: (0.2 + 0.1 * math.sin(tt), 0.15 * math.cos(2 * tt)), t)
    pose, qd = np.array(out["pose"]), np.array(out["qdot"])
    assert np.abs(pose - ref[:, :3]).max() < 1e-8
    assert np.abs(qd - ref[:, 3:]).max() < 1e-8
    lam_sim = np.array(out["multipliers"])[:, 0]
    assert np.abs(lam_sim - lam_ref).max() < 1e-7 * max(1.0, np.abs(lam_ref).max())
    # the constraint along the motion: from the returned rates, and from differences of the pose
    lateral = -np.sin(pose[:, 2]) * qd[:, 0] + np.cos(pose[:, 2]) * qd[:, 1]
    assert np.abs(lateral).max() < 1e-9
    dt = req["dt"]
    Xd = (pose[2:, 0] - pose[:-2, 0]) / (2 * dt)
    Yd = (pose[2:, 1] - pose[:-2, 1]) / (2 * dt)
    assert np.abs(-np.sin(pose[1:-1, 2]) * Xd + np.cos(pose[1:-1, 2]) * Yd).max() < 1e-5
    # λ is the lateral force that keeps v = 0: m(u r + x_bc ṙ − y_bc r²), ṙ by differences
    nu = np.array(out["nu"])
    assert np.abs(nu[:, 1]).max() == 0.0
    rdot = (nu[2:, 2] - nu[:-2, 2]) / (2 * dt)
    needed = P["m"] * (nu[1:-1, 0] * nu[1:-1, 2] + P["x_bc"] * rdot - P["y_bc"] * nu[1:-1, 2] ** 2)
    assert np.abs(lam_sim[1:-1] - needed).max() < 1e-4


def test_energy_constraint_force_does_no_work(client):
    base = {"model": "differential_drive", "nu0": [1.0, 0.0, 0.7], "t_final": 5.0, "dt": 0.001, "integrator": "dop853"}
    out = client.post("/api/simulate", json=base).json()
    E = np.array(out["energy"])
    assert np.abs(np.array(out["multipliers"])).max() > 1.0  # the tyres do push
    assert np.abs(E - E[0]).max() < 1e-8
    out = client.post("/api/simulate", json=base | {"inputs": ["0.1", "-0.05*t"]}).json()
    E, nu, tau = np.array(out["energy"]), np.array(out["nu"]), np.array(out["inputs"])
    power = (tau[:, 0] + tau[:, 1]) / P["rho"] * nu[:, 0] + P["b"] * (tau[:, 0] - tau[:, 1]) / P["rho"] * nu[:, 2]
    dE = (E[2:] - E[:-2]) / 0.002
    assert np.abs(dE - power[1:-1]).max() < 1e-4


# ---- API ----------------------------------------------------------------------------------------


def test_derive_api(client):
    res = client.post("/api/derive", json={"model": "differential_drive"})
    assert res.status_code == 200, res.text
    body = res.json()
    ids = [s["id"] for s in body["steps"]]
    assert ids.index("constraint") < ids.index("reduced_equations") and "body_frame" in ids
    assert body["constraints"]["multipliers"] == ["lam"]
    nh = body["nonholonomic"]
    names = {n: R(n) for n in ("u", "r", "u_dot", "r_dot", "m", "I_z", "x_bc", "y_bc", "b", "rho", "tau_R", "tau_L", "lam")}
    assert_identically_zero(parse_expression(nh["lateral_force"]["sympy"], names) - LATERAL)
    for k, e in enumerate(nh["equations"]):
        assert_identically_zero(parse_expression(e["sympy"], names) - REDUCED[k])
        assert_identically_zero(parse_expression(e["rhs"]["sympy"], names) - DRIVING[k])
    assert nh["agrees"] is True and "+y" in nh["sign_convention"]
    assert len(body["body_frame"]["equations"]) == 3


def test_check_targets(client):
    def check(target, answer):
        res = client.post("/api/check", json={"model": "differential_drive", "target": target, "answer": answer})
        assert res.status_code == 200, res.text
        return res.json()["correct"]

    assert check("lateral_force", "m*(u*r + x_bc*r_dot - y_bc*r**2)")
    assert not check("lateral_force", "-m*(u*r + x_bc*r_dot - y_bc*r**2)")
    assert check("reduced_equation:1", "m*(u_dot - x_bc*r**2) - m*y_bc*r_dot")
    assert check("body_frame_equation:1", "m*(u_dot - v*r - x_bc*r**2 - y_bc*r_dot)")


@pytest.mark.parametrize(
    ("change", "code", "where"),
    [
        ({"nu0": [1, 0.1, 0.5]}, "bad_shape", "nu0"),
        ({"inputs": ["1", "2", "3"]}, "bad_shape", "inputs"),
        ({"q0": [0, 0, 0], "qdot0": [0, 1, 0], "nu0": None}, "bad_shape", "qdot0"),
    ],
)
def test_simulate_errors(client, change, code, where):
    req = {"model": "differential_drive", "nu0": [1, 0, 0.5], "t_final": 1.0, "dt": 0.01} | change
    req = {k: val for k, val in req.items() if val is not None}
    res = client.post("/api/simulate", json=req)
    assert res.status_code == 422, res.text
    assert res.json()["detail"]["error"] == code and res.json()["detail"]["where"] == where


def test_q0_qdot0_form_is_accepted(client):
    req = {"model": "differential_drive", "q0": [0, 0, 0.5], "qdot0": [math.cos(0.5), math.sin(0.5), 0.2], "t_final": 0.1, "dt": 0.01}
    out = client.post("/api/simulate", json=req).json()
    assert out["nu"][0] == pytest.approx([1.0, 0.0, 0.2])
    assert out["qdot"][0] == pytest.approx(req["qdot0"])
