"""The mobile robot in its body frame (lecture 11), against independent references.

References, none of which use the engine's speeds or :mod:`lagrangelab.core.symbolic.planar_body`:

* the lecture's three equations, typed in here;
* ``sympy.physics.mechanics.KanesMethod`` with u, v, r as generalized speeds;
* Newton's law for the centre of mass with a_C from finite differences of C's inertial path;
* an scipy DOP853 integration (rtol 1e-12) of the lecture's equations solved by hand.

Plus the API: ``POST /api/derive`` (the contract's ``body_frame`` block), ``POST /api/check``
(``body_frame_equation:k``) and ``POST /api/simulate`` (``nu0``/``pose0``), errors included.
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
from lagrangelab.core.symbolic.planar_body import derive_body_frame
from mechanics_reference import R, assert_identically_zero

m, Iz, xb, yb = R("m"), R("I_z"), R("x_bc"), R("y_bc")
u, v, r, ud, vd, rd = (R(n) for n in ("u", "v", "r", "u_dot", "v_dot", "r_dot"))
PARAMS = {"m": 10.0, "I_z": 0.5, "x_bc": 0.2, "y_bc": 0.1}

#: the lecture's equations (slide "F_x = m(u̇ − v r − x_bc r² − y_bc ṙ)" ...), typed in
LECTURE = [
    m * (ud - v * r - xb * r**2 - yb * rd),
    m * (vd + u * r - yb * r**2 + xb * rd),
    Iz * rd + m * (xb * (vd + u * r) - yb * (ud - v * r)) + m * rd * (xb**2 + yb**2),
]
NAIVE = [m * (ud - yb * rd), m * (vd + xb * rd), Iz * rd + m * (xb * vd - yb * ud) + m * rd * (xb**2 + yb**2)]
MISSING = [-m * v * r - m * xb * r**2, m * u * r - m * yb * r**2, m * r * (xb * u + yb * v)]


def plain(e):
    """The engine's body-frame symbols replaced by plain real symbols of the same names."""
    e = sp.sympify(e) if not isinstance(e, sp.MatrixBase) else e
    return e.xreplace({s: R(s.name) for s in e.free_symbols})


@pytest.fixture(scope="module")
def derivation():
    return derive_equations(load_builtin("mobile_robot"))


@pytest.fixture(scope="module")
def bf(derivation):
    return derivation.extensions["planar_body"].result


@pytest.fixture(scope="module")
def client() -> TestClient:
    return TestClient(create_app())


# ---- symbolic -----------------------------------------------------------------------------------


def test_body_frame_equations_are_the_lectures(bf):
    for k in range(3):
        assert_identically_zero(plain(bf.equations[k]) - LECTURE[k], f"equation {k + 1}")


def test_three_routes_agree_with_each_other(bf):
    for route in (bf.quasi_velocity, bf.newton_euler):
        for k in range(3):
            assert_identically_zero(plain(route[k]) - LECTURE[k], f"route equation {k + 1}")
    assert all(bf.checks[k] for k in bf.checks), bf.checks


def test_kanes_method_with_body_frame_speeds(bf):
    """KanesMethod, u, v, r as generalized speeds: M_k ν̇ − f_k(ν) + τ = the derived equations."""
    X, Y, psi = me.dynamicsymbols("X Y psi")
    uu, vv, rr = me.dynamicsymbols("u v r")
    Fx, Fy, Mz = sp.symbols("F_x F_y M_z", real=True)
    N = me.ReferenceFrame("N")
    B = N.orientnew("B", "Axis", [psi, N.z])
    B.set_ang_vel(N, rr * N.z)
    O = me.Point("O")
    O.set_vel(N, 0)
    P = O.locatenew("P", X * N.x + Y * N.y)
    P.set_vel(N, uu * B.x + vv * B.y)
    C = P.locatenew("C", xb * B.x + yb * B.y)
    C.v2pt_theory(P, N, B)
    body = me.RigidBody("chassis", C, B, m, (me.inertia(B, 0, 0, Iz), C))
    kde = [X.diff() - (uu * sp.cos(psi) - vv * sp.sin(psi)), Y.diff() - (uu * sp.sin(psi) + vv * sp.cos(psi)), psi.diff() - rr]
    kane = me.KanesMethod(N, q_ind=[X, Y, psi], u_ind=[uu, vv, rr], kd_eqs=kde)
    loads = [(P, Fx * B.x + Fy * B.y), (B, Mz * B.z)]
    kane.kanes_equations([body], loads)
    t = me.dynamicsymbols._t
    sub = {uu.diff(t): ud, vv.diff(t): vd, rr.diff(t): rd, uu: u, vv: v, rr: r}
    lhs = (kane.mass_matrix * sp.Matrix([ud, vd, rd])).xreplace(sub) - kane.forcing.xreplace(sub)
    lhs = lhs + sp.Matrix([Fx, Fy, Mz])  # forcing holds +τ: move it over
    for k in range(3):
        assert_identically_zero(lhs[k] - plain(bf.equations[k]), f"Kane equation {k + 1}")


