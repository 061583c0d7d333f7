"""The algebra the derivation computes in: expanded trigonometric polynomials, three ways.

The steps of :mod:`.steps` multiply Jacobians, differentiate M(q), sum Christoffel symbols and
compare two constructions of the same equations. They do it through one small interface, so that
the same step code runs on

* :class:`RingAlgebra` over a :class:`~.fourier_ring.FourierRing` (the Fourier basis,
  cos(k·q) and sin(k·q) times monomials: planar chains and small arms) or a
  :class:`~.trig_ring.TrigRing` (the polynomial basis in sin q_i, cos q_i: spatial arms), where an
  element is canonical, so a product is exact and an identity check is ``a == b``; both rings
  implement :class:`.rings.Ring` and RingAlgebra delegates to it without asking which it holds;
* :class:`ExprAlgebra`, sympy expression trees (``trig_expand`` after each product): every model
  whose expressions are not polynomials of that kind (a sine of q/2, a division by a coordinate,
  a float), where zero tests fall back to :func:`.simplify.is_zero`.

:func:`algebra_for` picks by the structure of the model's expressions. Display forms (collected by
the masses, double angles read back as powers) are made by :meth:`display` from either.

The steps never ask which algebra they have. Where the algebras differ in what a check costs,
they say so as capabilities: ``exact_products`` (long products are cheap, so D'Alembert's
balance is checked identically), ``evaluates`` (identities are sampled from the elements'
terms at float points), :meth:`ExprAlgebra.agrees` (a tree built another way equals an element:
exactly in a ring, at random states on trees) and :meth:`ExprAlgebra.regressor_reproduces`.

The rerun on trees when a ring meets an expression it cannot hold midway
(:class:`~.fourier_ring.NotInRing`, :func:`.derivation.derive_equations`) stays: converting the
elements already computed into trees is no cheaper than starting again.
"""

from __future__ import annotations

import contextlib
import math
import random
from collections.abc import Callable, Hashable, Iterable, Sequence
from typing import Any

import numpy as np
import sympy as sp
from sympy.polys.polyerrors import CoercionFailed

from lagrangelab.core.symbolic.fourier_ring import FourierRing
from lagrangelab.core.symbolic.regressor import base_parameters
from lagrangelab.core.symbolic.regressor import regressor as expr_regressor
from lagrangelab.core.symbolic.rings import Ring
from lagrangelab.core.symbolic.shown import Shown
from lagrangelab.core.symbolic.simplify import (
    display,
    factor_groups,
    is_zero,
    numerically_zero,
    scale,
    trig_expand,
)
from lagrangelab.core.symbolic.trig_ring import TrigRing

__all__ = ["ExprAlgebra", "RingAlgebra", "algebra_for", "algebra_apart", "tree_algebra"]

#: a tree equals a floating-point element at random states when they differ by less than this
#: times the sum of the element's |terms| there
AGREES_TOLERANCE = 1e-9

