"""sympy's rolling discs in Kane's speeds, against sympy.physics.mechanics (issue 23).

* The rolling disc of sympy's ``test_kane5.py`` (coordinates yaw q1, lean q2, spin q3 and the
  contact point q4, q5; speeds u1..u3 the disc-frame components of its angular velocity, u4, u5
  the contact point's velocity; the two no-slip constraints, u4 and u5 dependent), written in the
  model format (``fixtures/sympy_mechanics/rolling_disc.json``): its reduced equations against
  ``KanesMethod`` on sympy's own system (``_create_rolling_disc``), the reduced mass matrix and
  the accelerations at random exact states to 1e-12 relative, and against the numbers sympy's test
  asserts (``_verify_rolling_disc_numerically``: q̇ and u̇ at two states, to its 1e-10).
* The rolling disc of ``test_kane.py`` (``test_rolling_disc``: speeds in the lean frame; sympy
  forms it from the contact point up, the centre's velocity by rolling), written as the one above
  with lean-frame speeds (``rolling_disc_lean_frame.json``): its u̇ against the closed form that
  test asserts, identically.
* A disc on a pivot in the same lean-frame speeds (``pivot_disc.json``, the centre carried by the
  lean frame, no rolling): M_ν and C_ν ν + g_ν against ``KanesMethod`` for the same pivot, identically.
* The rolling disc over HTTP on a server with the default limits (30 s for a derivation): answered,
  cold, with Kane's reduction and every check holding.
"""

from __future__ import annotations

import json
import random
from functools import cache
from pathlib import Path

import httpx
import pytest
import sympy as sp
from sympy.physics.mechanics import KanesMethod, dynamicsymbols, msubs
from sympy.physics.mechanics.tests.test_kane5 import _create_rolling_disc

from dependent_speeds import engine_accelerations, eta_dot_disagreement, relative
from lagrangelab.core.model.model import load_model
from lagrangelab.core.symbolic.derivation import derive_equations
from mechanics_reference import R, assert_identically_zero

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "sympy_mechanics"


def model_data(name: str) -> dict:
    return json.loads((FIXTURES / f"{name}.json").read_text())


@cache
def derived(name: str):
    return derive_equations(load_model(model_data(name)))


@cache
def kane_disc() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix]:
    """sympy's rolling disc by KanesMethod, in plain symbols: (k_d, A_rs, mass_matrix, forcing),
    k_d u̇ = f_d the dynamic rows, u_dep = A_rs u_ind."""
    props = _create_rolling_disc()
    kane = KanesMethod(props["frame"], props["q_ind"], props["u_ind"], props["kdes"], u_dependent=props["u_dep"],
                       velocity_constraints=props["fnh"], bodies=props["bodies"], forcelist=props["loads"],
                       constraint_solver="LU")
    kane.kanes_equations()
    q, u = dynamicsymbols("q1:6"), dynamicsymbols("u1:6")
    plain = {f.diff(): R(f"{f.name}_dot") for f in [*q, *u]} | {f: R(f.name) for f in [*q, *u]}
    plain |= {sp.Symbol(n): R(n) for n in ("g", "r", "m")}
    return tuple(msubs(x, plain) for x in (kane._k_d, kane._Ars, kane.mass_matrix, kane.forcing))


def test_rolling_disc_chooses_kanes_dependent_speeds_and_every_check_holds():
    d = derived("rolling_disc")
    r = d.extensions["speeds"]
    assert [str(r.nu[k]) for k in r.reduced.dependent] == ["u4", "u5"]
    assert all(r.checks.values()), r.checks
    assert all(r.reduced.checks.values()), r.reduced.checks


def kane_disagreement(d, seed: int) -> float:
    """The largest relative disagreement of the reduced mass matrix and of η̇ with KanesMethod's
    (M_kane = the u̇_ind block of the dynamic rows, u̇ = M⁻¹ F) at 3 random exact states."""
    red = d.extensions["speeds"].reduced
    k_d, Ars, MM, forcing = kane_disc()
    M_kane = k_d[:, :3] + k_d[:, 3:] * Ars  # the dynamic rows with u̇_dep = A_rs u̇_ind + ...: the u̇_ind block
    rng, worst = random.Random(seed), 0.0
    for _ in range(3):
        state = {R(f"q{i}"): sp.Rational(rng.randint(-1400, 1400), 1000) for i in range(1, 6)}
        state |= {R("g"): sp.Rational(981, 100), R("r"): sp.Rational(26, 100), R("m"): sp.Rational(343, 100)}
        eta = {R(f"u{i}"): sp.Rational(rng.randint(-2000, 2000), 1000) for i in range(1, 4)}
        worst = max(worst, relative(red.mass_matrix.xreplace(state).evalf(40), M_kane.xreplace(state).evalf(40)),
                    eta_dot_disagreement(d, (MM, forcing, Ars), state, eta, [R("u4"), R("u5")]))
    return worst


