"""The interface both rings of canonical trigonometric polynomials implement.

A derivation computes in one of two rings: :class:`~.fourier_ring.FourierRing` (the Fourier
basis, cos(k·q) and sin(k·q) times monomials) or :class:`~.trig_ring.TrigRing` (polynomials in
sin q_i and cos q_i). :class:`~.algebra.RingAlgebra` holds either through :class:`Ring` and never
asks which: what differs between them (how a product is reduced, whether long products are cheap,
whether the display form can be read from the terms) is each ring's own method or attribute.

An element is canonical in its ring, so ``a == b`` decides an identity (up to relations among
non-symbol generators such as sqrt(2), which the algebra confirms on expression trees).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np
import sympy as sp

__all__ = ["Ring"]


@runtime_checkable
class Ring(Protocol):
    """Sum, product, derivative, evaluation at points, equality (``==`` of canonical elements),
    conversion from and to sympy, and reading an element's parts."""

    #: how the derivation names its algebra ("fourier ring", "polynomial ring")
    name: str
    #: whether products of many elements (D'Alembert's Σ J_iᵀ m_i a_i) are cheap enough to
    #: check an identity exactly rather than at random states
    exact_products: bool
    #: the coordinates inside sines and cosines
    angles: list[sp.Symbol]
    #: whether coefficients are floating point (a model whose constants are approximations):
    #: rounding residue dropped and identities decided to a tolerance (:meth:`negligible`)
    floating: bool
    #: whether its elements pickle as packed terms (:meth:`.trig_ring.TrigRing.pack`): display
    #: forms of them can wait to be made (:meth:`.algebra.RingAlgebra.shown`)
    packs: bool

    @property
    def zero(self) -> Any: ...

    @property
    def coefficient_generators(self) -> Sequence[sp.Expr]:
        """The generators other than the angles' sines and cosines (parameters, rates, atoms)."""
        ...

    def to(self, expr: Any) -> Any:
        """The canonical element equal to ``expr`` (an error when there is none)."""
        ...

    def back(self, x: Any) -> sp.Expr:
        """The expanded sympy expression of ``x``."""
        ...

    def gen(self, symbol: sp.Symbol) -> Any: ...

    def sum(self, xs: Iterable[Any]) -> Any: ...

    def mul(self, a: Any, b: Any) -> Any: ...

    def scale(self, x: Any, r: sp.Rational) -> Any:
        """r · x for a rational number r."""
        ...

    def diff(self, x: Any, symbol: sp.Symbol) -> Any: ...

    def negligible(self, x: Any) -> bool:
        """x = 0: no term when exact; to the ring's tolerance in floating point."""
        ...

    def evaluate(self, x: Any, point: dict[sp.Expr, float]) -> tuple[float, float]:
        """(value, Σ |term|) with each generator and angle set to a float of ``point``."""
        ...

    def sampler(self, points: list[dict[sp.Expr, float]]) -> Callable[[Any], np.ndarray]:
        """A function giving an element's values at all ``points`` at once."""
        ...

    def parts(self, x: Any, gens: Sequence[sp.Expr]) -> dict[sp.Expr, Any]:
        """x = Σ_μ μ · x_μ with μ the monomials (sympy) in ``gens`` and x_μ free of them."""
        ...

    def content_key(self, x: Any) -> Hashable:
        """A hashable value equal for two elements exactly when their terms are (what a display
        form made once is looked up by)."""
        ...

    def display_terms(self, x: Any, collect_by: Sequence[sp.Symbol]) -> sp.Expr | None:
        """The display form collected by ``collect_by`` read straight from the terms, or None
        when it is made on the expression tree (:func:`.simplify.display`)."""
        ...

    def factored_terms(self, x: Any, collect_by: Sequence[sp.Symbol], keep: set[sp.Symbol]) -> sp.Expr | None:
        """:meth:`display_terms` with each mass group's common factor pulled out, or None."""
        ...
