"""Fast simplification to textbook form, and exact zero tests.

Blanket ``simplify``/``trigsimp`` take minutes on a 5-link arm. The expressions of rigid-body
dynamics are polynomials in sines and cosines of sums of coordinates, for which product-to-sum
(``fu.TR8``) followed by ``expand`` is exact and fast: ``cos q1 cos(q1+q2) + sin q1 sin(q1+q2)``
becomes ``cos q2``. Squares turn into double angles on the way (``sin²q = (1 − cos 2q)/2``);
entries that keep a double angle get a ``trigsimp`` back to powers (cheap, since they are small
by then). Last, terms are collected by the masses so that the two-link arm reads
``I1 + I2 + m1*lc1**2 + m2*(l1**2 + 2*l1*lc2*cos(q2) + lc2**2)``.

>>> import sympy as sp
>>> q1, q2, l = sp.symbols("q1 q2 l", real=True)
>>> textbook(l**2*sp.sin(q1)**2 + l**2*sp.cos(q1)**2)
l**2
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Sequence

import sympy as sp
from sympy.simplify.fu import TR8

__all__ = ["textbook", "textbook_matrix", "is_zero", "trig_expand"]


def _has_multiple_angles(expr: sp.Expr) -> bool:
    for f in expr.atoms(sp.sin, sp.cos):
        arg = f.args[0]
        terms = sp.Add.make_args(sp.expand(arg))
        for term in terms:
            coeff, _ = term.as_coeff_Mul()
            if coeff.is_Rational and abs(coeff) != 1:
                return True
    return False


def _needs_product_to_sum(expr: sp.Expr) -> bool:
    """True when some term multiplies two or more sines/cosines (or raises one to a power)."""
    for term in sp.Add.make_args(expr):
        count = 0
        for factor in sp.Mul.make_args(term):
            base, exp = factor.as_base_exp()
            if isinstance(base, (sp.sin, sp.cos)):
                count += int(exp) if exp.is_Integer and exp > 0 else 2
            elif factor.has(sp.sin, sp.cos) and not isinstance(factor, (sp.sin, sp.cos)):
                return True
        if count >= 2:
            return True
    return False


def trig_expand(expr: sp.Expr) -> sp.Expr:
    """Product-to-sum then expand: a canonical sum of terms, exact for trig polynomials."""
    expr = sp.expand(expr)
    if expr.has(sp.sin, sp.cos) and _needs_product_to_sum(expr):
        expr = sp.expand(TR8(expr))
    return expr


def textbook(expr: sp.Expr, collect_by: Sequence[sp.Symbol] = ()) -> sp.Expr:
    """Simplify ``expr`` to a compact, readable form (exactly equal to it).

    Steps: ``expand(TR8(expand(e)))``; if a double angle is left, ``trigsimp`` (falling back to
    the expanded form when that is not shorter); then ``collect`` by ``collect_by`` (masses).
    """
    expr = sp.sympify(expr)
    if expr.is_Number:
        return expr
    out = trig_expand(expr)
    if out.has(sp.sin, sp.cos) and _has_multiple_angles(out) and sp.count_ops(out) < 400:
        candidate = sp.trigsimp(out)
        if sp.count_ops(candidate) <= sp.count_ops(out):
            out = candidate
    if collect_by:
        present = [s for s in collect_by if out.has(s)]
        if present:
            collected = sp.collect(out, present)
            if sp.count_ops(collected) <= sp.count_ops(out):
                out = collected
    return out


def textbook_matrix(mat: sp.Matrix, collect_by: Sequence[sp.Symbol] = ()) -> sp.Matrix:
    """:func:`textbook` applied entrywise (a symmetric matrix is simplified once per pair)."""
    rows, cols = mat.shape
    out = sp.zeros(rows, cols)
    symmetric = rows == cols and all(
        sp.expand(mat[i, j] - mat[j, i]) == 0 for i in range(rows) for j in range(i + 1, cols)
    )
    for i in range(rows):
        for j in range(cols):
            if symmetric and j < i:
                out[i, j] = out[j, i]
            else:
                out[i, j] = textbook(mat[i, j], collect_by)
    return out


def _random_point(symbols: Iterable[sp.Symbol], rng: random.Random) -> dict[sp.Symbol, sp.Float]:
    point = {}
    for s in symbols:
        value = rng.uniform(0.3, 1.7) * rng.choice([1, 1, -1]) if not s.is_positive else rng.uniform(0.3, 1.7)
        point[s] = sp.Float(value, 30)
    return point


def numerically_zero(expr: sp.Expr, trials: int = 6, seed: int = 7, tol: float = 1e-18) -> bool:
    """True when ``expr`` evaluates to zero (30 digits) at ``trials`` random points."""
    rng = random.Random(seed)
    syms = sorted(expr.free_symbols, key=str)
    for _ in range(trials):
        point = _random_point(syms, rng)
        try:
            value = sp.N(expr.xreplace(point), 30)
        except (TypeError, ValueError, ZeroDivisionError):
            return False
        if value.has(sp.zoo, sp.nan, sp.oo):
            return False
        try:
            if abs(complex(value)) > tol:
                return False
        except TypeError:
            return False
    return True


def is_zero(expr: sp.Expr, allow_numeric: bool = True) -> bool:
    """Decide ``expr ≡ 0`` identically.

    Exact first (``expand``, product-to-sum, then ``simplify`` for small expressions); when the
    symbolic tests cannot close it, a numeric identity test at random points to 30 digits (the
    Schwartz-Zippel argument: a non-zero analytic expression vanishes at random points with
    probability zero). A definite non-zero at any random point is a definite no.
    """
    expr = sp.sympify(expr)
    if expr == 0:
        return True
    expanded = sp.expand(expr)
    if expanded == 0:
        return True
    if not numerically_zero(expanded, trials=3):
        return False
    if trig_expand(expanded) == 0:
        return True
    if sp.count_ops(expanded) < 300:
        try:
            if sp.simplify(expanded) == 0:
                return True
        except (TypeError, ValueError, RecursionError):
            pass
    return allow_numeric and numerically_zero(expanded, trials=8, seed=11)
