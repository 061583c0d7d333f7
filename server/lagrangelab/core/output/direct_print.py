"""Sums and products printed directly, for the node shapes a derivation produces.

A derivation's expressions are polynomials in sines and cosines: sums of products
``c · Π f^e`` of a number ``c`` (an integer, a fraction, a float), symbols, ``sin``/``cos``/
``tan`` of such expressions, sums (in brackets) and powers with positive exponents. sympy's
printers handle any expression, and for each product ask generic questions (``fraction``,
``_keep_coeff``, ``has(Mod)``, ``could_extract_minus_sign`` and ``-expr``, a new product with its
assumptions) that cost more than the printing. For the shapes above, the printers here write
what sympy 1.14's ``LatexPrinter._print_Mul``/``_print_Add`` and ``StrPrinter._print_Mul``/
``_print_Add`` write, character for character, from the same decisions made directly:

- a product's sign: its numeric coefficient is negative (``Mul.could_extract_minus_sign``);
- LaTeX: the factors in sympy's order (``as_ordered_factors``, by ``sort_key``), a sum in
  brackets, a fraction ``\\frac{numerator}{q}`` when the coefficient is ``p/q``;
- sympy text (``order="none"``): the factors as they stand, ``p`` in the numerator and ``q`` in
  the denominator, a sum in parentheses.

Anything else (a negative power, an unevaluated product, a function outside :data:`_FUNCTIONS`,
a derivative, a relational, ...) is printed by sympy itself. ``tests/test_direct_print.py``
compares the two on every built-in model's answer and on random expressions.
"""

from __future__ import annotations

import re
from typing import Any

import sympy as sp
from mpmath.libmp import finf, fnan, fninf, fzero

__all__ = ["Shapes", "direct_latex_mul", "direct_str_mul", "direct_str_add", "negative"]

#: whether the installed sympy is the one whose printers these copy (1.14); under any other
#: version nothing is plain and sympy prints everything itself
COPIED_SYMPY = tuple(int(x) for x in sp.__version__.split(".")[:2]) == (1, 14)
#: the functions whose applications count as plain factors
_FUNCTIONS = (sp.sin, sp.cos, sp.tan)
#: sympy's ``_between_two_numbers_p`` (``sympy.printing.latex``): two printed numbers side by
#: side are separated by ``mul_symbol_latex_numbers``
_UNKNOWN = object()
_ENDS_IN_NUMBER = re.compile(r"[0-9][} ]*$")
_STARTS_WITH_NUMBER = re.compile(r"(\d|\\frac{\d+}{\d+})")


def _number(e: sp.Basic) -> bool:
    """A rational, or a finite float (read from its ``mpf`` tuple: asking a new float
    ``is_finite`` runs sympy's assumption system)."""
    return bool(e.is_Rational) or (e.is_Float and e._mpf_ not in (finf, fninf, fnan))


def negative(c: sp.Basic) -> bool:
    """Whether the number ``c`` (a rational or a finite float) is negative: its numerator's sign,
    or the sign bit of a nonzero float."""
    if c.is_Rational:
        return bool(c.p < 0)
    return bool(c._mpf_[0]) and c._mpf_ != fzero


class Shapes:
    """Which subexpressions have the plain shapes (memoised: a subtree is looked at once)."""

    def __init__(self) -> None:
        self._plain: dict[sp.Basic, bool] = {}
        self._split: dict[sp.Basic, Any] = {}

    def plain(self, e: sp.Basic) -> bool:
        """Whether ``e`` is built only of finite numbers, symbols, sums, products, powers and
        :data:`_FUNCTIONS` (nothing for which sympy's brackets or fractions decide otherwise:
        no ``Mod``, integral, sum, product, piecewise or relational inside)."""
        if not COPIED_SYMPY:
            return False
        if e.is_Symbol:
            return bool(e.is_commutative)
        if e.is_Number:
            return _number(e)
        hit = self._plain.get(e)
        if hit is None:
            hit = self._plain[e] = (bool(e.is_Add or e.is_Mul or e.is_Pow or isinstance(e, _FUNCTIONS))
                                    and all(self.plain(a) for a in e.args))
        return hit

    def factor(self, e: sp.Basic) -> bool:
        """A plain factor of a product in the numerator: a symbol, a function, a sum, or a power
        with a positive rational exponent (never a number)."""
        if e.is_Pow:
            exp = e.exp  # (a fraction's sign is its numerator's: ``exp > 0`` sympifies the 0)
            return bool(exp.is_Rational and exp.p > 0 and e.base is not sp.S.Exp1) and self.plain(e)
        return bool(e.is_Symbol or e.is_Add or isinstance(e, _FUNCTIONS)) and self.plain(e)

    def split(self, expr: sp.Mul) -> tuple[Any, tuple[sp.Basic, ...]] | None:
        """A product ``c · f1 · f2 ...`` of plain factors as its coefficient (None when it has
        none) and factors; None when it is not that shape (sympy prints it). Memoised: both
        printers and the sum around it ask."""
        if not COPIED_SYMPY:
            return None
        hit = self._split.get(expr, _UNKNOWN)
        if hit is _UNKNOWN:
            hit = self._split[expr] = self._split_product(expr)
        return hit  # type: ignore[return-value]

    def _split_product(self, expr: sp.Mul) -> tuple[Any, tuple[sp.Basic, ...]] | None:
        args = expr.args
        first = args[0]
        if first.is_Number:
            if first is sp.S.One or not _number(first) or (first.is_Float and first._mpf_ == fzero):
                return None
            coeff, factors = first, args[1:]
        else:
            coeff, factors = None, args
        if not all(self.factor(f) for f in factors):
            return None
        return coeff, factors


