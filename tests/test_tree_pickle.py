"""sympy trees pickled as they stand (:mod:`lagrangelab.core.symbolic.tree_pickle`) come back as
the same trees: equal, with the same arguments in the same order (``srepr``), printing to the same
LaTeX and sympy text, as sympy's own pickling, which evaluates every sum, product and power again,
gives them; and a tree built unevaluated stays so."""

from __future__ import annotations

import pickle

import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lagrangelab.core.model.builtin import builtin_data, planar_arm
from lagrangelab.core.model.model import load_model
from lagrangelab.core.output.forms import Printers
from lagrangelab.core.output.printed_steps import held_values, step_text
from lagrangelab.core.output.serialize import derivation_text
from lagrangelab.core.symbolic import tree_pickle
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.shown import made

q1, q2, a, b = sp.symbols("q1 q2 a b")
_ATOMS = st.sampled_from([q1, q2, a, b, sp.Integer(2), sp.Rational(-3, 7), sp.Float(0.125), sp.pi])


def _trees(depth: int = 3) -> st.SearchStrategy:
    if depth == 0:
        return _ATOMS
    sub = _trees(depth - 1)
    return st.one_of(
        _ATOMS,
        st.lists(sub, min_size=2, max_size=4).map(lambda xs: sp.Add(*xs)),
        st.lists(sub, min_size=2, max_size=4).map(lambda xs: sp.Mul(*xs)),
        st.tuples(sub, st.integers(-3, 3)).map(lambda t: t[0] ** t[1]),
        sub.map(sp.sin), sub.map(sp.cos),
    )


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_trees())
def test_a_tree_comes_back_as_it_stands(expr: sp.Basic) -> None:
    back = pickle.loads(tree_pickle.dumps(expr))
    assert back == expr
    assert sp.srepr(back) == sp.srepr(expr) == sp.srepr(pickle.loads(pickle.dumps(expr)))
    assert sp.latex(back) == sp.latex(expr) and str(back) == str(expr)


def test_an_unevaluated_tree_stays_unevaluated() -> None:
    """sympy's pickling evaluates what was built unevaluated; this keeps it as built."""
    for expr in (sp.Mul(2, 3, evaluate=False), sp.Add(q1, q1, evaluate=False), sp.Pow(q1, 1, evaluate=False),
                 sp.Mul(sp.Add(a, b), sp.Add(a, b), evaluate=False)):
        back = pickle.loads(tree_pickle.dumps(expr))
        assert sp.srepr(back) == sp.srepr(expr)
        assert sp.srepr(pickle.loads(pickle.dumps(expr))) != sp.srepr(expr)


@pytest.mark.parametrize("name", ["planar_3", "six_axis_arm", "mobile_robot", "cart_pole"])
def test_a_derivation_comes_back_printing_the_same(name: str) -> None:
    """Every step's trees equal to those sympy's pickling gives back, each step printing to the
    same JSON text, and the whole derivation (its deferred fields among them) to the same answer."""
    d = derive_equations(load_model(planar_arm(3) if name == "planar_3" else builtin_data(name)))
    steps = pickle.loads(tree_pickle.dumps(d.steps))
    plain = pickle.loads(pickle.dumps(d.steps, protocol=pickle.HIGHEST_PROTOCOL))
    for ours, theirs in zip(held_values(steps), held_values(plain), strict=True):
        assert sp.srepr(made(ours)) == sp.srepr(made(theirs))
    printers, reference = Printers.for_model(d.model), Printers.for_model(d.model)
    assert [step_text(s, printers) for s in steps] == [step_text(s, reference) for s in d.steps]
    assert derivation_text(pickle.loads(tree_pickle.dumps(d))) == derivation_text(d)
