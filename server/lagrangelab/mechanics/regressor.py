"""Linearity in the parameters: τ = Y(q, q̇, q̈) Θ.

Every term of the expanded equations is a product of a parameter monomial (masses, inertias,
lengths, g) and a function of the state. Θ collects the distinct monomials, and Y the state
functions that multiply them, so Y is free of every parameter that can be factored out (the masses
and inertias always can). :func:`base_parameters` then merges columns of Y that are proportional
to each other, which gives the familiar grouped parameters (``I1 + m1*lc1**2 + m2*l1**2``).

>>> import sympy as sp
>>> m, l, g, q, qdd = sp.symbols("m l g q q_ddot", real=True)
>>> Y, theta = regressor([m*l**2*qdd + g*m*l*sp.sin(q)], [m, l, g])
>>> theta
Matrix([[g*l*m], [l**2*m]])
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from .simplify import is_zero, trig_expand

__all__ = ["regressor", "base_parameters"]


def _split(term: sp.Expr, params: set[sp.Symbol]) -> tuple[sp.Expr, sp.Expr]:
    """term = monomial(params) · rest (numbers stay in rest)."""
    mono, rest = sp.Integer(1), sp.Integer(1)
    for factor in sp.Mul.make_args(term):
        base, _ = factor.as_base_exp()
        if factor.is_Number:
            rest *= factor
        elif base in params:
            mono *= factor
        else:
            rest *= factor
    return mono, rest


def regressor(equations: Sequence[sp.Expr], parameters: Sequence[sp.Symbol]) -> tuple[sp.Matrix, sp.Matrix]:
    """Y and Θ with Y·Θ equal to ``equations`` (identically)."""
    params = set(parameters)
    columns: dict[sp.Expr, list[sp.Expr]] = {}
    order: list[sp.Expr] = []
    n = len(equations)
    for k, eq in enumerate(equations):
        for term in sp.Add.make_args(trig_expand(eq)):
            if term == 0:
                continue
            mono, rest = _split(term, params)
            if mono not in columns:
                columns[mono] = [sp.Integer(0)] * n
                order.append(mono)
            columns[mono][k] += rest
    order.sort(key=lambda m: (sp.default_sort_key(m)))
    theta = sp.Matrix(order) if order else sp.zeros(0, 1)
    Y = sp.Matrix([[columns[m][k] for m in order] for k in range(n)]) if order else sp.zeros(n, 0)
    Y = Y.applyfunc(lambda e: sp.factor_terms(sp.collect(e, sorted(e.free_symbols, key=str))) if e != 0 else e)
    return Y, theta


def base_parameters(Y: sp.Matrix, theta: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
    """Merge columns of Y that are constant multiples of an earlier column.

    If Y[:, j] = c · Y[:, i] for a number c, then Y_i θ_i + Y_j θ_j = Y_i (θ_i + c θ_j).
    """
    n, p = Y.shape
    keep: list[int] = []
    merged: list[sp.Expr] = []
    for j in range(p):
        col = Y[:, j]
        for idx, i in enumerate(keep):
            ref = Y[:, i]
            ratio = None
            for a, b in zip(col, ref):
                if b == 0 and a == 0:
                    continue
                if b == 0 or a == 0:
                    ratio = None
                    break
                r = sp.cancel(a / b)
                if not r.is_Number or (ratio is not None and r != ratio):
                    ratio = None
                    break
                ratio = r
            if ratio is not None and all(is_zero(a - ratio * b, allow_numeric=False) for a, b in zip(col, ref)):
                merged[idx] += ratio * theta[j]
                break
        else:
            keep.append(j)
            merged.append(theta[j])
    Yb = Y[:, keep] if keep else sp.zeros(n, 0)
    return Yb, sp.Matrix([sp.factor_terms(m) for m in merged]) if merged else sp.zeros(0, 1)
