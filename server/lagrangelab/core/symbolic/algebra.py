"""The algebra the derivation computes in: expanded trigonometric polynomials, three ways.

The steps of :mod:`.steps` multiply Jacobians, differentiate M(q), sum Christoffel symbols and
compare two constructions of the same equations. They do it through one small interface, so that
the same step code runs on

* :class:`RingAlgebra` over a :class:`~.fourier_ring.FourierRing` (the Fourier basis,
  cos(k·q) and sin(k·q) times monomials: planar chains and small arms) or a
  :class:`~.trig_ring.TrigRing` (the polynomial basis in sin q_i, cos q_i: spatial arms), where an
  element is canonical, so a product is exact and an identity check is ``a == b``;
* :class:`ExprAlgebra`, sympy expression trees (``trig_expand`` after each product): every model
  whose expressions are not polynomials of that kind (a sine of q/2, a division by a coordinate,
  a float), where zero tests fall back to :func:`.simplify.is_zero`.

:func:`algebra_for` picks by the structure of the model's expressions. Display forms (collected by
the masses, double angles read back as powers) are made by :meth:`display` from either.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import sympy as sp
from sympy.polys.polyerrors import CoercionFailed

from lagrangelab.core.symbolic.fourier_ring import FourierRing
from lagrangelab.core.symbolic.regressor import base_parameters
from lagrangelab.core.symbolic.regressor import regressor as expr_regressor
from lagrangelab.core.symbolic.simplify import display, factor_groups, is_zero, scale, trig_expand
from lagrangelab.core.symbolic.trig_ring import TrigRing

__all__ = ["ExprAlgebra", "RingAlgebra", "algebra_for"]

#: entries up to this many terms have their double angles read back as powers where shorter
#: (:func:`.simplify.display`); the largest such entry of a built-in model has 37 terms
ENTRY_ANGLE_FORMS_MAX_TERMS = 200


class ExprAlgebra:
    """Expanded sympy sums (``trig_expand`` keeps them canonical in the Fourier basis)."""

    exact = False
    fourier = False
    name = "expression trees"
    zero = sp.Integer(0)

    def to(self, e: Any) -> sp.Expr:
        return trig_expand(sp.sympify(e))

    def back(self, x: sp.Expr) -> sp.Expr:
        return x

    def gen(self, s: sp.Symbol) -> sp.Expr:
        return s

    def sum(self, xs: Iterable[sp.Expr]) -> sp.Expr:
        return sp.Add(*xs)

    def mul(self, a: sp.Expr, b: sp.Expr) -> sp.Expr:
        return trig_expand(a * b)

    def scale(self, x: sp.Expr, factor: sp.Expr) -> sp.Expr:
        """factor · x for a monomial factor (a rate, a number), distributed over the terms."""
        return scale(x, factor)

    def diff(self, x: sp.Expr, s: sp.Symbol) -> sp.Expr:
        return sp.diff(x, s)

    def is_zero(self, x: sp.Expr) -> bool:
        return x == 0 or is_zero(x)

    def equal(self, a: sp.Expr, b: sp.Expr) -> bool:
        return sp.Add(a, -b) == 0 or is_zero(a - b)

    def nterms(self, x: sp.Expr) -> int:
        return len(sp.Add.make_args(x)) if x != 0 else 0

    def display(self, x: sp.Expr, collect_by: Sequence[sp.Symbol]) -> sp.Expr:
        return display(x, collect_by)

    def factored(self, x: sp.Expr, collect_by: Sequence[sp.Symbol], keep: set[sp.Symbol]) -> sp.Expr:
        """The display form with each mass group's common state factor pulled out."""
        return factor_groups(self.display(x, collect_by), keep)

    def regressor(self, xs: Sequence[sp.Expr], params: Sequence[sp.Symbol]) -> tuple[sp.Matrix, sp.Matrix]:
        return expr_regressor([self.back(x) for x in xs], params)

    def base_parameters(self, Y: sp.Matrix, theta: sp.Matrix, report: dict | None = None) -> tuple[sp.Matrix, sp.Matrix]:
        return base_parameters(Y, theta, report=report)


