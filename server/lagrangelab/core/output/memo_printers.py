"""The printers behind :class:`.forms.Printers`: sympy's LaTeX and str printers that remember
what they printed, order a sum's terms by :class:`.term_order.TermOrder` and write plain products
and sums directly (:mod:`.direct_print`), the same text as sympy's."""

from __future__ import annotations

from typing import Any

import sympy as sp
from sympy.matrices.repmatrix import RepMatrix
from sympy.printing.latex import LatexPrinter
from sympy.printing.str import StrPrinter

from lagrangelab.core.output.direct_print import (
    Shapes,
    direct_latex_mul,
    direct_str_add,
    direct_str_mul,
    negative,
)
from lagrangelab.core.output.term_order import TermOrder

__all__ = ["MemoLatex", "MemoStr", "ROUNDED_DIGITS", "flat"]

#: significant digits of the decimals shown (in LaTeX) for exact fractions with long denominators
ROUNDED_DIGITS = 6


#: the atoms whose text is remembered too (by value: equal ones print alike), by exact type: a
#: derivation prints its symbols tens of thousands of times, and sympy's dispatch (the class's
#: ``__mro__`` searched for a ``_print_`` method) costs more than the printing
_REMEMBERED_ATOMS = frozenset({sp.Symbol, sp.Integer, type(sp.S.Zero), type(sp.S.One), type(sp.S.NegativeOne)})


class _Memo:
    """A printer that remembers what it printed: a derivation shows the same subexpressions
    (entries of M inside C, the canonical form, the regressor; the Lagrangian inside its
    partials) again and again, and printing a large sum is slow (sympy orders its terms)."""

    def _print(self, expr: Any, **kwargs: Any) -> str:
        cls = type(expr)
        if cls in _REMEMBERED_ATOMS and not kwargs:
            atoms = self.__dict__.setdefault("_atoms", {})
            text = atoms.get(expr)
            if text is None:
                text = atoms[expr] = super()._print(expr)  # type: ignore[misc]
            return text  # type: ignore[no-any-return]
        if cls is int and not kwargs:  # (a number of the printers' own: str(), in both)
            return str(expr)
        if kwargs or not isinstance(expr, sp.Basic) or expr.is_Atom:
            return super()._print(expr, **kwargs)  # type: ignore[misc]
        memo = self.__dict__.setdefault("_memo", {})
        hit = memo.get(expr)
        if hit is None:
            hit = memo[expr] = super()._print(expr)  # type: ignore[misc]
        return hit

    def _shapes(self) -> Shapes:
        """Which subexpressions have the plain shapes the direct printers write (one per printer
        unless :meth:`share_shapes` gave it another's)."""
        shapes = self.__dict__.get("_shape_memo")
        if shapes is None:
            shapes = self.__dict__["_shape_memo"] = Shapes()
        return shapes

    def share_shapes(self, other: Any) -> None:
        """Take ``other``'s :class:`.direct_print.Shapes` (whether a subtree is plain does not
        depend on the printer: the LaTeX and the sympy text of a derivation ask of the same
        trees, and each is then looked at once)."""
        self.__dict__["_shape_memo"] = other._shapes()