def test_naive_lagrange_and_missing_terms(bf):
    for k in range(3):
        assert_identically_zero(plain(bf.naive[k]) - NAIVE[k], f"naive {k + 1}")
        assert_identically_zero(plain(bf.missing[k]) - MISSING[k], f"missing {k + 1}")
        assert_identically_zero(NAIVE[k] + MISSING[k] - LECTURE[k], f"naive + missing {k + 1}")
    # the missing terms survive with the centre of mass at B: the rotating frame, not the offset
    at_B = [plain(e).subs({xb: 0, yb: 0}) for e in bf.missing]
    assert sp.expand(at_B[0] + m * v * r) == 0 and sp.expand(at_B[1] - m * u * r) == 0


def test_matrix_form(bf):
    M = plain(bf.mass_matrix)
    C = plain(bf.coriolis_matrix)
    M_ref = sp.Matrix([[m, 0, -m * yb], [0, m, m * xb], [-m * yb, m * xb, Iz + m * (xb**2 + yb**2)]])
    assert (M - M_ref).applyfunc(sp.expand) == sp.zeros(3, 3)
    assert (C + C.T).applyfunc(sp.expand) == sp.zeros(3, 3), "C_RB must be skew-symmetric"
    nu = sp.Matrix([u, v, r])
    assert sp.expand((nu.T * C * nu)[0]) == 0
    tau = M * sp.Matrix([ud, vd, rd]) + C * nu
    for k in range(3):
        assert_identically_zero(tau[k] - LECTURE[k], f"matrix form {k + 1}")


def test_newton_finite_differences(bf):
    """m a_C with a_C from central differences of C's inertial path equals (F_x, F_y); the moment
    about B equals I_z ṙ + (r_BC × m a_C)_z, all at the derived equations' values."""
    p = PARAMS
    U = lambda t: 1.0 + 0.3 * math.sin(t)  # noqa: E731
    V = lambda t: 0.2 * math.cos(2 * t)  # noqa: E731
    W = lambda t: 0.5 + 0.4 * math.sin(0.7 * t)  # noqa: E731

    def rhs(t, y):
        c, s = math.cos(y[2]), math.sin(y[2])
        return [U(t) * c - V(t) * s, U(t) * s + V(t) * c, W(t)]

    ts = np.linspace(0.5, 3.0, 6)
    h = 1e-3
    grid = np.sort(np.concatenate([ts - h, ts, ts + h]))
    sol = solve_ivp(rhs, (0, grid[-1]), [0.0, 0.0, 0.3], t_eval=grid, rtol=1e-13, atol=1e-13, method="DOP853")
    Xs, Ys, Ps = sol.y
    Cx = Xs + p["x_bc"] * np.cos(Ps) - p["y_bc"] * np.sin(Ps)
    Cy = Ys + p["x_bc"] * np.sin(Ps) + p["y_bc"] * np.cos(Ps)
    f = sp.lambdify([u, v, r, ud, vd, rd], [plain(e).subs({R(k): val for k, val in p.items()}) for e in bf.equations])
    for i in range(len(ts)):
        j = 3 * i + 1
        ax = (Cx[j + 1] - 2 * Cx[j] + Cx[j - 1]) / h**2
        ay = (Cy[j + 1] - 2 * Cy[j] + Cy[j - 1]) / h**2
        c, s = math.cos(Ps[j]), math.sin(Ps[j])
        a_body = (c * ax + s * ay, -s * ax + c * ay)
        t = grid[j]
        dd = lambda g: (g(t + 1e-5) - g(t - 1e-5)) / 2e-5  # noqa: B023, E731 - called at once
        Fx, Fy, Mz = f(U(t), V(t), W(t), dd(U), dd(V), dd(W))
        assert Fx == pytest.approx(p["m"] * a_body[0], abs=1e-4)
        assert Fy == pytest.approx(p["m"] * a_body[1], abs=1e-4)
        moment = p["I_z"] * dd(W) + p["m"] * (p["x_bc"] * a_body[1] - p["y_bc"] * a_body[0])
        assert Mz == pytest.approx(moment, abs=1e-4)


