"""sympy's Whipple bicycle (``test_kane3.py``, the Meijaard et al. 2007 benchmark) in the model
format, against sympy.physics.mechanics (issue 23).

The fixture ``fixtures/sympy_mechanics/whipple_bicycle.json`` writes test_kane3's bicycle as a model:
8 coordinates (roll q2, rear spin q3, steer q5, yaw q1, pitch q4, front spin q6 and the rear
contact point x, y; sympy's speeds u1..u6 are the rates of q1..q6), the front contact's height as a
holonomic constraint (a square root: the contact point lies along the wheel plane's downward
direction), the rear wheel's two no-slip rows and the front wheel's two (its contact velocity along
the horizontal directions e × k and e − (e·k) k, e the wheel's axis, k up, each times
D = √(1 − (e·k)²), which keeps every row within the format's 600 parts). Checked:

* cheaply (no derivation): the fixture's h(q) and four rows vanish on states on sympy's
  configuration and velocity constraints;
* (reference) the engine's equations M q̈ + C q̇ + g = Aᵀλ, A q̈ + Ȧ q̇ = 0 give KanesMethod's
  (u̇2, u̇3, u̇5) at random states on the constraints (q4 solved from sympy's configuration
  constraint, the dependent speeds from sympy's velocity constraints), to 1e-10 relative;
* (reference) the matrix test_kane3 asserts (the linearized lean and steer equations, ẋ = A x with
  x = (q2, q5, u2, u5), at forward speeds v = 0..5), here from central differences of the engine's
  q̈ on its own constraints (q4 from its h, the dependent rates from its A), to test_kane3's 1e-12.

* (reference) the same over HTTP: a cold ``POST /api/derive`` on a live server answers 200, and the
  answer's M, C, g and A, parsed back, give Kane's accelerations (within the default 30 s on a quiet
  machine: docs/performance.md; the test raises the limit so that load cannot fail it).

The engine's Kane reduction (a ``speeds`` block with P = I, Kane's dependent speeds) is not used
(see docs/performance.md); the multiplier form carries the same dynamics.
"""

from __future__ import annotations

import dataclasses
import json
import random
from functools import cache
from pathlib import Path

import httpx
import pytest
import sympy as sp

from lagrangelab.api.app import create_app
from lagrangelab.app.config import Settings
from lagrangelab.core.model.expressions import ExpressionLimits, parse_expression
from lagrangelab.core.model.model import load_model
from lagrangelab.core.symbolic.derivation import derive_equations
from live_server import serve
from mechanics_reference import R
from whipple_bicycle_reference import BENCHMARK, SYMPY_A, bicycle_constraints, kane_bicycle

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "sympy_mechanics" / "whipple_bicycle.json"
DIGITS = 40


def model_data() -> dict:
    return json.loads(FIXTURE.read_text())


@cache
def derived():
    return derive_equations(load_model(model_data()))


@cache
def _engine():
    """The engine's M(q), −(C(q, q̇) q̇ + g(q)), A(q), Ȧ(q, q̇) q̇ and h(q) with the benchmark's numbers,
    as mpmath functions of (q, q̇) in the model's coordinate order, and the coordinates' names."""
    d = derived()
    h = next(c.expr for c in d.model.constraints if c.kind == "holonomic")
    return _functions(d.mass_matrix, d.coriolis_matrix, d.gravity_vector, d.constraint_matrix, h, list(d.model.q), list(d.model.qd))


def _functions(M, C, g, A, h, q, qd):
    params = {R(k): sp.Float(v, DIGITS) for k, v in BENCHMARK.items()}
    A = A.xreplace(params)
    qdv = sp.Matrix(qd)
    Adot_qd = sum((A.diff(qj) * qdv * qdj for qj, qdj in zip(q, qd)), sp.zeros(A.shape[0], 1))
    rhs = -(C * qdv + g).xreplace(params)
    args = [*q, *qd]
    fns = [sp.lambdify(args, x, "mpmath") for x in (M.xreplace(params), rhs, A, Adot_qd)]
    return (*fns, sp.lambdify(q, h.xreplace(params), "mpmath"), [str(x) for x in q])


def _engine_qddot(values: dict[str, object], rates: dict[str, object], engine=None):
    """q̈ of the engine's equations M q̈ + C q̇ + g = Aᵀλ with A q̈ + Ȧ q̇ = 0 (inputs zero), by name
    (``engine``: :func:`_functions` of another source of the equations, default the in-process derivation)."""
    import mpmath

    M, rhs, A, Adot_qd, _, q = engine or _engine()
    args = [values.get(n, 0) for n in q] + [rates.get(n, 0) for n in q]
    Mv, Av = M(*args), A(*args)
    n, c = Mv.rows, Av.rows
    K = mpmath.zeros(n + c, n + c)
    b = mpmath.zeros(n + c, 1)
    f, a = rhs(*args), Adot_qd(*args)
    for i in range(n):
        b[i] = f[i]
        for j in range(n):
            K[i, j] = Mv[i, j]
        for k in range(c):
            K[i, n + k] = -Av[k, i]
    for k in range(c):
        b[n + k] = -a[k]
        for j in range(n):
            K[n + k, j] = Av[k, j]
    x = mpmath.lu_solve(K, b)
    return {name: x[i] for i, name in enumerate(q)}