class ExprAlgebra:
    """Expanded sympy sums (``trig_expand`` keeps them canonical in the Fourier basis)."""

    name = "expression trees"
    zero = sp.Integer(0)
    #: products of many elements are costly (expanded trees): no identity beyond M's is checked exactly
    exact_products = False
    #: whether the derivation's identities beyond M's are checked by evaluating elements at float
    #: points (:meth:`evaluate`, a pass over the terms of a ring element); on trees they are checked
    #: from the sympy matrices at 30 digits instead (complex-safe, no per-term float conversion)
    evaluates = False
    #: whether the elements' coefficients are floating point (:attr:`.rings.Ring.floating`)
    floating = False

    def __init__(self, symbols: Iterable[sp.Symbol] = ()) -> None:
        #: every symbol the elements may contain (what :meth:`random_point` sets)
        self.symbols = sorted(set(symbols), key=str)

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

    def agrees(self, raw: Callable[[], sp.Expr], x: sp.Expr, shown: sp.Expr,
               raw_at: Callable[[dict[sp.Expr, float]], complex] | None = None, exact: bool | None = None) -> bool:
        """``raw()`` (a tree built another way) equals x, whose display form is ``shown``: at
        random states, since expanding ``raw`` is what the algebra avoids. (``raw_at``: raw's
        value at a point without building it, which floating point uses; ``exact``: ignored.)"""
        return numerically_zero(raw() - shown, trials=3)

    def nterms(self, x: sp.Expr) -> int:
        return len(sp.Add.make_args(x)) if x != 0 else 0

    def evaluate(self, x: sp.Expr, point: dict[sp.Expr, float]) -> tuple[float, float]:
        """(value, Σ |term|) with the symbols set to the floats of ``point``."""
        values = [float(t.xreplace(point)) for t in sp.Add.make_args(sp.sympify(x))]
        return math.fsum(values), math.fsum(abs(v) for v in values)

    def random_point(self, seed: int) -> dict[sp.Expr, float]:
        """Floats in [0.3, 1.7] for every symbol."""
        rng = random.Random(seed)
        return {s: rng.uniform(0.3, 1.7) for s in self.symbols}

    def display(self, x: sp.Expr, collect_by: Sequence[sp.Symbol]) -> sp.Expr:
        return display(x, collect_by)

    def factored(self, x: sp.Expr, collect_by: Sequence[sp.Symbol], keep: set[sp.Symbol]) -> sp.Expr:
        """The display form with each mass group's common state factor pulled out."""
        return factor_groups(self.display(x, collect_by), keep)

    def shown(self, x: Any, collect_by: Sequence[sp.Symbol], keep: set[sp.Symbol] | None = None) -> Any:
        """The display form of ``x`` (``keep``: :meth:`factored`) for the printed answer: here
        made now; in a ring whose elements pickle, made when first read (:class:`.shown.Shown`)."""
        return self.display(x, collect_by) if keep is None else self.factored(x, collect_by, keep)

    def regressor(self, xs: Sequence[sp.Expr], params: Sequence[sp.Symbol]) -> tuple[sp.Matrix, sp.Matrix]:
        return expr_regressor([self.back(x) for x in xs], params)

    def regressor_reproduces(self, Y: sp.Matrix, theta: sp.Matrix, xs: Sequence[sp.Expr]) -> bool:
        """Y Θ = xs, expanded."""
        return all(sp.expand((Y * theta)[k] - x) == 0 for k, x in enumerate(xs))

    def base_parameters(self, Y: sp.Matrix, theta: sp.Matrix, report: dict | None = None) -> tuple[sp.Matrix, sp.Matrix]:
        return base_parameters(Y, theta, report=report)


