"""Display forms made when first read: a step's equation holds the ring element it shows, and
its readable sympy form is made the first time something reads it (a printer, a check, a test),
once.

A 9-coordinate arm's derivation spent about a third of its CPU making the display forms of
C q̇, N = Ṁ − 2C, D'Alembert's balance, … — entries of thousands of terms that an outline then
sends by their size and summary only, unprinted. :class:`Shown` holds the element of a
:class:`~.algebra.RingAlgebra` over a :class:`~.trig_ring.TrigRing` and the symbols it is
collected by; :meth:`Shown.plain` says what an outline needs of it (its terms, its nodes, its
symbols and functions, whether it shows rounded numbers) read from the element's monomials,
without making it, when its display form is the ring's own sum Σ c · Π g^e (nothing collected:
a model with numeric parameters, whose display form is exactly :meth:`.TrigRing.back`).

A :class:`Shown` pickles as its made form, or (not made yet) as the element's packed terms
(:meth:`.TrigRing.pack`) and the ring's generators (:meth:`.TrigRing.__reduce__`: no caches),
so a kept derivation is pickled without making its forms; it is unpickled by its algebra
(:meth:`.algebra.RingAlgebra.unpickled_shown`). Once packed (pickled, or unpickled) a form not
made holds its packed terms instead of its element (the Panda's 849 000 terms: about 260 MB as
an element, a tenth of it packed), and unpacks them when read. Only the algebras make them
(:meth:`.algebra.ExprAlgebra.shown`): the steps never ask which ring they have.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

__all__ = ["PlainStats", "Shown", "ShownMatrix", "held", "is_zero_form", "made", "made_all"]

#: held while a form is made, or its element read (made forms let their elements go): threads
#: that share a derivation (the server's) see a form either unmade with its element or made
_MAKING = threading.RLock()
#: a fraction shows rounded past this denominator (:data:`.forms._LONG_DENOMINATOR`, which
#: imports this value)
LONG_DENOMINATOR = 10**4


@dataclass(frozen=True)
class PlainStats:
    """What an outline says of an expression it does not print, read from a ring element:
    ``terms`` (of its sum), ``nodes`` (of its tree, each occurrence counted, atoms 1),
    ``symbols``, ``functions`` (name → the symbols in their arguments), ``rounded`` (it holds
    a float or a fraction of a denominator over :data:`LONG_DENOMINATOR`)."""

    terms: int
    nodes: int
    symbols: frozenset
    functions: dict[str, frozenset]
    rounded: bool


class Shown:
    """The display form of one ring element, made on first read of :attr:`value` (``keep``
    given: its factored form, :meth:`.algebra.RingAlgebra.factored`, which for a plain sum is
    the sum itself: no term of it is a product holding a sum)."""

    __slots__ = ("_alg", "_collect_by", "_keep", "_packed", "_stats", "_value", "_x")

    def __init__(self, alg: Any, x: Any, collect_by: Any, keep: Any = None, packed: Any = None) -> None:
        self._alg, self._x, self._collect_by = alg, x, tuple(collect_by)
        self._keep = None if keep is None else frozenset(keep)
        self._value: sp.Expr | None = None
        self._stats: PlainStats | None = None
        #: the element's terms packed (:meth:`.TrigRing.pack`) once pickled, or unpickled: then
        #: held instead of the element (a tenth of its memory), unpacked when read
        self._packed = packed

    def _element(self) -> Any:
        """The ring element (under :data:`_MAKING`, not made yet): held, or unpacked now."""
        return self._x if self._x is not None else self._alg.ring.unpack(*self._packed)

    def _terms(self) -> int:
        """The element's number of terms (under :data:`_MAKING`, not made yet)."""
        return len(self._x) if self._x is not None else self._packed[0][0]

    @property
    def value(self) -> sp.Expr:
        """The display form (:meth:`.algebra.RingAlgebra.display` or ``factored``), made once
        (under :data:`_MAKING`: the element is let go once it is made)."""
        if self._value is None:
            with _MAKING:
                if self._value is None:
                    x = self._element()
                    if self._keep is None:
                        self._value = self._alg.display(x, self._collect_by)
                    else:
                        self._value = self._alg.factored(x, self._collect_by, set(self._keep))
                    self._alg = self._x = self._packed = None
        return self._value

    def is_zero(self) -> bool:
        """Whether the form is 0, without making it."""
        with _MAKING:
            return self._value == 0 if self._value is not None else self._terms() == 0

    @property
    def made(self) -> bool:
        return self._value is not None

    def plain(self) -> PlainStats | None:
        """What an outline needs of the display form, read from the element when that form is
        the ring's plain sum of two or more terms (nothing to collect by); else None."""
        if self._stats is None and self._value is None and not self._collect_by:
            with _MAKING:
                if self._stats is None and self._value is None and self._terms() > 1:
                    self._stats = _plain_stats(self._alg.ring, self._element())
        return self._stats

    def plain_element(self) -> tuple[Any, Any] | None:
        """(ring, x) when the display form, not made yet, is exactly ``ring.back(x)`` (nothing to
        collect by: the condition of :meth:`plain`), for what reads its figures without making
        it (:class:`.answer_size.AnswerSize`: the printed lengths); else None. (``x`` is not
        changed by anyone: it may be read outside the lock; unpacked now when packed.)"""
        with _MAKING:
            if self._value is None and not self._collect_by:
                return self._alg.ring, self._element()
        return None

    def __reduce__(self) -> tuple[Any, tuple]:
        with _MAKING:
            if self._value is not None:
                return (_made, (self._value,))
            ring = self._alg.ring
            if self._packed is None:  # (packed once: kept packed, the element let go)
                self._packed, self._x = ring.pack(self._x), None
            return (type(self._alg).unpickled_shown, (ring, self._packed, self._collect_by, self._keep))

    def __eq__(self, other: object) -> bool:
        return made(other) == self.value

    def __hash__(self) -> int:
        return hash(self.value)

    def __repr__(self) -> str:
        with _MAKING:
            return f"Shown({self._value!r})" if self._value is not None else f"Shown(<{self._terms()} terms, not made>)"