def _engine_state(independent: dict[str, object], rates: dict[str, object]):
    """A state on the engine's own constraints: q4 solved from its h(q) = 0, the dependent rates
    (q̇1, q̇4, q̇6, ẋ, ẏ) from its A(q) q̇ = 0 given q̇2, q̇3, q̇5."""
    import mpmath

    _, _, A, _, h, q = _engine()
    values = dict(independent)
    values["q4"] = mpmath.findroot(lambda q4: h(*[values.get(n, 0) if n != "q4" else q4 for n in q]), mpmath.mpf(0))
    Av = A(*[values.get(n, 0) for n in q], *[0] * len(q))
    dep = ["q1", "q4", "q6", "x", "y"]
    Ad = mpmath.matrix([[Av[k, q.index(n)] for n in dep] for k in range(Av.rows)])
    rhs = mpmath.matrix([-sum(Av[k, q.index(n)] * v for n, v in rates.items()) for k in range(Av.rows)])
    return values, dict(rates) | dict(zip(dep, mpmath.lu_solve(Ad, rhs)))


def _pitch(q1, q2, q5):
    """q4 on sympy's configuration constraint (the front contact on the ground), near upright."""
    import mpmath

    h = bicycle_constraints()["configuration_constraint"][0]
    f = sp.lambdify([R("q4")], h.xreplace({R("q1"): q1, R("q2"): q2, R("q5"): q5}), "mpmath")
    return mpmath.findroot(f, mpmath.mpf(0))


def _state_on_sympys_constraints(rng: random.Random):
    """(q, u) on sympy's configuration and velocity constraints: q1, q2, q5, u2, u3, u5 random, q4
    and u1, u4, u6 solved; as plain-symbol maps."""
    import mpmath

    k = bicycle_constraints()
    q1, q2, q5 = (mpmath.mpf(rng.randint(-400, 400)) / 1000 for _ in range(3))
    qs = {R("q1"): q1, R("q2"): q2, R("q4"): _pitch(q1, q2, q5), R("q5"): q5}
    ind = {R(n): mpmath.mpf(rng.randint(-2000, 2000)) / 1000 for n in ("u2", "u3", "u5")}
    u_dep = [R(n) for n in ("u1", "u4", "u6")]
    rows = k["velocity_constraints"].xreplace(qs | ind)  # linear in the dependent speeds
    dep = rows.jacobian(u_dep).LUsolve(-rows.xreplace({u: 0 for u in u_dep}))
    return qs, ind | dict(zip(u_dep, dep))


def test_the_fixtures_constraints_hold_on_sympys():
    """Cheap, no derivation: on states on sympy's constraints the fixture's h(q) is zero and its four
    no-slip rows vanish with sympy's speeds (ẋ, ẏ the rear contact's rolling velocity), and on
    states off sympy's velocity constraints the front rows do not."""
    import mpmath

    mpmath.mp.dps = DIGITS
    model = load_model(model_data())
    q = [str(s) for s in model.q]
    params = {R(k): sp.Float(v, DIGITS) for k, v in BENCHMARK.items()}
    rng = random.Random(7)
    for _ in range(3):
        qs, us = _state_on_sympys_constraints(rng)
        at = {R(str(k)): v for k, v in qs.items()} | {R("q3"): 0.4, R("q6"): -0.9, R("x"): 1.2, R("y"): -0.3}
        at |= params
        rates = {f"q{i}": us[R(f"u{i}")] for i in range(1, 7)}
        heading = mpmath.mpf(rates["q3"] + rates["q4"]) * BENCHMARK["WRrad"]
        rates |= {"x": heading * mpmath.cos(qs[R("q1")]), "y": heading * mpmath.sin(qs[R("q1")])}
        qdot = sp.Matrix([rates[n] for n in q])
        heights = [c for c in model.constraints if c.kind == "holonomic"]
        assert len(heights) == 1 and abs(sp.N(heights[0].expr.xreplace(at), DIGITS)) < 1e-30
        rows = [c.row for c in model.constraints if c.kind == "pfaffian"]
        assert len(rows) == 4
        for row in rows:
            assert abs(sp.N((row.xreplace(at) * qdot)[0], DIGITS)) < 1e-30
        qdot[q.index("q6")] += 1  # the front wheel spun faster: its rolling row no longer holds
        assert abs(sp.N((rows[2].xreplace(at) * qdot)[0], DIGITS)) > 1e-3


@pytest.mark.reference
def test_the_engine_derives_the_bicycle_and_every_check_holds():
    d = derived()
    assert d.constraint_matrix.shape == (5, 8) and len(d.multipliers) == 5
    checks = dataclasses.asdict(d.checks)
    assert all(v is not False for v in checks.values()), checks


