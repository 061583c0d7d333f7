"""The direct printers of sums and products write what sympy's own printers write.

``core/output/direct_print.py`` prints the sums and products of a derivation without sympy's
generic machinery (``fraction``, ``_keep_coeff``, ``has(Mod)``, ``-term``); the answers' bytes
are the contract. The reference here is sympy itself: ``LatexPrinter`` with the model's symbol
names (and the answer's floats to six digits, as :class:`Printers` shows them) and
``StrPrinter`` with ``order="none"`` (:func:`to_sympy_string`), with none of the project's memos
or orders. Each built-in model's whole answer and planar n = 2..5's are printed both ways and
compared character for character; hypothesis draws polynomials in sines and cosines (numbers of
every kind, powers, nested sums) and compares each expression's two texts.
"""

from __future__ import annotations

import json
from itertools import pairwise
from typing import Any

import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sympy.printing.latex import LatexPrinter
from sympy.printing.str import StrPrinter

from lagrangelab.app.service import ModelService
from lagrangelab.core import derive_equations, load_model, planar_arm
from lagrangelab.core.model.builtin import builtin_ids
from lagrangelab.core.model.expressions import to_sympy_string
from lagrangelab.core.output.forms import ROUNDED_DIGITS, Printers
from lagrangelab.core.output.serialize import derivation_json


class _SympyLatex(LatexPrinter):
    """sympy's LaTeX printer, with a float shown to :data:`ROUNDED_DIGITS` digits (what an answer
    shows of a floating-point derivation's coefficients)."""

    def _print_Float(self, expr: Any) -> str:
        return super()._print_Float(sp.Float(expr, ROUNDED_DIGITS))


def _sympy_printers(model: Any) -> Printers:
    """:class:`Printers` whose LaTeX and sympy text come from sympy's printers alone."""
    printers = Printers.for_model(model)
    printers._latex = _SympyLatex({"symbol_names": model.latex_names})  # type: ignore[assignment]
    printers._str = StrPrinter({"order": "none"})  # type: ignore[assignment]
    return printers


def _both_ways(d: Any) -> tuple[str, str]:
    ours = json.dumps(derivation_json(d, Printers.for_model(d.model)))
    theirs = json.dumps(derivation_json(d, _sympy_printers(d.model)))
    return ours, theirs


def _first_difference(a: str, b: str) -> str:
    i = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
    return f"at {i}: ours {a[max(0, i - 80):i + 80]!r}\n sympy's {b[max(0, i - 80):i + 80]!r}"


#: the largest answers, checked in `pytest -m reference` (the default run keeps every printer shape)
_LARGE = {"six_axis_arm"}


@pytest.mark.parametrize("model_id", [pytest.param(m, marks=pytest.mark.reference) if m in _LARGE else m
                                      for m in builtin_ids()])
def test_every_builtin_answer_is_sympys_text(model_id: str, service: ModelService) -> None:
    ours, theirs = _both_ways(service.derive(model_id))
    assert ours == theirs, _first_difference(ours, theirs)


def test_under_another_sympy_everything_is_printed_by_sympy(monkeypatch) -> None:
    """The direct printers copy sympy 1.14's rules: under another version nothing is plain, no
    product is split, and the answer is sympy's own text."""
    from lagrangelab.core.output import direct_print

    monkeypatch.setattr(direct_print, "COPIED_SYMPY", False)
    shapes = direct_print.Shapes()
    q1 = sp.Symbol("q1", real=True)
    assert not shapes.plain(q1) and shapes.split(3 * sp.sin(q1) * q1) is None
    ours, theirs = _both_ways(derive_equations(load_model(planar_arm(2))))
    assert ours == theirs, _first_difference(ours, theirs)


@pytest.mark.parametrize("n", [2, 3, 4, pytest.param(5, marks=pytest.mark.reference)])
def test_planar_arm_answers_are_sympys_text(n: int) -> None:
    ours, theirs = _both_ways(derive_equations(load_model(planar_arm(n))))
    assert ours == theirs, _first_difference(ours, theirs)


Q = sp.symbols("q1 q2 q3", real=True)
SYMBOLS = [*Q, *sp.symbols("q1_dot q2_dot m1 l2 g")]
NAMES = {s: n for s, n in zip(SYMBOLS, [r"q_{1}", r"q_{2}", r"q_{3}", r"\dot{q}_{1}", r"\dot{q}_{2}", r"m_{1}",
                                        r"\ell_{2}", "g"])}
NUMBERS = st.sampled_from([sp.Integer(2), sp.Integer(-1), sp.Integer(-3), sp.Integer(12), sp.Rational(1, 2),
                           sp.Rational(-3, 4), sp.Rational(5, 3), sp.Rational(-1, 7), sp.Float("0.25", 15),
                           sp.Float("-1.5", 15), sp.Float("3.0e-7", 15), sp.Float("-1.0", 15), sp.Float("123456.789", 15)])


def _trig(arg: sp.Basic) -> st.SearchStrategy[sp.Basic]:
    return st.sampled_from([sp.sin, sp.cos, sp.tan]).map(lambda f: f(arg))


ANGLES = st.one_of(st.sampled_from(Q), st.lists(st.sampled_from(Q), min_size=2, max_size=3, unique=True).map(lambda qs: sp.Add(*qs)),
                   st.tuples(NUMBERS, st.sampled_from(Q)).map(lambda t: t[0] * t[1]))
ATOMS = st.one_of(st.sampled_from(SYMBOLS), ANGLES.flatmap(_trig))


