"""The order in which sympy's LaTeX printer writes a sum's terms, with its repeated work memoised.

``LatexPrinter._print_Add`` orders a sum by ``Expr.as_ordered_terms()`` (sympy's default order:
each term's monomial in the sum's generators, lexicographic and descending, then its
coefficient), and for each later term asks ``could_extract_minus_sign()`` and builds ``-term``.
A derivation prints thousands of sums that share terms and coefficients, and sympy computes
those from scratch every time: ``complex(coefficient)`` goes through ``evalf``, each generator's
``default_sort_key`` is rebuilt, ``-term`` is a new product with its assumptions. Here the same
computations are made once per printer and reused: the printed text is the same, character for
character (sympy 1.14's ``Expr.as_ordered_terms`` and ``as_terms`` with the same keys, and the
same two-term special case).
"""

from __future__ import annotations

from typing import Any

import sympy as sp
from sympy.core.exprtools import decompose_power
from sympy.core.numbers import Number, NumberSymbol
from sympy.core.sorting import default_sort_key

__all__ = ["TermOrder"]


def _not_number(x: Any) -> bool:
    return not isinstance(x, (Number, NumberSymbol))


class TermOrder:
    """Memoised pieces of sympy's ordering of a sum's terms (one per printer)."""

    def __init__(self) -> None:
        self._complex: dict[sp.Basic, complex] = {}
        self._keys: dict[sp.Basic, Any] = {}
        self._negated: dict[sp.Basic, sp.Basic | None] = {}

    def negated(self, term: sp.Basic) -> sp.Basic | None:
        """``-term`` when ``term.could_extract_minus_sign()``, else None."""
        if term in self._negated:
            return self._negated[term]
        out = -term if term.could_extract_minus_sign() else None
        self._negated[term] = out
        return out

    def _as_complex(self, number: sp.Basic) -> complex:
        hit = self._complex.get(number)
        if hit is None:
            hit = self._complex[number] = complex(number)
        return hit

    def _sort_key(self, gen: sp.Basic) -> Any:
        hit = self._keys.get(gen)
        if hit is None:
            hit = self._keys[gen] = default_sort_key(gen)
        return hit

    def ordered(self, expr: sp.Add) -> list[sp.Basic] | None:
        """``expr.as_ordered_terms()``; None for a sum this does not handle (an ``Order`` term or
        a noncommutative factor: the caller asks sympy)."""
        add_args = sorted(sp.Add.make_args(expr), key=_not_number)
        if len(add_args) == 2 and isinstance(add_args[0], (Number, NumberSymbol)) and isinstance(add_args[1], sp.Mul):
            mul_args = sorted(sp.Mul.make_args(add_args[1]), key=_not_number)
            if (len(mul_args) == 2 and isinstance(mul_args[0], Number) and add_args[0].is_positive
                    and mul_args[0].is_negative):
                return add_args
        gens: set[sp.Basic] = set()
        terms: list[tuple[sp.Basic, complex, dict[sp.Basic, Any]]] = []
        for term in sp.Add.make_args(expr):
            if term.is_Order:
                return None
            coeff, rest = term.as_coeff_Mul()
            c = self._as_complex(coeff)
            powers: dict[sp.Basic, Any] = {}
            if rest is not sp.S.One:
                for factor in sp.Mul.make_args(rest):
                    if factor.is_number:
                        try:
                            c *= self._as_complex(factor)
                        except (TypeError, ValueError):
                            pass
                        else:
                            continue
                    if not factor.is_commutative:
                        return None
                    base, exp = decompose_power(factor)
                    powers[base] = exp
                    gens.add(base)
            terms.append((term, c, powers))
        index = {g: i for i, g in enumerate(sorted(gens, key=self._sort_key))}
        keyed = []
        for term, c, powers in terms:
            monom = [0] * len(index)
            for base, exp in powers.items():
                monom[index[base]] = exp
            # sympy's key: the negated lex monomial, the (empty) noncommutative part, the coefficient
            keyed.append(((tuple(-m for m in monom), (), ((bool(c.imag), c.imag), (c.real, c.imag))), term))
        keyed.sort(key=lambda kt: kt[0])
        return [t for _, t in keyed]
