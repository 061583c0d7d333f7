"""``core/symbolic/regressor.py``: τ = Y(q, q̇, q̈) Θ and the grouped base parameters.

References: the two-link arm's equations derived here from its Lagrangian with plain sympy
(``dynamicsymbols`` and ``diff``, no engine code), sympy's own ``fu.TR8`` + ``expand`` as the zero
test, the base parameters and their regressor columns worked out by hand from those equations
(Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*, §9.3 / §6.4), and the numeric rank
of Y stacked over random states for the number of base parameters of every built-in.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
import sympy as sp
from sympy.physics import mechanics as me
from sympy.simplify.fu import TR8

from lagrangelab.core.symbolic.regressor import base_parameters, regressor
from shared import builtin_params, shared_service


def R(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


m1, m2, l1, lc1, lc2, I1, I2, g = (R(n) for n in ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2", "g"))
PARAMS = [m1, m2, l1, lc1, lc2, I1, I2, g]
q1, q2 = R("q1"), R("q2")
q1d, q2d, q1dd, q2dd = R("q1_dot"), R("q2_dot"), R("q1_ddot"), R("q2_ddot")


def identically_zero(e: sp.Expr) -> bool:
    return sp.expand(TR8(sp.expand(e))) == 0


@cache
def two_link_equations() -> tuple[sp.Expr, sp.Expr]:
    """d/dt ∂L/∂q̇ − ∂L/∂q for the planar two-link arm (links about their centres of mass)."""
    t = me.dynamicsymbols._t
    f1, f2 = me.dynamicsymbols("q1 q2")
    x1, y1 = lc1 * sp.cos(f1), lc1 * sp.sin(f1)
    x2 = l1 * sp.cos(f1) + lc2 * sp.cos(f1 + f2)
    y2 = l1 * sp.sin(f1) + lc2 * sp.sin(f1 + f2)
    v1 = x1.diff(t) ** 2 + y1.diff(t) ** 2
    v2 = x2.diff(t) ** 2 + y2.diff(t) ** 2
    w1, w2 = f1.diff(t), f1.diff(t) + f2.diff(t)
    K = (m1 * v1 + m2 * v2 + I1 * w1**2 + I2 * w2**2) / 2
    V = g * (m1 * y1 + m2 * y2)
    L = K - V
    eqs = [sp.diff(L.diff(f.diff(t)), t) - L.diff(f) for f in (f1, f2)]
    sub = {f1.diff(t, 2): q1dd, f2.diff(t, 2): q2dd, f1.diff(t): q1d, f2.diff(t): q2d}
    sub |= {f1: q1, f2: q2}
    return tuple(sp.expand(e.xreplace(sub)) for e in eqs)


#: the grouped parameters and their columns of the base regressor, by hand from the equations:
#: τ1 = θ1 q̈1 + θ2 (q̈1 + q̈2) + θ3 [cos q2 (2q̈1 + q̈2) − sin q2 (2q̇1q̇2 + q̇2²)] + θ4 cos q1
#:      + θ5 cos(q1 + q2),
#: τ2 = θ2 (q̈1 + q̈2) + θ3 (cos q2 q̈1 + sin q2 q̇1²) + θ5 cos(q1 + q2)
HAND_BASE = [
    (I1 + m1 * lc1**2 + m2 * l1**2, [q1dd, 0]),
    (I2 + m2 * lc2**2, [q1dd + q2dd, q1dd + q2dd]),
    (m2 * l1 * lc2, [sp.cos(q2) * (2 * q1dd + q2dd) - sp.sin(q2) * (2 * q1d * q2d + q2d**2),
                     sp.cos(q2) * q1dd + sp.sin(q2) * q1d**2]),
    (g * (m1 * lc1 + m2 * l1), [sp.cos(q1), 0]),
    (g * m2 * lc2, [sp.cos(q1 + q2), sp.cos(q1 + q2)]),
]


def test_hand_base_regressor_reproduces_the_equations() -> None:
    """The reference itself: Σ θ_k Y_k equals the Lagrangian equations."""
    eqs = two_link_equations()
    for row in range(2):
        assert identically_zero(sum(theta * col[row] for theta, col in HAND_BASE) - eqs[row])


def test_regressor_reproduces_the_equations() -> None:
    eqs = two_link_equations()
    Y, theta = regressor(list(eqs), PARAMS)
    assert Y.shape == (2, theta.shape[0])
    for row in range(2):
        assert identically_zero((Y * theta)[row] - eqs[row])


def test_regressor_is_free_of_parameters_and_theta_holds_parameter_products() -> None:
    Y, theta = regressor(list(two_link_equations()), PARAMS)
    assert not (Y.free_symbols & set(PARAMS)), Y.free_symbols & set(PARAMS)
    assert Y.free_symbols <= {q1, q2, q1d, q2d, q1dd, q2dd}
    assert len(set(theta)) == len(theta), "a parameter product appears twice"
    for th in theta:
        coeff, rest = th.as_coeff_Mul()
        assert coeff == 1, th
        for factor in sp.Mul.make_args(rest):
            base, exp = factor.as_base_exp()
            assert base in PARAMS and exp.is_Integer and exp > 0, th
    # the masses and inertias each appear to the first power in every product
    for th in theta:
        assert all(sp.degree(th, s) <= 1 for s in (m1, m2, I1, I2)), th
    # the products the hand expansion gives: e.g. m2*l1*lc2 (cos q2 terms), g*m1*lc1 (gravity)
    assert {m2 * l1 * lc2, g * m1 * lc1, g * m2 * l1, g * m2 * lc2, I1, I2} <= set(theta)


def _match(theta_b: sp.Matrix) -> list[tuple[int, sp.Rational]]:
    """For each hand base parameter, the index of the engine's one equal to it up to a number."""
    out = []
    for hand, _ in HAND_BASE:
        found = []
        for k, th in enumerate(theta_b):
            ratio = sp.cancel(th / hand)
            if ratio.is_Rational and ratio != 0:
                found.append((k, ratio))
        assert len(found) == 1, f"{hand}: matches {found} among {list(theta_b)}"
        out.append(found[0])
    return out