class RingAlgebra(ExprAlgebra):
    """Canonical ring elements (:class:`FourierRing` or :class:`TrigRing`); sympy only for display."""

    exact = True

    def __init__(self, ring: FourierRing | TrigRing) -> None:
        self.ring = ring
        self.fourier = isinstance(ring, FourierRing)
        self.name = "fourier ring" if self.fourier else "polynomial ring"
        gens = ring.gens if self.fourier else ring.others
        #: generators that are not symbols (sqrt(2), cos(alpha)): identities among them are not the ring's
        self.atoms = any(not g.is_Symbol for g in gens)
        self.zero = ring.zero if self.fourier else ring.R.zero

    def to(self, e: Any) -> Any:
        return self.ring.to(e)

    def back(self, x: Any) -> sp.Expr:
        return self.ring.back(x)

    def gen(self, s: sp.Symbol) -> Any:
        return self.ring.gen(s)

    def sum(self, xs: Iterable[Any]) -> Any:
        if self.fourier:
            return self.ring.sum(xs)
        out = self.zero
        for x in xs:
            out = out + x
        return out

    def mul(self, a: Any, b: Any) -> Any:
        return self.ring.mul(a, b) if self.fourier else self.ring.reduce(a * b)

    def scale(self, x: Any, factor: sp.Expr) -> Any:
        factor = sp.sympify(factor)
        if factor.is_Rational:
            return x * factor if self.fourier else x * self.ring.R.domain.convert(factor)
        return self.mul(x, self.to(factor))

    def diff(self, x: Any, s: sp.Symbol) -> Any:
        return self.ring.diff(x, s)

    def is_zero(self, x: Any) -> bool:
        """Exact; when the ring has atoms such as sqrt(2) (whose relations, sqrt(2)² = 2, it does
        not know), a non-zero element is confirmed on expression trees."""
        return not x or (self.atoms and is_zero(self.back(x)))

    def equal(self, a: Any, b: Any) -> bool:
        return a == b or (self.atoms and is_zero(self.back(a - b)))

    def nterms(self, x: Any) -> int:
        return len(x)

    def _on_trees(self, x: Any, collect_by: Sequence[sp.Symbol]) -> bool:
        """Whether the display form is made by :func:`.simplify.display` on the tree: in the
        polynomial basis, and for an entry with double angles to read back as powers (an entry
        of more than ENTRY_ANGLE_FORMS_MAX_TERMS terms stays in the Fourier basis)."""
        return (not self.fourier or not collect_by
                or (self.ring.multiple_angles(x) and len(x) <= ENTRY_ANGLE_FORMS_MAX_TERMS))

    def display(self, x: Any, collect_by: Sequence[sp.Symbol]) -> sp.Expr:
        """Collected by the masses straight from the terms (what :func:`.simplify.collect_linear`
        gives), or :func:`.simplify.display` (:meth:`_on_trees`)."""
        if self._on_trees(x, collect_by):
            return display(self.back(x), collect_by)
        R, parts = self.ring, []
        for mu, rest in R.split(x, collect_by).items():
            mass = R.monomial(mu)
            if mass.is_Symbol:  # one mass to the first power: its group, m*(...)
                parts.append(mass * R.back(rest))
            else:  # no mass (1), or a product or power of masses: the terms as they are
                parts += [mass * t for t in R.term_exprs(rest)]
        return sp.Add(*parts)

    def factored(self, x: Any, collect_by: Sequence[sp.Symbol], keep: set[sp.Symbol]) -> sp.Expr:
        """:func:`.simplify.factor_groups` of the display form, read from the terms: each mass
        group's common factor (number, monomial, one sine or cosine) pulled out when it involves
        the state, ``-l1*lc2*m2*(q1_dot + q2_dot)*sin(q2)``."""
        if self._on_trees(x, collect_by):
            return factor_groups(self.display(x, collect_by), keep)
        R, parts = self.ring, []
        for mu, rest in R.split(x, collect_by).items():
            mass = R.monomial(mu)
            if mass.is_Symbol:
                parts.append(mass * R.common_factor(rest, keep))
            else:
                parts += [mass * t for t in R.term_exprs(rest)]
        return sp.Add(*parts)

    def split(self, x: Any, gens: Sequence[sp.Symbol]) -> dict[sp.Expr, Any]:
        """x = Σ_μ μ · x_μ with μ the monomials (sympy) in ``gens`` and x_μ free of them."""
        if self.fourier:
            return {self.ring.monomial(mu): part for mu, part in self.ring.split(x, gens).items()}
        return self.ring.split(x, gens)

    def evaluate(self, x: Any, point: dict[sp.Expr, float]) -> tuple[float, float]:
        """(value, Σ |term|) at floats for every generator and angle."""
        return self.ring.evaluate(x, point)

    def random_point(self, seed: int) -> dict[sp.Expr, float]:
        rng = random.Random(seed)
        gens = self.ring.gens if self.fourier else self.ring.others
        return {g: rng.uniform(0.3, 1.7) for g in [*gens, *self.ring.angles]}

    def regressor(self, xs: Sequence[Any], params: Sequence[sp.Symbol]) -> tuple[sp.Matrix, sp.Matrix]:
        """Y Θ = xs with Θ the distinct monomials of the parameters (:func:`.regressor.regressor`),
        read from the terms."""
        n = len(xs)
        columns: dict[sp.Expr, list[Any]] = {}
        for k, x in enumerate(xs):
            for mu, rest in self.split(x, params).items():
                columns.setdefault(mu, [self.zero] * n)[k] = rest
        order = sorted(columns, key=sp.default_sort_key)
        if not order:
            return sp.zeros(n, 0), sp.zeros(0, 1)
        theta = sp.Matrix(order)
        Y = sp.Matrix([[self.back(columns[mu][k]) for mu in order] for k in range(n)])
        self._columns = (theta, [columns[mu] for mu in order])
        return Y, theta

    def regressor_reproduces(self, theta: sp.Matrix, xs: Sequence[Any]) -> bool:
        """Σ_c Θ_c Y_ck = x_k identically, with Y's columns as the ring elements it was printed from."""
        cols = self._columns[1]
        return all(self.sum(self.scale(col[k], mu) for mu, col in zip(theta, cols)) == x for k, x in enumerate(xs))

    def base_parameters(self, Y: sp.Matrix, theta: sp.Matrix, report: dict | None = None) -> tuple[sp.Matrix, sp.Matrix]:
        """:func:`.regressor.base_parameters` with the samples evaluated on the ring's terms and
        each merge confirmed exactly in the ring."""
        if getattr(self, "_columns", (None,))[0] != theta:
            return super().base_parameters(Y, theta, report)
        cols = self._columns[1]
        n = len(cols[0]) if cols else 1
        values = self.ring.sampler([self.random_point(5 + k) for k in range(2 * (len(cols) // max(n, 1)) + 4)])
        samples = np.array([np.concatenate([values(e) for e in col]) for col in cols])

        def combination(j: int, coeffs: dict[int, sp.Rational]) -> bool:
            return all(a == self.sum(self.scale(cols[i][k], c) for i, c in coeffs.items()) for k, a in enumerate(cols[j]))

        return base_parameters(Y, theta, samples, combination, report)


def algebra_for(exprs: Iterable[sp.Expr], state: Sequence[sp.Symbol], extra: Sequence[sp.Symbol], basis: str) -> ExprAlgebra:
    """The ring algebra of ``basis`` when every expression is in it, else expression trees."""
    exprs = list(exprs)
    if basis == "polynomial":
        ring = TrigRing.build(exprs, list(extra) + list(state))
        if ring is not None:
            try:
                for e in exprs:
                    ring.to(e)
                return RingAlgebra(ring)
            except (ValueError, CoercionFailed):
                pass
        return ExprAlgebra()
    fr = FourierRing.build(exprs, state, extra)
    return RingAlgebra(fr) if fr is not None else ExprAlgebra()