def test_offset_free_model_and_non_mobile_model_are_handled():
    """C at B (no offset parameters) still gets the rotating-frame terms; a model without
    speeds gets no body-frame commentary."""
    from lagrangelab.core.model.builtin import builtin_data
    from lagrangelab.core.model.model import load_model

    data = builtin_data("mobile_robot")
    data["parameters"] = {"m": 2.0, "I_z": 0.1}
    data["bodies"][0]["com"] = ["X", "Y", "0"]
    d = derive_equations(load_model(data))
    bf0 = derive_body_frame(d)
    assert_identically_zero(plain(bf0.equations[0]) - m * (ud - v * r), "F_x at B")
    assert bf0.checks["lecture_patch_agrees"] is None
    pend = derive_equations(load_builtin("pendulum"))
    assert pend.extensions.get("planar_body") is None and pend.extensions.get("speeds") is None


# ---- API ----------------------------------------------------------------------------------------


def _parse(text, extra=()):
    names = ["u", "v", "r", "u_dot", "v_dot", "r_dot", "m", "I_z", "x_bc", "y_bc", *extra]
    return parse_expression(text, {n: R(n) for n in names})


def test_derive_api_body_frame_block(client):
    res = client.post("/api/derive", json={"model": "mobile_robot"})
    assert res.status_code == 200, res.text
    body = res.json()
    assert body["coordinates"] == ["X", "Y", "psi"] and body["inputs"] == ["F_X", "F_Y", "M_z"]
    ids = [s["id"] for s in body["steps"]]
    assert ids[:18][-1] == "regressor"
    for sid in ("body_frame", "naive_lagrange", "newton_euler", "matrix_form"):
        assert sid in ids
    bfj = body["body_frame"]
    assert bfj["velocities"] == ["u", "v", "r"] and bfj["accelerations"] == ["u_dot", "v_dot", "r_dot"]
    assert [e["lhs"] for e in bfj["equations"]] == ["F_x", "F_y", "M_z"]
    for k, e in enumerate(bfj["equations"]):
        assert e["latex"].startswith(("F_{x} =", "F_{y} =", "M_{z} ="))
        assert_identically_zero(_parse(e["sympy"]) - LECTURE[k])
        assert_identically_zero(_parse(bfj["naive_lagrange"]["equations"][k]["sympy"]) - NAIVE[k])
        assert_identically_zero(_parse(bfj["naive_lagrange"]["missing_terms"][k]["sympy"]) - MISSING[k])
        assert_identically_zero(_parse(bfj["newton_euler"]["equations"][k]["sympy"]) - LECTURE[k])
    assert bfj["newton_euler"]["agrees"] is True
    M = sp.Matrix([[_parse(x) for x in row] for row in bfj["mass_matrix"]["sympy"]])
    C = sp.Matrix([[_parse(x) for x in row] for row in bfj["coriolis_matrix"]["sympy"]])
    assert not (M.free_symbols & {u, v, r})
    assert (C + C.T).applyfunc(sp.expand) == sp.zeros(3, 3)
    text = next(s for s in body["steps"] if s["id"] == "matrix_form")["text"]
    assert "Coriolis" in text and "centripetal" in text and "tangential" in text
    naive_text = next(s for s in body["steps"] if s["id"] == "naive_lagrange")["text"]
    assert "rotat" in naive_text