def _products(factors: st.SearchStrategy[sp.Basic]) -> st.SearchStrategy[sp.Basic]:
    powers = st.tuples(factors, st.integers(1, 3)).map(lambda t: t[0] ** t[1])
    return st.tuples(st.one_of(st.none(), NUMBERS), st.lists(st.one_of(factors, powers), min_size=1, max_size=4)).map(
        lambda t: sp.Mul(*([] if t[0] is None else [t[0]]), *t[1]))


def _sums(terms: st.SearchStrategy[sp.Basic]) -> st.SearchStrategy[sp.Basic]:
    return st.lists(st.one_of(terms, NUMBERS), min_size=1, max_size=5).map(lambda ts: sp.Add(*ts))


TERMS = _products(ATOMS)
#: products of atoms and of sums of such products (bracketed sums, sums inside sines), and sums
EXPRESSIONS = st.one_of(_sums(TERMS), _products(st.one_of(ATOMS, _sums(TERMS), _sums(TERMS).flatmap(_trig))),
                        _sums(_products(st.one_of(ATOMS, _sums(TERMS)))))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(st.lists(EXPRESSIONS, min_size=1, max_size=4))
def test_random_sin_cos_polynomials_print_as_sympy_prints_them(exprs: list[sp.Basic]) -> None:
    printers = Printers(NAMES)  # one for the batch: later expressions share the memos
    for expr in exprs + [-e for e in exprs] + [e / 3 for e in exprs]:
        assert printers.latex(expr) == _SympyLatex({"symbol_names": NAMES}).doprint(expr), expr
        assert printers.sympy(expr) == to_sympy_string(expr), expr


def test_shapes_left_to_sympy_still_print_as_sympy() -> None:
    x, y = sp.symbols("x y")
    a, b = sp.symbols("a b", commutative=False)
    f = sp.Function("f")
    others = [x / y, x * y**-2 * sp.sin(x), sp.exp(x) * y, sp.Mul(2, 3, x, evaluate=False), sp.Mul(1, x, evaluate=False),
              x * sp.Mod(x, 3), x * sp.Integral(x, x), sp.Derivative(f(x), x) * y, a * b * 2, f(x) * y - 3 * f(y),
              sp.sqrt(x) * y / 2, sp.Mul(sp.Pow(2, 3, evaluate=False), x, evaluate=False), sp.pi * x - sp.E * y,
              sp.I * x - 2 * sp.I * y, -sp.oo * x, sp.nan * x + y, sp.Piecewise((x, x > 0), (0, True)) * y]
    printers = Printers({})
    for expr in others:
        assert printers.latex(expr) == sp.latex(expr), expr
        assert printers.sympy(expr) == to_sympy_string(expr), expr


#: fractions with denominators past 10**4 (a URDF's decimals multiplied out): the LaTeX shows them
#: as decimals of six digits, the sympy text exactly
LONG = st.sampled_from([sp.Rational(16000000000000000267, 10**19), sp.Rational(-7, 123457), sp.Rational(31415927, 10**7),
                        sp.Rational(-2718281828459, 10**12), sp.Rational(1, 65537)])
LONG_TERMS = st.tuples(st.one_of(LONG, NUMBERS), st.lists(ATOMS, min_size=1, max_size=3)).map(lambda t: sp.Mul(t[0], *t[1]))
#: sums of monomials with long coefficients (the expanded entries of a numeric arm), products of such
#: a sum, and sums with a bracketed sum among their terms (a term that is not a plain monomial)
LONG_EXPRESSIONS = st.one_of(st.lists(st.one_of(LONG_TERMS, LONG), min_size=1, max_size=6).map(lambda ts: sp.Add(*ts)),
                             st.tuples(LONG, _sums(LONG_TERMS)).map(lambda t: sp.Mul(t[0], t[1], evaluate=False)),
                             st.tuples(_sums(LONG_TERMS), LONG_TERMS, ATOMS).map(lambda t: t[1] + t[2] * t[0]))


def _decimals_shown(expr: sp.Basic) -> sp.Basic:
    """``expr`` with each fraction of denominator past 10**4 a decimal of six digits, rebuilt by
    sympy (``xreplace``) term by term, the sum of the terms left unevaluated (what an answer
    shows: its terms as they stand, two decimals among them not added up): the reference for
    what the LaTeX shows."""
    sub = {r: sp.Float(r, ROUNDED_DIGITS) for r in expr.atoms(sp.Rational) if r.q > 10**4}
    if expr.is_Add:
        return sp.Add(*[t.xreplace(sub) for t in expr.args], evaluate=False)
    return expr.xreplace(sub)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(st.lists(LONG_EXPRESSIONS, min_size=2, max_size=5))
def test_long_fractions_are_shown_as_sympy_prints_their_decimals(exprs: list[sp.Basic]) -> None:
    """One set of printers for expressions that share terms (each rounded term made once and
    shown again in the later ones): each LaTeX is sympy's of the expression with its long
    fractions as decimals, each sympy text sympy's exact one. (Not drawn: a sum with a term
    ``r·(a + b)``, ``r`` long, which ``xreplace`` makes a sum inside the sum; the answer writes
    it without brackets where sympy would bracket it. The expanded sums of a derivation have
    no such term.)"""
    printers = Printers(NAMES)
    sums = [e for e in exprs if e.is_Add]
    shared = [sp.Add(*a.args, *b.args) for a, b in pairwise(sums)]  # (the terms of both, as objects and equal ones)
    for expr in exprs + shared + [-e for e in exprs]:
        assert printers.latex(expr) == _SympyLatex({"symbol_names": NAMES}).doprint(_decimals_shown(expr)), expr
        assert printers.sympy(expr) == to_sympy_string(expr), expr