def test_rolling_disc_equals_kanes_method_at_random_states():
    assert kane_disagreement(derived("rolling_disc"), 23) < 1e-12


@pytest.mark.parametrize("q_vals, u_vals, expected", [
    ((0.3, 0.1, 1.97, -0.35, 2.27), (-0.2, 1.3, 0.15),
     (0.126603940595934, 0.215942571601660, 1.28736069604936, 0.319764288376543, 0.0989146857254898,
      -0.925848952664489, -0.0181350656532944, 2.91695398184589)),
    ((3.97, -0.28, 8.2, -0.35, 2.27), (-0.25, -2.2, 0.62),
     (0.0259159090798597, 0.668041660387416, -2.19283799213811, 0.385441810852219, 0.420109283790573,
      1.45030568179066, -0.0110924422400793, -8.35617840186040)),
])
def test_rolling_disc_gives_the_numbers_sympys_test_asserts(q_vals, u_vals, expected):
    """test_kane5.py's q̇1..q̇5 and u̇1..u̇3 at its two states (g, r, m = 9.81, 0.26, 3.43), to its 1e-10."""
    state = {R(f"q{i}"): sp.Float(v, 30) for i, v in enumerate(q_vals, 1)}
    state |= {R(f"u{i}"): sp.Float(v, 30) for i, v in enumerate(u_vals, 1)}
    state |= {R("g"): sp.Float("9.81", 30), R("r"): sp.Float("0.26", 30), R("m"): sp.Float("3.43", 30)}
    qdot, eta_dot = engine_accelerations(derived("rolling_disc"), state)
    got = [float(x) for x in [*qdot, *eta_dot]]
    assert all(abs(a - b) < 1e-10 for a, b in zip(got, expected)), got


def test_lean_frame_rolling_disc_equals_the_closed_form_of_sympys_test():
    """test_kane.py's rolling disc (speeds in the lean frame, the centre's velocity by rolling):
    u̇ = ((6 u2 u3 r − u3² r tan q2 + 4 g sin q2)/(5 r), −2 u1 u3/3, u1(−2 u2 + u3 tan q2)), identically."""
    d = derived("rolling_disc_lean_frame")
    r = d.extensions["speeds"]
    red = r.reduced
    assert [str(r.nu[k]) for k in red.dependent] == ["u4", "u5"] and all(red.checks.values()), red.checks
    zero = {s: 0 for s in [*d.model.inputs, *r.inputs]}
    u_dot = red.mass_matrix.LUsolve((sp.Matrix(red.driving) - red.bias).xreplace(zero))
    q2, g, rr = R("q2"), R("g"), R("r")
    u1, u2, u3 = r.nu[:3]
    closed = [(6 * u2 * u3 * rr - u3 ** 2 * rr * sp.tan(q2) + 4 * g * sp.sin(q2)) / (5 * rr),
              -2 * u1 * u3 / 3, u1 * (-2 * u2 + u3 * sp.tan(q2))]
    for k in range(3):
        assert_identically_zero(u_dot[k] - closed[k], f"u{k + 1}_dot")


