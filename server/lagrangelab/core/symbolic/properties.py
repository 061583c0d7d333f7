"""Structural properties of the canonical form, decided symbolically.

* M(q) symmetric, and positive definite for every q and positive parameters;
* N = Ṁ − 2C skew-symmetric, Nᵀ = −N (so q̇ᵀ N q̇ = 0): with the Christoffel choice of C,
  N_kj = Σ_i (∂M_ij/∂q_k − ∂M_ki/∂q_j) q̇_i.
"""

from __future__ import annotations

import itertools
import random
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.symbolic.simplify import is_zero, trig_expand

__all__ = ["is_symmetric", "positive_definite", "skew_symmetric", "Definiteness", "tree_positive_definite"]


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


#: Sylvester's criterion is tried only on mass matrices with at most this many terms in all
#: (a 4 × 4 determinant of larger entries took minutes: the proof must stay bounded)
SYLVESTER_MAX_TERMS = 160
#: random configurations of the numeric check, beside the 3^k grid of 0, π/2, π
CHECK_CONFIGURATIONS = 64


@dataclass(frozen=True)
class Definiteness:
    """What is known of M(q) > 0 and how: ``status`` "proved" (for every q and positive
    parameters, by ``method``), "checked" (positive at ``configurations`` configurations at the
    default parameters, not proved), "refuted" (a configuration where it fails), "unknown"."""

    status: str
    method: str
    configurations: int = 0

    @property
    def value(self) -> bool | str:
        """The contract's ``mass_matrix_positive_definite``: true only when proved."""
        return {"proved": True, "refuted": False}.get(self.status, "unknown")

    def as_dict(self) -> dict[str, Any]:
        return {"status": self.status, "method": self.method, "configurations": self.configurations}


def _size(M: sp.Matrix) -> int:
    return sum(len(sp.Add.make_args(e)) for e in M)


def positive_definite(
    M: sp.Matrix,
    q: Sequence[sp.Symbol],
    params: dict[sp.Symbol, float],
    constant_rows: Sequence[sp.Matrix] = (),
    psd_by_construction: bool = False,
    structure: str | None = None,
    terms: int | None = None,
) -> Definiteness:
    """Is M(q) positive definite for every q and positive parameters?

    Proved when M is a sum AᵀDA of positive semidefinite terms (``psd_by_construction``) whose
    constant rows (free of q, with positive weights) span ℝⁿ, or by the model's structure
    (``structure``: the reason, e.g. :func:`tree_positive_definite`), or when every leading
    principal minor has a positive lower bound (Sylvester's criterion; only for small M, so the
    proof stays bounded: ``terms``, the number of terms of M's expanded entries). Otherwise M is evaluated at random configurations at the default
    parameters: a non-positive eigenvalue refutes the claim, else it is "checked", not proved.
    """
    n = M.shape[0]
    if constant_rows and psd_by_construction:
        rows = sp.Matrix.vstack(*constant_rows)
        if rows.rank() == n:
            return Definiteness("proved", "construction: M is a sum of terms AᵀDA ≥ 0 whose constant rows span every direction")
    if structure:
        return Definiteness("proved", structure)
    if n <= 4 and (terms if terms is not None else _size(M)) <= SYLVESTER_MAX_TERMS:
        # A sum of positive semidefinite terms is positive definite iff it is non-singular, so
        # then the determinant alone decides; otherwise Sylvester needs every leading minor.
        orders = [n] if psd_by_construction else list(range(1, n + 1))
        if all(_lower_bound_positive(M[:k, :k].det(method="berkowitz") if k > 1 else M[0, 0], q, list(params)) for k in orders):
            return Definiteness("proved", "Sylvester's criterion: every leading principal minor has a positive lower bound")
    return _checked(M, q, params)


def _checked(M: sp.Matrix, q: Sequence[sp.Symbol], params: dict[sp.Symbol, float]) -> Definiteness:
    """Numeric test at random configurations and on the grid of 0, π/2, π (default parameters)."""
    f = sp.lambdify(list(q), M.xreplace({k: sp.Float(v) for k, v in params.items()}), "numpy")
    rng = random.Random(3)
    points = [[rng.uniform(-np.pi, np.pi) for _ in q] for _ in range(CHECK_CONFIGURATIONS)]
    points += [list(p) + [0.0] * (len(q) - len(p)) for p in itertools.product([0.0, np.pi / 2, np.pi], repeat=min(len(q), 3))]
    for point in points:
        val = np.array(f(*point), dtype=float)
        if np.linalg.eigvalsh(0.5 * (val + val.T)).min() <= 1e-12:
            return Definiteness("refuted", f"M has an eigenvalue ≤ 0 at q = ({', '.join(f'{x:.3g}' for x in point)})", 1)
    return Definiteness("checked", "no proof found; positive at every configuration tried, at the default parameters", len(points))


def _positive_for_positive_params(e: sp.Expr) -> bool:
    """e > 0 for all positive parameters: a positive number, or a sum/product of positive parts."""
    e = sp.sympify(e)
    if e.is_number:
        return bool(e > 0)
    if e.is_Symbol:
        return True  # parameters are positive (the contract's premise)
    if e.is_Add or e.is_Mul:
        return all(_positive_for_positive_params(a) for a in e.args)
    if e.is_Pow:
        return _positive_for_positive_params(e.base)
    return False


def _inertia_positive_definite(I: sp.Matrix | None, params: dict[sp.Symbol, float]) -> str | None:
    """"" when I > 0 for all positive parameters (numbers, or a diagonal of positive terms),
    "assumed" when I has products of inertia as parameters and is positive definite at the
    defaults (as every physical inertia tensor of a body with volume), None otherwise."""
    if I is None:
        return None
    if not I.free_symbols:
        return "" if np.linalg.eigvalsh(np.array(I.evalf(), dtype=float)).min() > 0 else None
    off = [I[i, j] for i in range(3) for j in range(3) if i != j]
    if all(o == 0 for o in off) and all(_positive_for_positive_params(I[i, i]) for i in range(3)):
        return ""
    values = np.array(I.xreplace({k: sp.Float(v) for k, v in params.items()}).evalf(), dtype=float)
    return "assumed" if not np.isnan(values).any() and np.linalg.eigvalsh(values).min() > 0 else None


def tree_positive_definite(links: Sequence[Any], params: dict[sp.Symbol, float]) -> str | None:
    """The structural proof of M(q) > 0 for a kinematic tree, or None when it does not apply.

    K = ½ q̇ᵀ M q̇ = 0 forces q̇ = 0, joint by joint from the root: once the rates of a joint's
    ancestors vanish, its child moves with that joint alone, ω = a q̇_j (revolute) or
    v = a q̇_j (prismatic), and ½ ωᵀ I ω or ½ m v·v > 0 unless q̇_j = 0. So it suffices that
    every revolute joint's child has a positive definite inertia tensor and every prismatic
    joint's child a positive mass, at every q.
    """
    assumed = False
    for lk in links:
        j = lk.joint
        if j is None or j.type == "fixed":
            continue
        if lk.mass is None or not _positive_for_positive_params(lk.mass):
            return None
        if j.type == "revolute":
            pd = _inertia_positive_definite(lk.inertia, params)
            if pd is None:
                return None
            assumed = assumed or pd == "assumed"
    text = ("the tree's structure: K = 0 forces every joint rate to vanish, root first, since each revolute "
            "joint's child has a positive definite inertia tensor and each prismatic joint's child a mass")
    if assumed:
        text += (" (inertia tensors with products of inertia as parameters are taken positive definite, as they are "
                 "at the default values and for every solid body)")
    return text