def direct_latex_mul(printer: Any, shapes: Shapes, sort_key: Any, expr: sp.Mul) -> str | None:
    """``LatexPrinter._print_Mul(expr)`` for a product of plain factors (None: another shape).

    sympy: a negative coefficient is written ``- `` and the product negated; ``fraction`` gives
    numerator and denominator (the denominator is the coefficient's ``q``: the factors are in the
    numerator); with no denominator, the ordered factors ``convert_args`` writes; else
    ``\\frac{numerator}{q}`` (``fold_short_frac`` and ``long_frac_ratio`` unset)."""
    parts = shapes.split(expr)
    if parts is None:
        return None
    coeff, factors = parts
    tex = ""
    if coeff is not None and negative(coeff):
        tex, coeff = "- ", -coeff
    if coeff is sp.S.One:
        coeff = None
    if coeff is not None and coeff.is_Rational and coeff.q != 1:
        numer = factors if coeff.p == 1 else (sp.Integer(coeff.p), *factors)
        return tex + r"\frac{" + _latex_product(printer, numer, sort_key) + "}{" + str(coeff.q) + "}"
    return tex + _latex_product(printer, factors if coeff is None else (coeff, *factors), sort_key)


def _latex_product(printer: Any, args: tuple[sp.Basic, ...], sort_key: Any) -> str:
    """``convert`` of ``LatexPrinter._print_Mul`` for a product of ``args`` (one: printed as it
    is; more: in ``sort_key`` order, each sum in brackets, two numbers side by side separated)."""
    if len(args) == 1:
        return printer._print(args[0])
    separator = printer._settings["mul_symbol_latex"]
    numbersep = printer._settings["mul_symbol_latex_numbers"]
    tex = last = ""
    for term in sorted(args, key=sort_key):
        term_tex = printer._print(term)
        if term.is_Add:
            term_tex = r"\left(" + term_tex + r"\right)"
        if _ENDS_IN_NUMBER.search(last) and _STARTS_WITH_NUMBER.match(term_tex):
            tex += numbersep
        elif tex:
            tex += separator
        tex += term_tex
        last = term_tex
    return tex


def direct_str_mul(printer: Any, shapes: Shapes, expr: sp.Mul) -> str | None:
    """``StrPrinter._print_Mul(expr)`` with ``order="none"`` for a product of plain factors
    (None: another shape). sympy: a negative coefficient gives ``-`` and ``_keep_coeff(-c, e)``
    (the factors as they stand, the coefficient first unless it is 1); a fraction's ``p`` goes
    to the numerator, ``q`` to the denominator; a sum in parentheses."""
    parts = shapes.split(expr)
    if parts is None:
        return None
    coeff, factors = parts
    if any(f.is_Pow and f.base.is_Integer and f.exp.is_Integer for f in factors):
        return None  # (an unevaluated power of numbers: sympy writes the product as it stands)
    sign = ""
    if coeff is not None and negative(coeff):
        sign, coeff = "-", -coeff
    numer: list[str] = []
    denom = ""
    if coeff is not None and coeff is not sp.S.One:
        if coeff.is_Rational:
            if coeff.p != 1:
                numer.append(str(coeff.p))
            if coeff.q != 1:
                denom = str(coeff.q)
        else:
            numer.append(printer._print(coeff))
    for f in factors:
        text = printer._print(f)
        numer.append("(" + text + ")" if f.is_Add else text)
    out = sign + "*".join(numer or ["1"])
    return out + "/" + denom if denom else out


def direct_str_add(printer: Any, shapes: Shapes, expr: sp.Add) -> str | None:
    """``StrPrinter._print_Add(expr)`` with ``order="none"`` for a sum of plain terms (None:
    another shape): the terms as they stand, each written ``+ t`` or ``- t`` (a text starting
    with ``-``); no parentheses, since no plain term binds less tightly than a sum."""
    if not shapes.plain(expr):
        return None
    out = []
    for term in expr.args:
        t = printer._print(term)
        if t.startswith("-"):
            out += ["-", t[1:]]
        else:
            out += ["+", t]
    sign = out.pop(0)
    return ("" if sign == "+" else sign) + " ".join(out)