def test_base_parameters_of_the_two_link_arm_are_spongs() -> None:
    eqs = two_link_equations()
    Yb, theta_b = base_parameters(*regressor(list(eqs), PARAMS))
    assert theta_b.shape == (5, 1) and Yb.shape == (2, 5)
    matches = _match(theta_b)
    assert sorted(k for k, _ in matches) == list(range(5))
    for (hand, col), (k, ratio) in zip(HAND_BASE, matches):
        for row in range(2):  # Y_k θ_k = Y_hand θ_hand, column by column
            assert identically_zero(Yb[row, k] * ratio - col[row]), (hand, row, Yb[:, k])
    for row in range(2):
        assert identically_zero((Yb * theta_b)[row] - eqs[row])


def test_the_derivation_reports_the_same_base_parameters() -> None:
    """The engine end to end (its own equations and parameter list) for the built-in arm."""
    d = shared_service().derive("two_link_arm")
    matches = _match(d.base_theta)
    assert len(d.base_theta) == 5 and sorted(k for k, _ in matches) == list(range(5))


def test_pendulum_example_of_the_docstring() -> None:
    m, ell, g_, q, qdd = (R(n) for n in ("m", "l", "g", "q", "q_ddot"))
    Y, theta = regressor([m * ell**2 * qdd + g_ * m * ell * sp.sin(q)], [m, ell, g_])
    assert dict(zip(theta, Y)) == {g_ * ell * m: sp.sin(q), ell**2 * m: qdd}


def test_numbers_stay_in_y_and_zero_equations_give_empty_matrices() -> None:
    m, x, xdd = R("m"), R("x"), R("x_ddot")
    Y, theta = regressor([2 * m * xdd + 3 * m * x, sp.Integer(0)], [m])
    assert list(theta) == [m]
    assert Y == sp.Matrix([[2 * xdd + 3 * x], [0]])
    Y0, theta0 = regressor([sp.Integer(0)], [m])
    assert theta0.shape == (0, 1) and Y0.shape == (1, 0)


@pytest.mark.parametrize("model_id", builtin_params())  # the 6-DOF arm marked slow (shared.SLOW_BUILTINS)
def test_base_parameters_are_minimal_by_numeric_rank(model_id: str) -> None:
    """The rank of Y stacked over random states is the number of identifiable parameter
    combinations; the merges must reach it (spatial chains too, where a pitching link's I_xx and
    I_zz enter only through sin² and cos²: combinations of several columns, not proportional
    ones), and Yb Θb must equal Y Θ."""
    d = shared_service().derive(model_id)
    Y, theta, Yb, theta_b = d.regressor_Y, d.regressor_theta, d.base_Y, d.base_theta
    states = sorted(Y.free_symbols, key=str)
    params = sorted(theta.free_symbols | theta_b.free_symbols, key=str)
    fY = sp.lambdify(states, Y, "numpy")
    fYb = sp.lambdify(states, Yb, "numpy")
    fth = sp.lambdify(params, theta, "numpy")
    fthb = sp.lambdify(params, theta_b, "numpy")
    rng = np.random.default_rng(11)
    rows, brows = [], []
    p = rng.uniform(0.5, 2.0, len(params))
    for _ in range(4 * Y.shape[1] + 4):
        s = rng.uniform(-2.0, 2.0, len(states))
        Ys = np.asarray(fY(*s), float).reshape(Y.shape)
        Ybs = np.asarray(fYb(*s), float).reshape(Yb.shape)
        tau = Ys @ np.asarray(fth(*p), float).ravel()
        tau_b = Ybs @ np.asarray(fthb(*p), float).ravel()
        assert np.allclose(tau, tau_b, rtol=1e-10, atol=1e-10), model_id
        rows.append(Ys)
        brows.append(Ybs)
    rank = np.linalg.matrix_rank(np.vstack(rows))
    assert rank == theta_b.shape[0], f"{model_id}: rank {rank}, {theta_b.shape[0]} base parameters"
    assert np.linalg.matrix_rank(np.vstack(brows)) == theta_b.shape[0]
