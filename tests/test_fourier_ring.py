"""The Fourier ring (cos(k·q), sin(k·q) times monomials) against sympy, and the derivation's
algebra: the same equations from the ring as from expression trees, and the fallback to trees
when a model leaves the ring."""

from __future__ import annotations

import random

import pytest
import sympy as sp

from lagrangelab.core import derive_equations, load_model
from lagrangelab.core.model.builtin import load_builtin
from lagrangelab.core.symbolic import algebra as algebra_module
from lagrangelab.core.symbolic.derivation import _derive
from lagrangelab.core.symbolic.fourier_ring import FourierRing, NotInRing
from lagrangelab.core.symbolic.simplify import numerically_zero, trig_expand

q1, q2, q3, l, m, x = sp.symbols("q1 q2 q3 l m x")
STATE = [q1, q2, q3]


def _random_trig_polynomial(seed: int) -> sp.Expr:
    rng = random.Random(seed)
    atoms = [sp.sin(q1), sp.cos(q1 + q2), sp.sin(q2 - 2 * q3), sp.cos(q3), l, m / l, x, q1]
    return sp.Add(*[sp.Rational(rng.randint(-9, 9), rng.randint(1, 5)) * sp.Mul(*rng.choices(atoms, k=rng.randint(1, 4)))
                    for _ in range(6)])


@pytest.mark.parametrize("seed", range(8))
def test_ring_products_and_derivatives_are_sympys(seed):
    e1, e2 = _random_trig_polynomial(seed), _random_trig_polynomial(seed + 100)
    R = FourierRing.build([e1, e2], STATE)
    a, b = R.to(e1), R.to(e2)
    # product-to-sum on expression trees (simplify.trig_expand) is the same canonical sum
    assert R.back(R.mul(a, b)) == trig_expand(e1 * e2)
    assert R.back(a) == trig_expand(e1)
    for v in (q1, q2, q3, l, x):
        assert numerically_zero(R.back(R.diff(a, v)) - sp.diff(e1, v))
    assert R.to(e1 * e2 - e2 * e1) == 0 and R.to(sp.expand(e1 * e2)) == R.mul(a, b)


def test_identities_vanish_in_the_ring():
    R = FourierRing.build([sp.cos(q1 + q2)], STATE, [l])
    assert R.to(sp.sin(q1) ** 2 + sp.cos(q1) ** 2) == R.one
    assert R.to(sp.cos(q1) * sp.cos(q1 + q2) + sp.sin(q1) * sp.sin(q1 + q2) - sp.cos(q2)) == 0
    assert R.back(R.to(sp.sin(-q1 - q2))) == -sp.sin(q1 + q2)
    assert R.back(R.to(l ** 2 * (l ** -1))) == l


def test_a_function_of_the_parameters_is_a_generator():
    """cos(α) of a parameter is an atom of the ring (trees would mix it into cos(α + q))."""
    alpha = sp.Symbol("alpha")
    e = sp.cos(alpha) * sp.cos(q1) + sp.sin(alpha) * sp.sin(q1)
    R = FourierRing.build([e], STATE)
    assert sp.cos(alpha) in R.gens and numerically_zero(R.back(R.mul(R.to(e), R.to(e))) - e ** 2)
    assert numerically_zero(R.back(R.diff(R.to(e), q1)) - sp.diff(e, q1))
    with pytest.raises(NotInRing):
        R.diff(R.to(e), alpha)


def test_relations_between_atoms_are_confirmed_on_trees():
    """sqrt(2)² = 2 is no identity of the ring's generators: an identity check that the ring
    cannot close is settled by sympy, so it is never reported false."""
    e = sp.sqrt(2) * l * sp.cos(q1)
    A = algebra_module.algebra_for([e], STATE, [l], "fourier")
    assert A.name == "fourier ring" and A.mul(A.to(e), A.to(e)) != A.to(2 * l ** 2 * sp.cos(q1) ** 2)
    assert A.equal(A.mul(A.to(e), A.to(e)), A.to(2 * l ** 2 * sp.cos(q1) ** 2))
    assert not A.equal(A.to(e), A.to(l * sp.cos(q1)))


@pytest.mark.parametrize("expr", [sp.cos(q1 / 2), 1 / (1 + q1), sp.Float(0.5) * q1, sp.cos(l * q1), sp.sqrt(q1)])
def test_what_is_not_in_the_ring(expr):
    assert FourierRing.build([expr], STATE) is None


@pytest.mark.parametrize("name", ["two_link_arm", "cart_pole", "pan_tilt", "differential_drive"])
def test_ring_and_expression_trees_derive_the_same_equations(name):
    """Two independent algebras (dictionaries of terms; sympy trees with product-to-sum): the
    same displayed equations, step by step, entry by entry."""
    model = load_builtin(name)
    ring, trees = _derive(model, None, rings=True), _derive(model, None, rings=False)
    assert ring.algebra == "fourier ring" and trees.algebra == "expression trees"
    for a, b in zip(ring.steps, trees.steps, strict=True):
        assert a.id == b.id
        for ea, eb in zip(a.equations, b.equations, strict=True):
            assert sp.srepr(ea.rhs) == sp.srepr(eb.rhs), (a.id, ea.lhs)
    assert ring.checks == trees.checks and all(v is not False for v in vars(ring.checks).values())


def test_a_model_outside_the_ring_derives_on_expression_trees():
    """A pendulum hung from a gear turning at half the joint angle: sin(θ/2) is no Fourier term of
    θ, so the derivation runs on trees, with every check, to the hand-derived equation
    m l²/4 θ̈ + m g l/2 sin(θ/2) = τ."""
    model = load_model({
        "name": "half_angle", "coordinates": ["theta"], "parameters": {"m": 1.0, "l": 1.0, "g": 9.81},
        "bodies": [{"name": "bob", "mass": "m", "com": ["l*sin(theta/2)", "-l*cos(theta/2)", "0"]}],
        "gravity": ["0", "-g", "0"], "inputs": ["tau"],
    })
    d = derive_equations(model)
    assert d.algebra == "expression trees"
    th, thdd = model.q[0], model.qdd[0]
    ms, ls, gs = (model.symbols[k] for k in ("m", "l", "g"))
    assert sp.simplify(d.equations[0] - (ms * ls ** 2 * thdd / 4 + ms * gs * ls * sp.sin(th / 2) / 2)) == 0
    assert all(v is not False for v in vars(d.checks).values())


def test_a_ring_that_fails_midway_starts_again_on_trees(monkeypatch):
    """When a later step meets an expression the ring cannot hold, the derivation is redone on
    expression trees, and each step is still streamed once."""
    def refuse(self, xs, params):
        raise NotInRing("refused by the test")

    monkeypatch.setattr(algebra_module.RingAlgebra, "regressor", refuse)
    seen: list[str] = []
    d = derive_equations(load_builtin("two_link_arm"), on_step=lambda st: seen.append(st.id))
    assert d.algebra == "expression trees"
    assert sorted(seen) == sorted(set(seen)) and len(seen) == len(d.steps)
    assert d.properties["regressor_reproduces_equations"]