class RingAlgebra(ExprAlgebra):
    """Canonical ring elements of a :class:`.rings.Ring` (:class:`FourierRing` or
    :class:`TrigRing`), every operation delegated to the ring; sympy only for display."""

    evaluates = True

    def __init__(self, ring: Ring) -> None:
        self.ring = ring
        self.name = ring.name
        self.exact_products = ring.exact_products
        self.floating = ring.floating
        #: generators that are not symbols (sqrt(2), cos(alpha)): identities among them are not the ring's
        self.atoms = any(not g.is_Symbol for g in ring.coefficient_generators)
        self.zero = ring.zero
        #: the display form of each element shown, by its terms and the collecting symbols
        self._shown: dict[tuple[Hashable, tuple], sp.Expr] = {}
        #: the factored form of each element shown, by its terms, the collecting symbols and those kept
        self._factored: dict[tuple[Hashable, tuple, frozenset], sp.Expr] = {}

    def to(self, e: Any) -> Any:
        return self.ring.to(e)

    def back(self, x: Any) -> sp.Expr:
        return self.ring.back(x)

    def gen(self, s: sp.Symbol) -> Any:
        return self.ring.gen(s)

    def sum(self, xs: Iterable[Any]) -> Any:
        return self.ring.sum(xs)

    def mul(self, a: Any, b: Any) -> Any:
        return self.ring.mul(a, b)

    def scale(self, x: Any, factor: sp.Expr) -> Any:
        factor = sp.sympify(factor)
        if factor.is_Rational:
            return self.ring.scale(x, factor)
        return self.mul(x, self.to(factor))

    def diff(self, x: Any, s: sp.Symbol) -> Any:
        return self.ring.diff(x, s)

    def is_zero(self, x: Any) -> bool:
        """Exact; when the ring has atoms such as sqrt(2) (whose relations, sqrt(2)² = 2, it does
        not know), a non-zero element is confirmed on expression trees."""
        return self.ring.negligible(x) or (self.atoms and is_zero(self.back(x)))

    def equal(self, a: Any, b: Any) -> bool:
        return a == b or self.is_zero(a - b)

    def agrees(self, raw: Callable[[], sp.Expr], x: Any, shown: sp.Expr,
               raw_at: Callable[[dict[sp.Expr, float]], complex] | None = None, exact: bool | None = None) -> bool:
        """``raw()`` converted into the ring equals x; in floating point (where expanding
        ``raw`` in the ring costs more than the rest of the step, and building its tree about
        as much) or when ``exact`` is False, raw's value at three random states (``raw_at(point)``,
        else the tree's) equals x's there to 1e-9 of the size of x's terms (:data:`AGREES_TOLERANCE`)."""
        if (not self.floating) if exact is None else exact:
            return self.equal(self.to(raw()), x)
        tree = None
        for seed in range(3):
            point = self.random_point(100 + seed)
            value, size = self.evaluate(x, point)
            try:
                got = None
                if raw_at is not None:
                    with contextlib.suppress(ArithmeticError, ValueError):  # (a double overflowed: sympy's do not)
                        got = raw_at(point)
                if got is None:
                    tree = raw() if tree is None else tree
                    got = complex(tree.xreplace({s: sp.Float(v) for s, v in point.items()}))
            except (TypeError, KeyError):  # a symbol the ring does not hold: decide it in the ring
                return self.equal(self.to(raw()), x)
            if abs(got - value) > AGREES_TOLERANCE * max(size, 1e-300):
                return False
        return True

    def nterms(self, x: Any) -> int:
        return len(x)

    def display(self, x: Any, collect_by: Sequence[sp.Symbol]) -> sp.Expr:
        """Collected by the masses: read from the terms where the ring can
        (:meth:`.rings.Ring.display_terms`), else :func:`.simplify.display` of the tree. Made
        once per element: an element equal term for term to one shown before (the canonical
        form's entries are the Euler-Lagrange equations' once checked equal, D'Alembert's
        balance is their inertial part) gets the same form again, not a new expansion."""
        key = (self.ring.content_key(x), tuple(collect_by))
        shown = self._shown.get(key)
        if shown is None:
            shown = self.ring.display_terms(x, collect_by)
            shown = self._shown[key] = display(self.back(x), collect_by) if shown is None else shown
        return shown

    def factored(self, x: Any, collect_by: Sequence[sp.Symbol], keep: set[sp.Symbol]) -> sp.Expr:
        """The display form with each mass group's common state factor pulled out, read from the
        terms where the ring can (:meth:`.rings.Ring.factored_terms`). Made once per element,
        as :meth:`display` is: the same form shown again is the same tree."""
        key = (self.ring.content_key(x), tuple(collect_by), frozenset(keep))
        out = self._factored.get(key)
        if out is None:
            out = self.ring.factored_terms(x, collect_by, keep)
            out = self._factored[key] = factor_groups(self.display(x, collect_by), keep) if out is None else out
        return out

    def shown(self, x: Any, collect_by: Sequence[sp.Symbol], keep: set[sp.Symbol] | None = None) -> Any:
        """The display form of ``x`` made when first read (:class:`.shown.Shown`) where the
        ring's elements pickle (:attr:`.trig_ring.TrigRing.packs`), else now."""
        if self.ring.packs:
            return Shown(self, x, collect_by, keep)
        return super().shown(x, collect_by, keep)

    @classmethod
    def unpickled_shown(cls, ring: Ring, packed: Any, collect_by: Sequence[sp.Symbol], keep: Any) -> Shown:
        """A :class:`.shown.Shown` not made yet, unpickled (one algebra per unpickled ring, held
        by the ring)."""
        alg = ring.__dict__.get("_algebra")
        if alg is None:
            alg = ring.__dict__["_algebra"] = cls(ring)
        return Shown(alg, None, collect_by, keep, packed)  # (unpacked when read)

    def split(self, x: Any, gens: Sequence[sp.Symbol]) -> dict[sp.Expr, Any]:
        """x = Σ_μ μ · x_μ with μ the monomials (sympy) in ``gens`` and x_μ free of them."""
        return self.ring.parts(x, gens)

    def evaluate(self, x: Any, point: dict[sp.Expr, float]) -> tuple[float, float]:
        """(value, Σ |term|) at floats for every generator and angle (:meth:`.rings.Ring.evaluate`)."""
        return self.ring.evaluate(x, point)

    def random_point(self, seed: int) -> dict[sp.Expr, float]:
        """Floats in [0.3, 1.7] for every generator and angle."""
        rng = random.Random(seed)
        return {g: rng.uniform(0.3, 1.7) for g in [*self.ring.coefficient_generators, *self.ring.angles]}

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

    def regressor_reproduces(self, Y: sp.Matrix, theta: sp.Matrix, xs: Sequence[Any]) -> bool:
        """Σ_c Θ_c Y_ck = x_k identically, with Y's columns as the ring elements it was printed from."""
        cols = self._columns[1]
        return all(self.equal(self.sum(self.scale(col[k], mu) for mu, col in zip(theta, cols)), x) for k, x in enumerate(xs))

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
            return all(self.equal(a, self.sum(self.scale(cols[i][k], c) for i, c in coeffs.items())) for k, a in enumerate(cols[j]))

        return base_parameters(Y, theta, samples, combination, report)