class ShownMatrix:
    """A matrix of :class:`Shown` entries (or sympy expressions), made into a sympy matrix on
    first read of :attr:`value`."""

    __slots__ = ("_value", "cols", "entries", "rows")

    def __init__(self, rows: list[list[Any]]) -> None:
        self.rows, self.cols = len(rows), len(rows[0]) if rows else 0
        self.entries: list[Any] = [e for row in rows for e in row]
        self._value: sp.Matrix | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.rows, self.cols

    @property
    def value(self) -> sp.Matrix:
        if self._value is None:
            self._value = sp.Matrix(self.rows, self.cols, [made(e) for e in self.entries])
        return self._value

    def __reduce__(self) -> tuple[Any, tuple]:
        if self._value is not None:
            return (_made, (self._value,))
        return (_matrix, (self.rows, self.cols, self.entries))

    def __eq__(self, other: object) -> bool:
        return made(other) == self.value

    def __hash__(self) -> int:
        return hash(self.value)


def made(value: Any) -> Any:
    """``value`` as a sympy object: a :class:`Shown` or :class:`ShownMatrix` made, anything
    else as it is."""
    return value.value if isinstance(value, (Shown, ShownMatrix)) else value


def made_all(value: Any) -> Any:
    """:func:`made` of ``value`` or, in (nested) lists, of each item."""
    return [made_all(v) for v in value] if isinstance(value, list) else made(value)


def held(value: Any) -> bool:
    """Whether ``value`` is, or (nested) lists hold, a display form (made or not)."""
    if isinstance(value, list):
        return any(held(v) for v in value)
    return isinstance(value, (Shown, ShownMatrix))


def is_zero_form(value: Any) -> bool:
    """``value == 0``, a :class:`Shown` not made to know it."""
    return value.is_zero() if isinstance(value, Shown) else value == 0


def _made(value: Any) -> Any:
    return value


def _matrix(rows: int, cols: int, entries: list[Any]) -> ShownMatrix:
    out = ShownMatrix([])
    out.rows, out.cols, out.entries = rows, cols, entries
    return out


def _plain_stats(ring: Any, x: Any) -> PlainStats:
    """The :class:`PlainStats` of ``ring.back(x)``, Σ c · Π g^e (terms ``Mul(c, g₁^e₁, …)``, a
    coefficient 1 left out, a lone factor bare, a power ``Pow(g, e)``), from x's monomials: the
    nodes of each generator's meaning counted once (:meth:`.TrigRing.generator_scans`)."""
    gens = ring.generator_scans()
    monomials = np.array(list(x.keys()), dtype=np.int64)
    present = monomials > 0
    factor_nodes = present @ np.array([g.nodes for g in gens], dtype=np.int64) + 2 * (monomials > 1).sum(axis=1)
    factors = present.sum(axis=1)
    if ring.floating:
        coeff = np.ones(len(monomials), dtype=np.int64)  # (a float coefficient, 1.0 too, is printed)
        rounded = True
    else:
        values = list(x.values())
        coeff = np.array([c != 1 for c in values], dtype=np.int64)
        rounded = any(c.denominator > LONG_DENOMINATOR for c in values)
    term_nodes = np.where(factors == 0, 1, np.where((coeff == 0) & (factors == 1), factor_nodes, 1 + coeff + factor_nodes))
    on: list[bool] = np.asarray(present.any(axis=0)).tolist()  # type: ignore[assignment]
    used = [g for g, g_on in zip(gens, on) if g_on]
    symbols: set = set()
    functions: dict[str, set] = {}
    for g in used:
        symbols |= g.symbols
        for name, args in g.functions.items():
            functions.setdefault(name, set()).update(args)
        rounded = rounded or g.rounded
    return PlainStats(len(monomials), 1 + int(term_nodes.sum()), frozenset(symbols),
                      {k: frozenset(v) for k, v in functions.items()}, rounded)