class MemoLatex(_Memo, LatexPrinter):
    """LaTeX, memoised, with sympy's term order computed by :class:`.term_order.TermOrder`
    (the same order, its repeated work done once)."""

    def _terms(self) -> TermOrder:
        order = self.__dict__.get("_term_order")
        if order is None:
            order = self.__dict__["_term_order"] = TermOrder()
        return order

    def _as_ordered_terms(self, expr: Any, order: Any = None) -> list:
        if (order or self.order) is None and expr.is_Add:
            terms = self._terms().ordered(expr)
            if terms is not None:
                return terms
        return super()._as_ordered_terms(expr, order=order)

    def _print_matrix_contents(self, expr: Any) -> str:
        """sympy's ``LatexPrinter._print_matrix_contents`` with the rows cut from ``flat()``
        (sympy extracts each row, ``expr[line, :]``, a new matrix)."""
        if not isinstance(expr, RepMatrix) or self._settings["mat_str"] is not None or self._settings["mode"] == "inline":
            return super()._print_matrix_contents(expr)
        items, cols = flat(expr), expr.cols
        lines = [" & ".join([self._print(i) for i in items[r * cols:(r + 1) * cols]]) for r in range(expr.rows)]
        if cols <= 10:
            return r"\begin{matrix}" + r"\\".join(lines) + r"\end{matrix}"
        return r"\begin{array}{" + "c" * cols + "}" + r"\\".join(lines) + r"\end{array}"

    def _print_Float(self, expr: Any) -> str:
        """A float to :data:`ROUNDED_DIGITS` significant digits: the decimals of long fractions
        are made so (:meth:`.forms.Printers.shown`), a floating-point derivation's coefficients are
        printed so (its sympy text keeps all their digits)."""
        floats = self.__dict__.setdefault("_floats", {})
        key = (expr._mpf_, expr._prec)
        hit = floats.get(key)
        if hit is None:
            hit = floats[key] = super()._print_Float(sp.Float(expr, ROUNDED_DIGITS))
        return hit

    def _print_Mul(self, expr: Any) -> str:
        """sympy's ``LatexPrinter._print_Mul``; a product of plain factors written directly
        (:func:`.direct_print.direct_latex_mul`, the same text)."""
        tex = direct_latex_mul(self, self._shapes(), self._terms().sort_key, expr) if self.order is None else None
        return super()._print_Mul(expr) if tex is None else tex

    def _print_Add(self, expr: Any, order: Any = None) -> str:
        """sympy's ``LatexPrinter._print_Add`` with the minus signs' work memoised: a later
        term that is a plain product with a negative coefficient is written `` - `` and its
        text without the leading ``- `` (what sympy writes for ``-term``), any other plain
        product `` + `` and its text (``could_extract_minus_sign`` is False for it: its first
        factor is a positive number or no number); no brackets for a plain term
        (``_needs_add_brackets``: no ``Mod``, relational or sum in it)."""
        shapes = self._shapes()
        parts: list[str] = []  # (joined once: a sum of thousands of long terms is megabytes)
        for i, term in enumerate(self._as_ordered_terms(expr, order=order)):
            if i and self.order is None and term.is_Mul and shapes.split(term) is not None:
                if term.args[0].is_Number and negative(term.args[0]):
                    parts += (" - ", self._print(term)[2:])
                else:  # (no minus sign to extract: sympy builds -term to find out)
                    parts += (" + ", self._print(term))
                continue
            if i:
                negated = self._terms().negated(term)
                if negated is not None:
                    parts.append(" - ")
                    term = negated
                else:
                    parts.append(" + ")
            term_tex = self._print(term)
            if not shapes.plain(term) and self._needs_add_brackets(term):
                term_tex = r"\left(" + term_tex + r"\right)"
            parts.append(term_tex)
        return "".join(parts)


class MemoStr(_Memo, StrPrinter):
    def _print_Mul(self, expr: Any) -> str:
        """sympy's ``StrPrinter._print_Mul``; a product of plain factors written directly
        (:func:`.direct_print.direct_str_mul`, the same text)."""
        text = direct_str_mul(self, self._shapes(), expr)
        return super()._print_Mul(expr) if text is None else text

    def _print_Add(self, expr: Any, order: Any = None) -> str:
        """sympy's ``StrPrinter._print_Add``; a sum of plain terms written directly
        (:func:`.direct_print.direct_str_add`, the same text)."""
        text = direct_str_add(self, self._shapes(), expr) if order is None and self.order == "none" else None
        return super()._print_Add(expr, order=order) if text is None else text



def flat(value: sp.MatrixBase) -> list[sp.Basic]:
    """A matrix's entries, row by row (``flat()``: indexing a ``RepMatrix`` entry by entry costs
    more than printing a small entry)."""
    return value.flat() if isinstance(value, RepMatrix) else list(value)
