"""Generalized speeds in the engine, against independent references.

* ``sympy.physics.mechanics.KanesMethod`` with the same speeds (a planar two-link arm in the
  absolute link rates u1 = q̇1, u2 = q̇1 + q̇2, which are not the coordinates' rates);
* a hovercraft (a floating planar body with other names than the lecture's: x, y, th; speeds
  a, b, w; forces Fa, Fb, Tw) whose body-frame equations are typed in here from Newton-Euler,
  and its simulation against scipy's DOP853 of those typed equations;
* behaviour follows structure, never the name: a pendulum called ``mobile_robot`` is a
  pendulum, the mobile robot called ``rover`` keeps its body-frame steps.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from fastapi.testclient import TestClient
from scipy.integrate import solve_ivp
from sympy.physics import mechanics as me

from lagrangelab.api.app import create_app
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.model import load_model
from lagrangelab.core.symbolic.derivation import derive_equations
from mechanics_reference import R, assert_identically_zero


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app()) as c:
        yield c


def plain(e):
    e = sp.sympify(e)
    return e.xreplace({s: R(s.name) for s in e.free_symbols})


# ---- a serial arm in absolute link rates, against KanesMethod -------------------------------------

def _arm_in_absolute_rates() -> dict:
    data = builtin_data("two_link_arm")
    data["name"] = "arm_absolute_rates"
    data["speeds"] = {"names": ["w1", "w2"], "map": [["1", "0"], ["-1", "1"]], "inputs": ["T1", "T2"]}
    return data


def _kane_arm():
    """The two-link arm by KanesMethod with u1 = q̇1, u2 = q̇1 + q̇2 (mass matrix, forcing)."""
    q1, q2 = me.dynamicsymbols("q1 q2")
    u1, u2 = me.dynamicsymbols("w1 w2")
    m1, m2, l1, lc1, lc2, I1, I2, g = sp.symbols("m1 m2 l1 lc1 lc2 I1 I2 g", real=True)
    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", [q1, N.z])
    B = N.orientnew("B", "Axis", [q1 + q2, N.z])
    A.set_ang_vel(N, u1 * N.z)
    B.set_ang_vel(N, u2 * N.z)
    O = me.Point("O")
    O.set_vel(N, 0)
    J = O.locatenew("J", l1 * A.x)
    C1, C2 = O.locatenew("C1", lc1 * A.x), J.locatenew("C2", lc2 * B.x)
    for p, frame in ((C1, A), (J, A)):
        p.v2pt_theory(O, N, frame)
    C2.v2pt_theory(J, N, B)
    bodies = [me.RigidBody("L1", C1, A, m1, (me.inertia(A, 0, 0, I1), C1)),
              me.RigidBody("L2", C2, B, m2, (me.inertia(B, 0, 0, I2), C2))]
    # joint torques: T1 on link 1 from the ground, T2 between the links; forces dual to u are
    # found by KanesMethod from these loads, so the inputs named T1, T2 here are dual to q̇ and
    # are mapped below
    tau1, tau2 = sp.symbols("tau1 tau2", real=True)
    loads = [(C1, -m1 * g * N.y), (C2, -m2 * g * N.y), (A, (tau1 - tau2) * N.z), (B, tau2 * N.z)]
    kane = me.KanesMethod(N, q_ind=[q1, q2], u_ind=[u1, u2],
                          kd_eqs=[q1.diff() - u1, q2.diff() - (u2 - u1)])
    kane.kanes_equations(bodies, loads)
    sub = {q1: R("q1"), q2: R("q2"), u1: R("w1"), u2: R("w2"), u1.diff(): R("w1_dot"), u2.diff(): R("w2_dot")}
    M = kane.mass_matrix.xreplace(sub)
    F = kane.forcing.xreplace(sub)
    return M, F, (tau1, tau2)


def test_arm_in_absolute_rates_equals_kanes_method():
    d = derive_equations(load_model(_arm_in_absolute_rates()))
    s = d.extensions["speeds"]
    assert all(s.checks.values()), s.checks
    M_ref, F_ref, (tau1, tau2) = _kane_arm()
    M = s.mass_matrix.applyfunc(plain)
    for i in range(2):
        for j in range(2):
            assert_identically_zero(M[i, j] - M_ref[i, j], f"M_nu[{i}][{j}]")
    # Kane: M u̇ = F with F holding the loads' generalized forces: w = Pᵀ τ for τ dual to q̇
    nud = sp.Matrix([R("w1_dot"), R("w2_dot")])
    w = sp.Matrix([tau1 - tau2, tau2])  # Pᵀ (tau1, tau2) with P = [[1, 0], [-1, 1]]
    for k in range(2):
        lhs = plain(s.equations[k])
        ref = (M_ref * nud)[k] - F_ref[k] + w[k]
        assert_identically_zero(lhs - ref, f"speed equation {k + 1}")


# ---- a hovercraft: a floating planar body with names of its own -----------------------------------

HOVER = {
    "name": "hovercraft", "title": "A hovercraft", "coordinates": ["x", "y", "th"],
    "parameters": {"M": 4.0, "J": 0.3, "c": 0.25},
    "bodies": [{"name": "hull", "mass": "M", "com": ["x + c*cos(th)", "y + c*sin(th)", "0"], "rotation_z": "th", "inertia": "J"}],
    "inputs": ["Q_x", "Q_y", "Tw"],
    "speeds": {"names": ["a", "b", "w"],
               "map": [["cos(th)", "-sin(th)", "0"], ["sin(th)", "cos(th)", "0"], ["0", "0", "1"]],
               "inputs": ["Fa", "Fb", "Tw"]},
}


def _hover_by_hand():
    """Newton-Euler about B with C at (c, 0) in the body: a_C = ν̇ + ω × v + ω̇ × r + ω × (ω × r)."""
    M, J, c = R("M"), R("J"), R("c")
    a, b, w, ad, bd, wd = (R(n) for n in ("a", "b", "w", "a_dot", "b_dot", "w_dot"))
    ax = ad - b * w - c * w**2
    ay = bd + a * w + c * wd
    return [M * ax, M * ay, J * wd + c * M * ay]


def test_hovercraft_gets_body_frame_equations_by_structure():
    d = derive_equations(load_model(HOVER))
    assert d.extensions.get("speeds") is not None and d.extensions.get("planar_body") is not None
    for k, ref in enumerate(_hover_by_hand()):
        assert_identically_zero(plain(d.extensions["speeds"].equations[k]) - ref, f"speed equation {k + 1}")
        assert_identically_zero(plain(d.extensions["planar_body"].result.equations[k]) - ref, f"body-frame equation {k + 1}")
    ids = [st.id for st in d.steps]
    assert {"speeds", "speeds_naive", "body_frame", "newton_euler", "matrix_form"} <= set(ids)
    assert all(d.extensions["speeds"].checks.values()) and all(v is not False for v in d.extensions["planar_body"].result.checks.values())


def test_hovercraft_over_http(client):
    body = client.post("/api/derive", json={"model": HOVER}).json()
    assert [e["lhs"] for e in body["speeds"]["equations"]] == ["Fa", "Fb", "Tw"]
    assert body["body_frame"]["velocities"] == ["a", "b", "w"]
    res = client.post("/api/check", json={"model": HOVER, "target": "speed_equation:2", "answer": "M*(b_dot + a*w + c*w_dot)"})
    assert res.json()["correct"] is True
    res = client.post("/api/check", json={"model": HOVER, "target": "speed_equation:2", "answer": "M*(b_dot - a*w + c*w_dot)"})
    assert res.json()["correct"] is False


def test_hovercraft_simulation_against_typed_equations(client):
    inputs = ["1.5*cos(t)", "0.4", "0.2*sin(2*t)"]
    req = {"model": HOVER, "q0": [0.1, -0.2, 0.3], "nu0": [1.0, 0.2, 0.5], "inputs": inputs,
           "t_final": 2.0, "dt": 0.01, "integrator": "dop853", "samples": 21}
    res = client.post("/api/simulate", json=req)
    assert res.status_code == 200, res.text
    out = res.json()
    M, J, c = 4.0, 0.3, 0.25

    def rhs(t, y):
        _x, _y, th, a, b, w = y
        Fa, Fb, Tw = 1.5 * np.cos(t), 0.4, 0.2 * np.sin(2 * t)
        # M(ȧ − b w − c w²) = Fa; M(ḃ + a w + c ẇ) = Fb; J ẇ + c M (ḃ + a w + c ẇ) = Tw
        wd = (Tw - c * Fb) / J
        bd = Fb / M - a * w - c * wd
        ad = Fa / M + b * w + c * w**2
        return [a * np.cos(th) - b * np.sin(th), a * np.sin(th) + b * np.cos(th), w, ad, bd, wd]

    ref = solve_ivp(rhs, (0, 2.0), [0.1, -0.2, 0.3, 1.0, 0.2, 0.5], method="DOP853", t_eval=np.array(out["t"]),
                    rtol=1e-12, atol=1e-12).y.T
    assert np.abs(np.array(out["q"]) - ref[:, :3]).max() < 1e-8
    assert np.abs(np.array(out["nu"]) - ref[:, 3:]).max() < 1e-8
    assert out["input_names"] == ["Fa", "Fb", "Tw"]


# ---- the name decides nothing ------------------------------------------------------------------------

def test_a_pendulum_called_mobile_robot_is_a_pendulum(client):
    data = builtin_data("pendulum") | {"name": "mobile_robot"}
    req = {"q0": [1.0], "qdot0": [0.0], "t_final": 1.0, "dt": 0.01, "samples": 5}
    named = client.post("/api/simulate", json=req | {"model": data})
    plain_ = client.post("/api/simulate", json=req | {"model": "pendulum"})
    assert named.status_code == 200, named.text
    assert named.json()["q"] == plain_.json()["q"]
    assert "body_frame" not in client.post("/api/derive", json={"model": data}).json()


def test_the_mobile_robot_called_rover_keeps_its_body_frame(client):
    data = builtin_data("mobile_robot") | {"name": "rover"}
    body = client.post("/api/derive", json={"model": data}).json()
    assert {"body_frame", "quasi_velocity", "naive_lagrange", "newton_euler", "matrix_form"} <= {s["id"] for s in body["steps"]}
    req = {"nu0": [1.0, 0.0, 0.4], "pose0": [0, 0, 0], "inputs": ["1", "0", "0"], "t_final": 1.0, "dt": 0.01, "samples": 3}
    a = client.post("/api/simulate", json=req | {"model": data}).json()
    b = client.post("/api/simulate", json=req | {"model": "mobile_robot"}).json()
    assert a["pose"] == b["pose"] and a["nu"] == b["nu"]


@pytest.mark.parametrize(
    ("speeds", "where"),
    [
        ({"names": ["a", "b"], "map": [["1", "0"], ["0", "1"]]}, "model.speeds.names"),
        ({"names": ["a", "b", "w"], "map": [["1", "0", "0"], ["1", "0", "0"], ["0", "0", "1"]]}, "model.speeds.map"),
        ({"names": ["a", "b", "w"], "map": [["1", "0"], ["0", "1"]]}, "model.speeds.map"),
        ({"names": ["a", "b", "w"], "map": [["x_dot", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]]}, "model.speeds.map[0][0]"),
        ({"names": ["a", "b", "w"], "map": [["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]], "inputs": ["Tw", "P", "Q"]},
         "model.speeds.inputs[0]"),
        ({"names": ["x", "b", "w"], "map": [["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]]}, "model.speeds.names[0]"),
    ],
)
def test_bad_speeds_are_refused_with_where(client, speeds, where):
    model = HOVER | {"speeds": speeds}
    res = client.post("/api/derive", json={"model": model})
    assert res.status_code == 422, res.text
    assert res.json()["detail"]["where"] == where, res.json()
