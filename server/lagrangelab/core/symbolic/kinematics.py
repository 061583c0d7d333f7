"""Kinematics of the centres of mass: Jacobians, virtual displacements, angular velocity.

For a body with centre of mass r_i(q) (inertial frame):

.. math::

    v_i = J_i(q)\\,\\dot q, \\qquad J_i = \\partial r_i / \\partial q, \\qquad
    \\delta r_i = J_i\\,\\delta q

and with body-to-inertial rotation R(q), the body-frame angular velocity follows from

.. math::

    S(\\omega_b) = R^\\top \\dot R, \\qquad \\omega_b = W(q)\\,\\dot q .

For a planar body R = R_z(θ(q)), so ω_b = (0, 0, θ̇) and W = [0; 0; ∂θ/∂q].
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Sequence

import sympy as sp

from lagrangelab.core.symbolic.canonical_order import canonical_sum, sort_key
from lagrangelab.core.symbolic.simplify import polynomial_basis_active, trig_expand
from lagrangelab.core.symbolic.trig_ring import expanded_jacobian, expanded_product

__all__ = ["jacobian", "virtual_displacement", "distributed_product", "time_derivative", "skew", "vee", "angular_velocity_body", "body_rate_matrix"]


def jacobian(vec: sp.Matrix, q: Sequence[sp.Symbol]) -> sp.Matrix:
    """J = ∂vec/∂q, one column per coordinate (read from the polynomials when ``vec`` is an
    expanded trigonometric polynomial: :func:`.trig_ring.expanded_jacobian`, the same tree)."""
    J = expanded_jacobian(list(vec), list(q))
    return J if J is not None else sp.Matrix(vec).jacobian(list(q))


def virtual_displacement(J: sp.Matrix, dq: sp.Matrix) -> sp.Matrix:
    """δr = J δq, each entry expanded (read from the polynomials when J is an expanded
    trigonometric polynomial: :func:`.trig_ring.expanded_product`, the same tree; with float
    coefficients distributed term by term, :func:`distributed_product`, the same tree)."""
    dr = expanded_product(J, list(dq))
    if dr is None:
        dr = distributed_product(J, list(dq))
    return dr if dr is not None else (J * dq).applyfunc(sp.expand)


def _monomial(t: sp.Expr) -> bool:
    """A number, or a product of a number and powers (integer exponents) of symbols and of
    functions of single symbols: a term ``expand`` leaves as it is."""
    for f in (t.args if t.is_Mul else (t,)):
        if f.is_Pow:
            if not f.exp.is_Integer:
                return False
            f = f.base
        if not (f.is_Rational or f.is_Float or f.is_Symbol or (isinstance(f, sp.Function) and all(a.is_Symbol for a in f.args))):
            return False
    return True


def distributed_product(J: sp.Matrix, v: Sequence[sp.Symbol]) -> sp.Matrix | None:
    """``(J * v).applyfunc(sp.expand)`` for symbols ``v`` not in J and entries of J that are
    expanded sums of monomials (:func:`_monomial`), else None: Σ_k J_rk v_k written term by
    term, each product t·v_k with v_k put among t's factors where Mul's canonical order
    (``Basic.compare``, :func:`.canonical_order.sort_key`) puts it, and the sum built in its
    canonical order (:func:`.canonical_order.canonical_sum`): no two terms alike, each holds
    its own v_k, so nothing combines."""
    if set(v) & J.free_symbols or J.shape[1] != len(v):
        return None
    keys: dict[sp.Basic, tuple] = {}

    def key(e: sp.Basic) -> tuple:
        got = keys.get(e)
        if got is None:
            got = keys[e] = sort_key(e)
        return got

    rows = []
    for r in range(J.shape[0]):
        terms = []
        for k, vk in enumerate(v):
            for t in sp.Add.make_args(J[r, k]):
                if t == 0:
                    continue
                if not _monomial(t):
                    return None
                terms.append(_times(t, vk, key))
        rows.append([canonical_sum(terms)])
    return sp.Matrix(rows)


def _times(t: sp.Expr, s: sp.Symbol, key: Callable[[sp.Basic], tuple]) -> sp.Expr:
    """t·s for a monomial t and a symbol s not in it, made in Mul's canonical order."""
    if t is sp.S.One:
        return s
    factors = list(t.args) if t.is_Mul else [t]
    coeff = [factors.pop(0)] if factors[0].is_Number else []
    ks = [key(f) for f in factors]
    factors.insert(bisect.bisect(ks, key(s)), s)
    return sp.Mul._from_args([*coeff, *factors], True)


def time_derivative(
    expr: sp.Expr | sp.Matrix,
    q: Sequence[sp.Symbol],
    qd: Sequence[sp.Symbol],
    qdd: Sequence[sp.Symbol] = (),
    t: sp.Symbol | None = None,
) -> sp.Expr | sp.Matrix:
    """d/dt of an expression of (q, q̇, t) by the chain rule, with plain symbols:

    .. math:: \\frac{d f}{dt} = \\sum_i \\frac{\\partial f}{\\partial q_i}\\dot q_i
              + \\sum_i \\frac{\\partial f}{\\partial \\dot q_i}\\ddot q_i + \\frac{\\partial f}{\\partial t}

    >>> x, xd, xdd = sp.symbols("x x_dot x_ddot")
    >>> time_derivative(x**2 * xd, [x], [xd], [xdd])
    x**2*x_ddot + 2*x*x_dot**2
    """
    out = sum((sp.diff(expr, qi) * qdi for qi, qdi in zip(q, qd)), sp.zeros(*expr.shape) if isinstance(expr, sp.MatrixBase) else sp.Integer(0))
    for qdi, qddi in zip(qd, qdd):
        out += sp.diff(expr, qdi) * qddi
    if t is not None:
        out += sp.diff(expr, t)
    return out


def skew(w: Sequence[sp.Expr]) -> sp.Matrix:
    """S(ω), the matrix with S(ω) r = ω × r."""
    wx, wy, wz = w
    return sp.Matrix([[0, -wz, wy], [wz, 0, -wx], [-wy, wx, 0]])


def vee(S: sp.Matrix) -> sp.Matrix:
    """The vector ω of a skew-symmetric S(ω) (averaging the two copies of each entry)."""
    return sp.Matrix([(S[2, 1] - S[1, 2]) / 2, (S[0, 2] - S[2, 0]) / 2, (S[1, 0] - S[0, 1]) / 2])


def _simplify_rate(e: sp.Expr) -> sp.Expr:
    """ω's entry expanded; in the Fourier basis then ``trigsimp`` (short entries). In the polynomial
    basis the reduced polynomial in sin q_i, cos q_i is already canonical (and ``trigsimp`` would
    write angle sums back, which the ring does not hold: a bicycle's front wheel, 11 s)."""
    e = trig_expand(e)
    if polynomial_basis_active():
        return e
    if e.has(sp.sin, sp.cos) and sp.count_ops(e) < 300:
        e = sp.trigsimp(e)
    return e


def angular_velocity_body(R: sp.Matrix, q: Sequence[sp.Symbol], qd: Sequence[sp.Symbol]) -> sp.Matrix:
    """ω_b from S(ω_b) = Rᵀ Ṙ (simplified; linear in q̇)."""
    Rdot = time_derivative(R, q, qd)
    S = R.T * Rdot
    return vee(S).applyfunc(_simplify_rate)


def body_rate_matrix(omega_b: sp.Matrix, qd: Sequence[sp.Symbol]) -> sp.Matrix:
    """W(q) = ∂ω_b/∂q̇, so that ω_b = W q̇."""
    return omega_b.jacobian(list(qd))