def tree_algebra(exprs: Iterable[sp.Expr], state: Sequence[sp.Symbol], extra: Sequence[sp.Symbol]) -> ExprAlgebra:
    """Expression trees over the symbols of ``exprs``, ``state`` and ``extra``."""
    symbols = set(state) | set(extra)
    for e in exprs:
        symbols |= sp.sympify(e).free_symbols
    return ExprAlgebra(symbols)


def algebra_for(exprs: Iterable[sp.Expr], state: Sequence[sp.Symbol], extra: Sequence[sp.Symbol], basis: str,
                floating: bool = False) -> ExprAlgebra:
    """The ring algebra of ``basis`` when every expression is in it, else expression trees;
    ``floating`` (the polynomial basis only): its coefficients in double precision."""
    exprs = list(exprs)
    if basis == "polynomial":
        ring = TrigRing.build(exprs, list(extra) + list(state), floating)
        if ring is not None:
            try:
                for e in exprs:
                    ring.to(e)
                return RingAlgebra(ring)
            except (ValueError, CoercionFailed):
                pass
        return tree_algebra(exprs, state, extra)
    fr = FourierRing.build(exprs, state, extra)
    return RingAlgebra(fr) if fr is not None else tree_algebra(exprs, state, extra)


def algebra_apart(exprs: Sequence[sp.Expr], constraints: Sequence[sp.Expr], state: Sequence[sp.Symbol],
                  extra: Sequence[sp.Symbol], basis: str, floating: bool = False) -> tuple[ExprAlgebra, bool]:
    """:func:`algebra_for` of the model's expressions and its constraints' (h(q) or the rows of
    A), and whether the constraints are kept apart: True when they alone leave the ring (a square
    root) and the rest is in it; then the rest computes in the ring and the constraint force
    Aᵀλ stays an expression tree (it only multiplies the multipliers)."""
    alg = algebra_for([*exprs, *constraints], state, extra, basis, floating)
    if not constraints or isinstance(alg, RingAlgebra):
        return alg, False
    apart = algebra_for(exprs, state, extra, basis, floating)
    return (apart, True) if isinstance(apart, RingAlgebra) else (alg, False)