def _kane_pivot() -> tuple[sp.Matrix, sp.Matrix]:
    """test_kane.py's disc with its centre carried by the lean frame (v2pt on L: the centre's
    velocity is the derivative of r L.z, a pivot, no rolling), in plain symbols: (M, forcing)."""
    from sympy.physics.mechanics import Point, ReferenceFrame, RigidBody, inertia

    q1, q2, q3, u1, u2, u3 = dynamicsymbols("q1 q2 q3 u1 u2 u3")
    r, m, g = sp.symbols("r m g")
    N = ReferenceFrame("N")
    Y = N.orientnew("Y", "Axis", [q1, N.z])
    L = Y.orientnew("L", "Axis", [q2, Y.x])
    D = L.orientnew("D", "Axis", [q3, L.y])
    w_qd = D.ang_vel_in(N)
    D.set_ang_vel(N, u1 * L.x + u2 * L.y + u3 * L.z)
    C = Point("C")
    C.set_vel(N, 0)
    centre = C.locatenew("centre", r * L.z)
    centre.v2pt_theory(C, N, L)
    kd = [(D.ang_vel_in(N) - w_qd).dot(e) for e in L]
    disc = RigidBody("disc", centre, D, m, (inertia(L, m / 4 * r ** 2, m / 2 * r ** 2, m / 4 * r ** 2), centre))
    kane = KanesMethod(N, q_ind=[q1, q2, q3], u_ind=[u1, u2, u3], kd_eqs=kd)
    kane.kanes_equations([disc], [(centre, -m * g * N.z)])
    plain = {f.diff(): R(f"{f.name}_dot") for f in (q1, q2, q3, u1, u2, u3)}
    plain |= {f: R(f.name) for f in (q1, q2, q3, u1, u2, u3)} | {x: R(x.name) for x in (r, m, g)}
    return msubs(kane.mass_matrix, plain), msubs(kane.forcing, plain)


def test_pivot_disc_equals_kanes_method():
    """M_ν ν̇ + C_ν ν + g_ν = 0 against KanesMethod's M u̇ = F for the same pivot, identically."""
    d = derived("pivot_disc")
    r = d.extensions["speeds"]
    assert all(r.checks.values()), r.checks
    M, F = _kane_pivot()
    nu = sp.Matrix(r.nu)
    for i in range(3):
        for j in range(3):
            assert_identically_zero(r.mass_matrix[i, j] - M[i, j], f"M_nu[{i},{j}]")
        assert_identically_zero((r.coriolis_matrix * nu + r.gravity_vector)[i] + F[i], f"forcing {i}")


def test_rolling_disc_derives_over_http_within_the_default_limit(default_server):
    """Cold, on a server whose limit is the default: a 200 (not the timeout's 422) with Kane's reduction."""
    r = httpx.post(f"{default_server}/api/derive", json={"model": model_data("rolling_disc")}, timeout=120)
    assert r.status_code == 200, r.text[:300]
    body = r.json()
    assert "speeds_reduced" in [s["id"] for s in body["steps"]]
    reduced = body["speeds"]["reduced"]
    assert reduced["dependent"] == ["u4", "u5"] and all(reduced["checks"].values())


# ---- the fractions of sin q, cos q the speed forms are computed in --------------------------------


def test_trig_fractions_keep_the_value_and_decide_zero_exactly():
    """N/D equals the expression at random points (sympy's own evaluation, 30 digits); known
    identities of tan, 1/cos and angle sums are zero, a perturbed one is not; floats and roots
    are left to the trees (None)."""
    from lagrangelab.core.symbolic.trig_fractions import TrigFractions

    q1, q2, q3, m, r = (R(n) for n in ("q1", "q2", "q3", "m", "r"))
    F = TrigFractions([q1, q2, q3], [m, r])
    rng = random.Random(3)
    exprs = [m * r ** 2 * (sp.tan(q2) ** 2 + sp.Rational(1, 4)) + sp.sin(q3) ** 3 / sp.cos(q2),
             (sp.cos(q1 + q2) * sp.sin(q3) ** 2 - r) / (m * sp.cos(q2) ** 3) + sp.tan(q1) * sp.tan(q2),
             (1 - sp.sin(q2) ** 2) / sp.cos(q2) + m / r]
    for e in exprs:
        t = F.tidy(e, [m])
        for _ in range(3):
            pt = {s: sp.Float(rng.uniform(0.2, 1.3), 30) for s in (q1, q2, q3, m, r)}
            assert abs(sp.N(t.xreplace(pt) - e.xreplace(pt), 30)) < 1e-25
    assert F.is_zero(sp.tan(q2) ** 2 + 1 - 1 / sp.cos(q2) ** 2)
    assert F.is_zero(sp.cos(q1 + q2) - sp.cos(q1) * sp.cos(q2) + sp.sin(q1) * sp.sin(q2))
    assert F.is_zero(sp.sin(q3) / (r * sp.cos(q3)) - sp.tan(q3) / r)
    assert F.is_zero(sp.tan(q2) ** 2 + 1 - 1 / sp.cos(q2) ** 2 + m / 10 ** 30) is False
    assert F.tidy(0.5 * m * sp.tan(q2)) is None and F.is_zero(sp.sqrt(m) - m) is None