def _kane_agreement(engine=None, states: int = 3) -> float:
    """The largest relative disagreement of the engine's (q̈2, q̈3, q̈5) with KanesMethod's (u̇2, u̇3,
    u̇5) at random states on sympy's constraints."""
    import mpmath

    mpmath.mp.dps = DIGITS
    k = kane_bicycle()
    rng = random.Random(48)
    worst = 0.0
    for _ in range(states):
        qs, us = _state_on_sympys_constraints(rng)
        full = qs | us
        u_dot = k["mass_matrix"].xreplace(full).evalf(DIGITS).LUsolve(k["forcing"].xreplace(full).evalf(DIGITS))
        kane = [u_dot[i] for i in range(3)]  # KanesMethod orders its speeds u_ind + u_dep: u2, u3, u5 first
        values = {str(s): v for s, v in qs.items()}
        values |= {"q3": mpmath.mpf("0.7"), "q6": mpmath.mpf("-1.1"), "x": mpmath.mpf("0.3"), "y": mpmath.mpf("-0.2")}
        rates = {f"q{i}": us[R(f"u{i}")] for i in range(1, 7)}
        rolling = (rates["q3"] + rates["q4"]) * BENCHMARK["WRrad"]
        rates |= {"x": rolling * mpmath.cos(qs[R("q1")]), "y": rolling * mpmath.sin(qs[R("q1")])}
        acc = _engine_qddot(values, rates, engine)
        got = [acc[n] for n in ("q2", "q3", "q5")]
        scale = max(1, *(abs(float(x)) for x in kane))
        worst = max(worst, max(abs(float(got[i] - kane[i])) for i in range(3)) / scale)
    return worst


@pytest.mark.reference
def test_reduced_equations_equal_kanes_method_at_random_states_on_the_constraints():
    assert _kane_agreement() < 1e-10


@pytest.mark.reference
def test_the_bicycle_derives_over_http_on_a_live_server():
    """Cold, on a live server with its worker pool (the derivation's limit raised from the default
    30 s, which it meets on a quiet machine: docs/performance.md, Branch h54; a loaded machine must
    not fail the test): a 200 with every step, and the answer's own M, C, g and A (parsed back from
    its text) give KanesMethod's accelerations."""
    with serve(create_app(Settings(log_requests=False, derive_timeout_s=900.0)), timeout_s=300) as port:
        r = httpx.post(f"http://127.0.0.1:{port}/api/derive", json={"model": model_data()}, timeout=900)
    assert r.status_code == 200, r.text[:300]
    body = r.json()
    assert [s["id"] for s in body["steps"]][:2] == ["kinematics", "virtual_displacements"]
    assert "regressor" in [s["id"] for s in body["steps"]] and all(v is not False for v in body["checks"].values())
    names = body["coordinates"] + body["velocities"] + list(body["parameters"]) + body["constraints"]["multipliers"]
    syms = {n: R(n) for n in names}
    limits = ExpressionLimits(max_length=10**7, max_depth=400, max_nodes=10**7)

    def matrix(value):
        rows = value["sympy"]
        if rows and isinstance(rows[0], list):
            return sp.Matrix([[parse_expression(e, syms, limits=limits) for e in row] for row in rows])
        return sp.Matrix([parse_expression(e, syms, limits=limits) for e in rows])

    h = next(c.expr for c in load_model(model_data()).constraints if c.kind == "holonomic")
    q, qd = [R(n) for n in body["coordinates"]], [R(n) for n in body["velocities"]]
    engine = _functions(matrix(body["mass_matrix"]), matrix(body["coriolis_matrix"]), matrix(body["gravity_vector"]),
                        matrix(body["constraints"]["A"]), h, q, qd)
    assert _kane_agreement(engine, states=1) < 1e-10


@pytest.mark.reference
@pytest.mark.parametrize("v", range(6))
def test_linearized_lean_and_steer_equal_sympys_figures(v):
    """ẋ = A x, x = (q2, q5, u2, u5), rear spin u3 = v/0.3, the pitch q4 kept on the constraint:
    A's rows 3, 4 from central differences of the engine's (u̇2, u̇5), to test_kane3's 1e-12."""
    import mpmath

    mpmath.mp.dps = DIGITS
    h = mpmath.mpf(10) ** -12
    base = {"q2": 0, "q5": 0, "u2": 0, "u5": 0}

    def f(x):
        values, rates = _engine_state({"q2": x["q2"], "q5": x["q5"]},
                                      {"q2": x["u2"], "q3": mpmath.mpf(v) / mpmath.mpf("0.3"), "q5": x["u5"]})
        acc = _engine_qddot(values, rates)
        return acc["q2"], acc["q5"]

    A = sp.zeros(4, 4)
    A[0, 2] = A[1, 3] = 1
    for col, name in enumerate(("q2", "q5", "u2", "u5")):
        plus, minus = f(base | {name: h}), f(base | {name: -h})
        for row in range(2):
            A[2 + row, col] = (plus[row] - minus[row]) / (2 * h)
    expected = SYMPY_A.xreplace({R("v"): v})
    assert max(abs(float(A[i, j] - expected[i, j])) for i in range(4) for j in range(4)) < 1e-12, A
