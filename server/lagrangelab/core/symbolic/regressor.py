"""Linearity in the parameters: τ = Y(q, q̇, q̈) Θ.

Every term of the expanded equations is a product of a parameter monomial (masses, inertias,
lengths, g) and a function of the state. Θ collects the distinct monomials, and Y the state
functions that multiply them, so Y is free of every parameter that can be factored out (the masses
and inertias always can). :func:`base_parameters` then merges the columns of Y that are
combinations of others, which gives the familiar grouped parameters (``I1 + m1*lc1**2 + m2*l1**2``),
as many as Y's rank.

>>> import sympy as sp
>>> m, l, g, q, qdd = sp.symbols("m l g q q_ddot", real=True)
>>> Y, theta = regressor([m*l**2*qdd + g*m*l*sp.sin(q)], [m, l, g])
>>> list(theta)
[l**2*m, g*l*m]
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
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


def base_parameters(Y: sp.Matrix, theta: sp.Matrix, samples: np.ndarray | None = None,
                    combination: Callable[[int, dict[int, sp.Rational]], bool] | None = None,
                    report: dict | None = None) -> tuple[sp.Matrix, sp.Matrix]:
    """The base parameters: a column of Y that is a combination of earlier kept columns is merged.

    If Y_j = Σ_i c_i Y_i (numbers c_i), then Σ_i Y_i θ_i + Y_j θ_j = Σ_i Y_i (θ_i + c_i θ_j), so
    Θ_b has one entry per independent column: the identifiable combinations of the parameters
    (``I1 + m1*lc1**2 + m2*l1**2``; for a pitching link, I_xx and I_zz, which enter only through
    sin² and cos², merge with the masses' terms). Dependencies are found numerically
    (``samples[j]``: column j at random states, the same states for every column; computed here
    when not given), the coefficients made rational and each merge confirmed exactly
    (``combination(j, {i: c_i})``: Y_j = Σ c_i Y_i; by ``expand`` when not given). A dependency
    whose coefficients are not confirmed leaves its column kept: Θ_b then is not minimal, never wrong.
    ``report``, when given, gets ``rank``: Y's rank at the sampled states (= len(Θ_b) when minimal).
    """
    n, p = Y.shape
    if samples is None:
        samples = _samples(Y)
    if combination is None:
        def combination(j: int, coeffs: dict[int, sp.Rational]) -> bool:
            return all(sp.expand(Y[k, j] - sum((c * Y[k, i] for i, c in coeffs.items()), sp.Integer(0))) == 0 for k in range(n))
    keep: list[int] = []
    merged: list[sp.Expr] = []
    for j in range(p):
        coeffs = _dependency(samples, keep, j)
        if coeffs is not None and combination(j, coeffs):
            for i, c in coeffs.items():
                merged[keep.index(i)] += c * theta[j]
            continue
        keep.append(j)
        merged.append(theta[j])
    if report is not None:
        peaks = np.abs(samples).max(axis=1, keepdims=True)
        report["rank"] = int(np.linalg.matrix_rank((samples / np.where(peaks > 0, peaks, 1.0)).T)) if p else 0
    Yb = Y[:, keep] if keep else sp.zeros(n, 0)
    return Yb, sp.Matrix([sp.factor_terms(m) for m in merged]) if merged else sp.zeros(0, 1)


#: up to this many columns of Y, a column is tested against every combination of the kept ones
#: (least squares); beyond (a chain with full symbolic inertias: hundreds of columns, whose
#: combinations have coefficients no float recovers), only against multiples of one kept column
COMBINATIONS_MAX_COLUMNS = 60


def _dependency(samples: np.ndarray, keep: list[int], j: int) -> dict[int, sp.Rational] | None:
    """{i: c_i} with column j = Σ c_i · column i over the kept columns (least squares on the
    samples, residual below 1e-9 of the column; a single column i beyond
    :data:`COMBINATIONS_MAX_COLUMNS`), the c_i as simple rationals; None if independent."""
    w = samples[j]
    scale = np.abs(w).max()
    if scale == 0:
        return {}
    if not keep:
        return None
    A = samples[keep].T
    if samples.shape[0] > COMBINATIONS_MAX_COLUMNS:
        pivot = int(np.argmax(np.abs(w)))
        usable = np.abs(A[pivot]) > 1e-12 * np.abs(A).max(axis=0)
        ratios = np.where(usable, w[pivot] / np.where(usable, A[pivot], 1.0), 0.0)
        residual = np.abs(A * ratios - w[:, None]).max(axis=0)
        hits = np.flatnonzero(usable & (residual <= 1e-9 * scale))
        if not len(hits):
            return None
        c = np.zeros(len(keep))
        c[hits[0]] = ratios[hits[0]]
    else:
        c, *_ = np.linalg.lstsq(A, w, rcond=None)
        if np.abs(A @ c - w).max() > 1e-9 * scale:
            return None
    out = {}
    for i, ci in zip(keep, c):
        if abs(ci) > 1e-9:
            out[i] = sp.nsimplify(float(ci), rational=True, tolerance=1e-9 * max(1.0, abs(ci)))
    return out


def _samples(Y: sp.Matrix, points: int | None = None) -> np.ndarray:
    """Y's columns at random states (row j: column j's entries at every state, in order)."""
    n, p = Y.shape
    syms = sorted(Y.free_symbols, key=str)
    points = points or 2 * (p // max(n, 1)) + 4
    f = sp.lambdify(syms, Y, "numpy")
    rng = np.random.default_rng(5)
    vals = [np.asarray(f(*rng.uniform(0.3, 1.7, len(syms))), dtype=float).reshape(n, p) for _ in range(points)]
    return np.concatenate(vals, axis=0).T