@pytest.mark.parametrize(
    ("answer", "correct"),
    [
        ("m*(u_dot - v*r - x_bc*r**2 - y_bc*r_dot)", True),
        ("m*u_dot - m*v*r - m*x_bc*r**2 - m*y_bc*r_dot", True),
        ("m*(u_dot - y_bc*r_dot)", False),  # the naive d/dt dL/du
        ("m*(u_dot + v*r - x_bc*r**2 - y_bc*r_dot)", False),  # a sign
    ],
)
def test_check_body_frame_equation(client, answer, correct):
    res = client.post("/api/check", json={"model": "mobile_robot", "target": "body_frame_equation:1", "answer": answer})
    assert res.status_code == 200, res.text
    assert res.json()["correct"] is correct, res.json()


def test_check_moment_in_the_lectures_grouping(client):
    answer = "I_z*r_dot + m*(x_bc*(v_dot + u*r) - y_bc*(u_dot - v*r)) + m*r_dot*(x_bc**2 + y_bc**2)"
    res = client.post("/api/check", json={"model": "mobile_robot", "target": "body_frame_equation:3", "answer": answer})
    assert res.json()["correct"] is True
    res = client.post("/api/check", json={"model": "mobile_robot", "target": "body_frame_equation:4", "answer": "m"})
    assert res.status_code == 422 and res.json()["detail"]["error"] == "bad_shape"


# ---- simulation ---------------------------------------------------------------------------------


def _reference(nu0, pose0, inputs, t):
    """The lecture's equations solved for ν̇ by hand, integrated by scipy at rtol 1e-12."""
    p = PARAMS
    mm, I, x, y = p["m"], p["I_z"], p["x_bc"], p["y_bc"]
    # F = M ν̇ + h: M read off the lecture's equations (coefficients of u̇, v̇, ṙ)
    M = np.array([[mm, 0, -mm * y], [0, mm, mm * x], [-mm * y, mm * x, I + mm * (x * x + y * y)]])

    def rhs(tt, s):
        _X, _Y, psi, uu, vv, rr = s
        h = np.array([mm * (-vv * rr - x * rr**2), mm * (uu * rr - y * rr**2), mm * (x * uu * rr + y * vv * rr)])
        acc = np.linalg.solve(M, np.array(inputs(tt)) - h)
        c, sn = math.cos(psi), math.sin(psi)
        return [uu * c - vv * sn, uu * sn + vv * c, rr, *acc]

    sol = solve_ivp(rhs, (0, t[-1]), list(pose0) + list(nu0), t_eval=t, rtol=1e-12, atol=1e-12, method="DOP853")
    return sol.y.T


def test_simulation_matches_independent_integration(client):
    req = {
        "model": "mobile_robot", "nu0": [1.0, 0.2, 0.5], "pose0": [0.5, -0.3, 0.4],
        "inputs": ["2*sin(t)", "0.5", "0.3*cos(2*t)"], "t_final": 4.0, "dt": 0.002,
    }
    ref_inputs = lambda t: [2 * math.sin(t), 0.5, 0.3 * math.cos(2 * t)]  # noqa: E731
    for integrator, tol in (("rk4", 1e-8), ("dop853", 1e-8), ("euler", 0.05), ("semi_implicit_euler", 0.05)):
        res = client.post("/api/simulate", json=req | {"integrator": integrator})
        assert res.status_code == 200, res.text
        out = res.json()
        t = np.array(out["t"])
        assert len(t) == 2001 and t[-1] == pytest.approx(4.0)
        ref = _reference(req["nu0"], req["pose0"], ref_inputs, t)
        assert np.abs(np.array(out["pose"]) - ref[:, :3]).max() < tol, integrator
        assert np.abs(np.array(out["nu"]) - ref[:, 3:]).max() < tol, integrator
        assert np.array_equal(out["q"], out["pose"])
        assert np.array(out["inputs"])[0] == pytest.approx([0.0, 0.5, 0.3])
    # pose rates returned as qdot follow the kinematics
    qd, nu, pose = np.array(out["qdot"]), np.array(out["nu"]), np.array(out["pose"])
    assert qd[:, 0] == pytest.approx(nu[:, 0] * np.cos(pose[:, 2]) - nu[:, 1] * np.sin(pose[:, 2]))


