"""The memoised term order prints sums exactly as sympy's own LaTeX printer does.

``core/output/term_order.py`` recomputes sympy's ordering of a sum's terms with its repeated work
memoised; sympy itself (``Expr.as_ordered_terms`` and ``sympy.latex``) is the reference here, on
hand-made sums (the two-term special case, floats, exact fractions, surds, π, imaginary
coefficients, powers) and on every sum of a derived arm's equations.
"""

from __future__ import annotations

import sympy as sp

from lagrangelab.core import derive_equations, load_model, planar_arm
from lagrangelab.core.output.forms import Printers
from lagrangelab.core.output.term_order import TermOrder

x, y, z = sp.symbols("x y z")
q1, q2 = sp.symbols("q1 q2", real=True)
HAND_MADE = [
    1 - 2 * x,  # the special case: a positive number and a negative multiple
    3 + 2 * x,
    x**2 * y - sp.Rational(3, 7) * x * y**3 + sp.sqrt(2) * z - sp.pi * x + 5,
    sp.Float("0.125", 6) * x - sp.Rational(10**40 + 1, 10**41) * y**2 + sp.I * z,
    sp.cos(q1 + q2) * x - sp.sin(q2) ** 2 * y + sp.sin(q1) * sp.cos(q2) / 3 - sp.cos(q1) ** 3,
    -x - y - z,
    x * y * z + x**2 + y**2 + z**2 - 2 * x * y,
    (x + 1) ** 2 - sp.exp(y) * x + sp.sqrt(x) - x ** sp.Rational(3, 2),
]


def _sums(expr: sp.Basic) -> list[sp.Basic]:
    return [e for e in sp.preorder_traversal(expr) if e.is_Add]


def test_the_order_is_sympys_on_hand_made_sums() -> None:
    order = TermOrder()
    for e in HAND_MADE:
        for s in _sums(e):
            assert order.ordered(s) == s.as_ordered_terms(), s


def test_every_sum_of_a_derived_arm_prints_as_sympy_prints_it() -> None:
    model = load_model(planar_arm(3))
    d = derive_equations(model)
    printers = Printers.for_model(model)
    order = TermOrder()
    exprs = [*d.equations, *d.mass_matrix, *d.coriolis_matrix, *d.gravity_vector, *HAND_MADE]
    for e in exprs:
        for s in _sums(e):
            assert order.ordered(s) == s.as_ordered_terms(), s
        shown = printers.shown(e)[0]  # long exact fractions as decimals (what a page shows)
        assert printers.latex(e) == sp.latex(shown, symbol_names=model.latex_names), e


def test_what_it_does_not_handle_is_left_to_sympy() -> None:
    a, b = sp.symbols("a b", commutative=False)
    assert TermOrder().ordered(a * b + x) is None
    assert TermOrder().ordered(x + sp.O(x**2)) is None
    assert Printers({}).latex(a * b + x) == sp.latex(a * b + x)
