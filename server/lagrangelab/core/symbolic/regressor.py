"""Linearity in the parameters: τ = Y(q, q̇, q̈) Θ.

Every term of the expanded equations is a product of a parameter monomial (masses, inertias,
lengths, g) and a function of the state. Θ collects the distinct monomials, and Y the state
functions that multiply them, so Y is free of every parameter that can be factored out (the masses
and inertias always can). :func:`base_parameters` then merges columns of Y that are proportional
to each other, which gives the familiar grouped parameters (``I1 + m1*lc1**2 + m2*l1**2``).

>>> import sympy as sp
>>> m, l, g, q, qdd = sp.symbols("m l g q q_ddot", real=True)
>>> Y, theta = regressor([m*l**2*qdd + g*m*l*sp.sin(q)], [m, l, g])
>>> list(theta)
[l**2*m, g*l*m]
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import sympy as sp

from lagrangelab.core.symbolic.simplify import trig_expand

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
    columns: dict[sp.Expr, list[list[sp.Expr]]] = {}
    order: list[sp.Expr] = []
    n = len(equations)
    for k, eq in enumerate(equations):
        for term in sp.Add.make_args(trig_expand(eq)):
            if term == 0:
                continue
            mono, rest = _split(term, params)
            if mono not in columns:
                columns[mono] = [[] for _ in range(n)]
                order.append(mono)
            columns[mono][k].append(rest)  # summed once below: += on a growing Add is quadratic
    order.sort(key=lambda m: (sp.default_sort_key(m)))
    theta = sp.Matrix(order) if order else sp.zeros(0, 1)
    Y = sp.Matrix([[sp.Add(*columns[m][k]) for m in order] for k in range(n)]) if order else sp.zeros(n, 0)
    return Y, theta


def base_parameters(Y: sp.Matrix, theta: sp.Matrix, prints: Sequence[Sequence[complex]] | None = None,
                    proportional: Callable[[int, int, sp.Rational], bool] | None = None) -> tuple[sp.Matrix, sp.Matrix]:
    """Merge columns of Y that are constant multiples of an earlier column.

    If Y[:, j] = c · Y[:, i] for a number c, then Y_i θ_i + Y_j θ_j = Y_i (θ_i + c θ_j).
    Candidates are found by numeric fingerprints (``prints``: each column's entries at two random
    states; computed here when not given) and each merge is confirmed exactly (``proportional(j,
    i, c)``: Y[:, j] = c Y[:, i]; by ``expand`` when not given).
    """
    n, p = Y.shape
    if prints is None:
        prints = _fingerprints(Y)
    if proportional is None:
        def proportional(j: int, i: int, c: sp.Rational) -> bool:
            return all(sp.expand(a - c * b) == 0 for a, b in zip(Y[:, j], Y[:, i]))
    keep: list[int] = []
    merged: list[sp.Expr] = []
    for j in range(p):
        fj = prints[j]
        for idx, i in enumerate(keep):
            fi = prints[i]
            pivot = max(range(len(fi)), key=lambda k: abs(fi[k]))
            if abs(fi[pivot]) < 1e-12:
                continue
            ratio = fj[pivot] / fi[pivot]
            if all(abs(a - ratio * b) <= 1e-9 * (1 + abs(a)) for a, b in zip(fj, fi)):
                exact = sp.nsimplify(ratio.real, rational=True, tolerance=1e-10)
                if proportional(j, i, exact):
                    merged[idx] += exact * theta[j]
                    break
        else:
            keep.append(j)
            merged.append(theta[j])
    Yb = Y[:, keep] if keep else sp.zeros(n, 0)
    return Yb, sp.Matrix([sp.factor_terms(m) for m in merged]) if merged else sp.zeros(0, 1)


def _fingerprints(Y: sp.Matrix) -> list[list[complex]]:
    """Each column's entries at two random states (the same states for every column)."""
    import random

    syms = sorted(Y.free_symbols, key=str)
    rng = random.Random(5)
    points = [{s: sp.Float(rng.uniform(0.3, 1.7), 20) for s in syms} for _ in range(2)]
    return [[complex(sp.N(e.xreplace(pt))) for pt in points for e in Y[:, j]] for j in range(Y.shape[1])]