def test_energy_conserved_and_power_balance(client):
    base = {"model": "mobile_robot", "nu0": [1.0, -0.3, 0.8], "pose0": [0, 0, 0], "t_final": 5.0, "dt": 0.001}
    out = client.post("/api/simulate", json=base | {"integrator": "rk4"}).json()
    E = np.array(out["energy"])
    nu = np.array(out["nu"][0])
    M = np.array([[10, 0, -1.0], [0, 10, 2.0], [-1.0, 2.0, 0.5 + 10 * 0.05]])
    assert E[0] == pytest.approx(0.5 * nu @ M @ nu)
    assert np.abs(E - E[0]).max() < 1e-9
    # with inputs: dE/dt = τ·ν
    out = client.post("/api/simulate", json=base | {"integrator": "dop853", "inputs": ["1", "0.5*t", "-0.2"]}).json()
    E, nu, tau, dt = np.array(out["energy"]), np.array(out["nu"]), np.array(out["inputs"]), 0.001
    dE = (E[2:] - E[:-2]) / (2 * dt)
    power = np.sum(tau * nu, axis=1)[1:-1]
    assert np.abs(dE - power).max() < 1e-5


def test_batch_samples_and_csv(client):
    req = {"model": "mobile_robot", "nu0": [[1, 0, 0], [0, 0, 1]], "pose0": [0, 0, 0], "t_final": 1.0, "dt": 0.01, "samples": 11}
    out = client.post("/api/simulate", json=req).json()
    # a batch gains a leading axis on every array, t included, as for every model (the contract)
    assert np.array(out["pose"]).shape == (2, 11, 3) and np.array(out["t"]).shape == (2, 11)
    assert out["pose"][0][-1] == pytest.approx([1.0, 0.0, 0.0])  # straight ahead at 1 m/s
    single = client.post("/api/simulate", json=req | {"nu0": [0, 0, 1]}).json()
    assert np.array(single["pose"]).shape == (11, 3)
    assert np.allclose(out["pose"][1], single["pose"], rtol=0, atol=1e-14)
    res = client.post("/api/simulate", json={"model": "mobile_robot", "nu0": [1, 0, 0], "t_final": 0.1, "dt": 0.05, "format": "csv"})
    assert res.status_code == 200 and res.headers["content-type"].startswith("text/csv")
    lines = res.text.strip().splitlines()
    assert lines[0].startswith("t,X,Y,psi,X_dot,Y_dot,psi_dot,u,v,r,energy,F_x,F_y,M_z") and len(lines) == 4


@pytest.mark.parametrize(
    ("change", "code", "where"),
    [
        ({"dt": 0.03}, "bad_shape", "dt"),
        ({"integrator": "leapfrog"}, "bad_shape", "integrator"),
        ({"inputs": ["__import__('os')", "0", "0"]}, "parse_error", "inputs[0]"),
        ({"inputs": ["q7", "0", "0"]}, "unknown_symbol", "inputs[0]"),
        ({"inputs": ["0", "0"]}, "bad_shape", "inputs"),
        ({"nu0": [1, 2]}, "bad_shape", "nu0"),
        ({"nu0": [1, "a", 0]}, "bad_shape", "nu0[1]"),
        ({"params": {"m": -1}}, "bad_parameter", "params.m"),
        ({"params": {"I_z": 0}}, "singular_mass_matrix", "params"),
        ({"inputs": ["exp(exp(100*t))", "0", "0"]}, "diverged", ""),
        ({"t_final": 1e6, "dt": 0.001}, "too_large", "dt"),
        ({"wobble": 1}, "bad_shape", "wobble"),
        ({"t_final": -1}, "bad_shape", "t_final"),
    ],
)
def test_simulate_errors(client, change, code, where):
    req = {"model": "mobile_robot", "nu0": [1, 0, 0.5], "pose0": [0, 0, 0], "t_final": 1.0, "dt": 0.01} | change
    res = client.post("/api/simulate", json=req)
    assert res.status_code == 422, res.text
    detail = res.json()["detail"]
    assert detail["error"] == code and detail["where"] == where, detail
