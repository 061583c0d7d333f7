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
from mpmath.libmp import finf, fnan, fninf
from sympy.core.exprtools import decompose_power
from sympy.core.numbers import Number, NumberSymbol
from sympy.core.sorting import default_sort_key

__all__ = ["TermOrder"]


_EXPR_SORT_KEY = sp.Expr.sort_key
_UNKNOWN = object()
_NOT_FINITE = (finf, fninf, fnan)


def _not_number(x: Any) -> bool:
    return not isinstance(x, (Number, NumberSymbol))


class TermOrder:
    """Memoised pieces of sympy's ordering of a sum's terms (one per printer)."""

    def __init__(self) -> None:
        self._complex: dict[sp.Basic, complex] = {}
        self._keys: dict[sp.Basic, Any] = {}
        self._negated: dict[sp.Basic, sp.Basic | None] = {}
        self._ordered: dict[sp.Basic, Any] = {}
        self._terms: dict[sp.Basic, Any] = {}
        self._numbers: dict[sp.Basic, bool] = {}

    def negated(self, term: sp.Basic) -> sp.Basic | None:
        """``-term`` when ``term.could_extract_minus_sign()``, else None."""
        if term in self._negated:
            return self._negated[term]
        out = -term if term.could_extract_minus_sign() else None
        self._negated[term] = out
        return out

    def _is_number(self, e: sp.Basic) -> bool:
        """``e.is_number`` (a walk of the whole tree, not cached by sympy), memoised; a symbol
        or a number is answered at once."""
        if e.is_Symbol:
            return False
        if e.is_Number:
            return True
        hit = self._numbers.get(e)
        if hit is None:
            hit = self._numbers[e] = bool(e.is_number)
        return hit

    def _as_complex(self, number: sp.Basic) -> complex:
        """``complex(number)``, memoised; a finite float's is ``float(number)`` (both round its
        mantissa to the nearest double: ``complex`` goes through ``evalf`` and builds a new
        float with its assumptions, which a floating-point derivation's thousands of distinct
        coefficients made a tenth of the printing)."""
        if number.is_Float and number._mpf_ not in _NOT_FINITE:
            return complex(float(number))
        hit = self._complex.get(number)
        if hit is None:
            hit = self._complex[number] = complex(number)
        return hit

    def sort_key(self, gen: sp.Basic) -> Any:
        """``default_sort_key(gen)``, memoised."""
        hit = self._keys.get(gen)
        if hit is None:
            hit = self._keys[gen] = self._make_key(gen)
        return hit

    def _make_key(self, e: sp.Basic) -> Any:
        """``default_sort_key(e)``: sympy 1.14's ``Expr.sort_key`` (the class key, the sorted
        arguments' keys, the exponent's key, the coefficient) with the keys of the arguments
        and the order of a sum's terms taken from these memos (sympy's own cache holds a
        thousand entries, fewer than a derivation's distinct subexpressions)."""
        if not isinstance(e, sp.Expr) or type(e).sort_key is not _EXPR_SORT_KEY:
            return default_sort_key(e)
        coeff, expr = e.as_coeff_Mul()
        exp: sp.Basic = sp.S.One
        if expr.is_Pow:
            base, exp = expr.as_base_exp()
            if base is sp.S.Exp1:
                return default_sort_key(e)
            expr = base
        if expr.is_Dummy:
            args: tuple = (expr.sort_key(),)
        elif expr.is_Atom:
            args = (str(expr),)
        else:
            if expr.is_Add:
                terms = self.ordered(expr)
                parts = expr.as_ordered_terms() if terms is None else terms
            elif expr.is_Mul:
                parts, nc = expr.args_cnc()
                parts.sort(key=self.sort_key)
                parts += nc
            else:
                parts = list(expr.args)
            args = tuple([self.sort_key(a) for a in parts])
        return expr.class_key(), (len(args), args), self.sort_key(exp), coeff

    def ordered(self, expr: sp.Add) -> list[sp.Basic] | None:
        """``expr.as_ordered_terms()``; None for a sum this does not handle (an ``Order`` term or
        a noncommutative factor: the caller asks sympy)."""
        hit = self._ordered.get(expr, _UNKNOWN)
        if hit is _UNKNOWN:
            hit = self._ordered[expr] = self._order(expr)
        return None if hit is None else list(hit)

    def _order(self, expr: sp.Add) -> tuple[sp.Basic, ...] | list[sp.Basic] | None:
        add_args = sorted(sp.Add.make_args(expr), key=_not_number)
        if len(add_args) == 2 and isinstance(add_args[0], (Number, NumberSymbol)) and isinstance(add_args[1], sp.Mul):
            mul_args = sorted(sp.Mul.make_args(add_args[1]), key=_not_number)
            if (len(mul_args) == 2 and isinstance(mul_args[0], Number) and add_args[0].is_positive
                    and mul_args[0].is_negative):
                return add_args
        gens: set[sp.Basic] = set()
        terms = []
        for term in sp.Add.make_args(expr):
            info = self._term(term)
            if info is None:
                return None
            for base in info[1]:  # (one by one, as sympy adds them: keys that compare neither way, as
                gens.add(base)    # S.One against Float(1.0) deep in two keys, keep the set's order)
            terms.append((term, info))
        order = sorted(gens, key=self.sort_key)
        # sympy's key: the negated lex monomial, the (empty) noncommutative part, the coefficient
        if all(type(e) is int and e > 0 for _, (_, powers) in terms for e in powers.values()):
            keyed = self._sparse_keyed(order, terms)
        else:
            keyed = [((tuple([-powers.get(g, 0) for g in order]), (), ckey), term) for term, (ckey, powers) in terms]
        keyed.sort(key=lambda kt: kt[0])
        return tuple([t for _, t in keyed])

    @staticmethod
    def _sparse_keyed(order: list[sp.Basic], terms: list) -> list:
        """The terms keyed as sympy keys them, each negated lex monomial ``(-e_0, ..., -e_k)``
        (a tuple over all the sum's generators) written by its nonzero entries ``(i, -e_i)`` in
        order and ``(k + 1, 0)`` at the end, as long as a term's factors: with every exponent
        positive the two compare alike (at the first index where two monomials differ, the one
        holding the generator the other lacks is the smaller, and so is its entry's index)."""
        index = {g: i for i, g in enumerate(order)}
        end = (len(order), 0)
        keyed = []
        for term, (ckey, powers) in terms:
            monom = sorted([(index[b], -e) for b, e in powers.items()])
            monom.append(end)
            keyed.append(((tuple(monom), (), ckey), term))
        return keyed

    def _term(self, term: sp.Basic) -> tuple[Any, dict[sp.Basic, Any]] | None:
        """A term's coefficient key and its powers (generator → exponent), as ``Expr.as_terms``
        finds them; None for a term this does not handle. Memoised: sums share terms."""
        hit = self._terms.get(term, _UNKNOWN)
        if hit is _UNKNOWN:
            hit = self._terms[term] = self._analyse(term)
        return hit

    def _analyse(self, term: sp.Basic) -> tuple[Any, dict[sp.Basic, Any]] | None:
        if term.is_Order:
            return None
        coeff, rest = term.as_coeff_Mul()
        c = self._as_complex(coeff)
        powers: dict[sp.Basic, Any] = {}
        if rest is not sp.S.One:
            for factor in sp.Mul.make_args(rest):
                if self._is_number(factor):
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
        return ((bool(c.imag), c.imag), (c.real, c.imag)), powers
