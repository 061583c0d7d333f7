"""Structural properties of the canonical form, decided symbolically.

* M(q) symmetric, and positive definite for every q and positive parameters;
* N = Ṁ − 2C skew-symmetric, Nᵀ = −N (so q̇ᵀ N q̇ = 0): with the Christoffel choice of C,
  N_kj = Σ_i (∂M_ij/∂q_k − ∂M_ki/∂q_j) q̇_i.
"""

from __future__ import annotations

import itertools
import random
from collections.abc import Sequence

import numpy as np
import sympy as sp

from lagrangelab.core.symbolic.simplify import is_zero, trig_expand

__all__ = ["is_symmetric", "positive_definite", "skew_symmetric"]


def is_symmetric(M: sp.Matrix) -> bool:
    """Mᵀ = M, entry by entry."""
    n = M.shape[0]
    return all(is_zero(M[i, j] - M[j, i]) for i in range(n) for j in range(i + 1, n))


def skew_symmetric(N: sp.Matrix) -> bool:
    """N + Nᵀ = 0, entry by entry (diagonal included).

    Entries that are expanded sums cancel structurally (``Add`` combines like terms), which
    decides most cases at once; :func:`is_zero` settles the rest.
    """
    n = N.shape[0]
    return all(sp.Add(N[i, j], N[j, i]) == 0 or is_zero(N[i, j] + N[j, i]) for i in range(n) for j in range(i, n))


def _positive_symbols(expr: sp.Expr, params: Sequence[sp.Symbol]) -> tuple[sp.Expr, dict]:
    pos = {p: sp.Symbol(str(p), positive=True) for p in params}
    return expr.xreplace(pos), pos


def _lower_bound_positive(expr: sp.Expr, q: Sequence[sp.Symbol], params: Sequence[sp.Symbol]) -> bool:
    """Prove expr > 0 for all q and positive parameters by a term-wise lower bound.

    After product-to-sum, expr = P(θ) + Σ_j c_j(θ) f_j(q) with each f_j a product of sines and
    cosines (|f_j| ≤ 1). Replacing every f_j by −sign(c_j) gives a lower bound; when that bound
    expands to a non-zero polynomial with positive coefficients in the positive parameters, the
    claim holds.
    """
    e = trig_expand(expr)
    e, _ = _positive_symbols(e, params)
    qset = set(q)
    bound = sp.Integer(0)
    groups: dict[sp.Expr, sp.Expr] = {}
    for term in sp.Add.make_args(e):
        coeff, trig = sp.Integer(1), sp.Integer(1)
        for factor in sp.Mul.make_args(term):
            if factor.free_symbols & qset:
                trig *= factor
            else:
                coeff *= factor
        groups[trig] = groups.get(trig, 0) + coeff
    for trig, coeff in groups.items():
        if trig == 1:
            bound += coeff
            continue
        if not all(isinstance(f, (sp.sin, sp.cos)) for f in sp.Mul.make_args(trig)):
            return False
        coeff = sp.expand(coeff)
        if coeff == 0:
            continue
        # |coeff| for a single-signed polynomial in positive symbols
        terms = sp.Add.make_args(coeff)
        signs = {sp.sign(t.as_coeff_Mul()[0]) for t in terms}
        if len(signs) != 1:
            return False
        bound -= coeff if signs == {1} else -coeff
    bound = sp.expand(bound)
    if bound == 0:
        return False
    return all(t.as_coeff_Mul()[0] > 0 for t in sp.Add.make_args(bound))


def positive_definite(
    M: sp.Matrix,
    q: Sequence[sp.Symbol],
    params: dict[sp.Symbol, float],
    constant_rows: Sequence[sp.Matrix] = (),
    psd_by_construction: bool = False,
) -> bool | str:
    """Is M(q) positive definite for every q and positive parameters?

    ``True`` when proved: either M is a sum AᵀDA of positive semidefinite terms
    (``psd_by_construction``) whose constant rows (free of q, with positive weights) span
    ℝⁿ, or every leading principal minor has a positive lower bound (Sylvester's criterion).
    ``False`` when a random configuration at the default parameters gives a non-positive
    eigenvalue; ``"unknown"`` when neither holds.
    """
    n = M.shape[0]
    if constant_rows and psd_by_construction:
        rows = sp.Matrix.vstack(*constant_rows)
        if rows.rank() == n:
            return True
    if n <= 4:
        minors_ok = True
        # A sum of positive semidefinite terms is positive definite iff it is non-singular, so
        # then the determinant alone decides; otherwise Sylvester needs every leading minor.
        orders = [n] if psd_by_construction else list(range(1, n + 1))
        for k in orders:
            minor = M[:k, :k].det(method="berkowitz") if k > 1 else M[0, 0]
            if not _lower_bound_positive(minor, q, list(params)):
                minors_ok = False
                break
        if minors_ok:
            return True
    # Numeric refutation at random configurations with the default parameters.
    f = sp.lambdify(list(q), M.subs(params), "numpy")
    rng = random.Random(3)
    for _ in range(64):
        point = [rng.uniform(-np.pi, np.pi) for _ in q]
        val = np.array(f(*point), dtype=float)
        if np.linalg.eigvalsh(0.5 * (val + val.T)).min() <= 1e-12:
            return False
    for point in itertools.product([0.0, np.pi / 2, np.pi], repeat=min(len(q), 3)):
        full = list(point) + [0.0] * (len(q) - len(point))
        val = np.array(f(*full), dtype=float)
        if np.linalg.eigvalsh(0.5 * (val + val.T)).min() <= 1e-12:
            return False
    return "unknown"
