"""The ring's conversion back to sympy builds the tree sympy's own constructors build.

:meth:`.TrigRing.back` sorts the terms by :func:`.canonical_order.sort_key` and makes the sum
without flattening; the reference is the old route, ``sp.Add(*(sp.Mul(c, *g^e)))`` with sympy's
full constructors (flatten, collect, ``Basic.compare``), compared by ``==`` and ``srepr``."""

from __future__ import annotations

import random
from functools import cmp_to_key

import sympy as sp

from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.symbolic.canonical_order import canonical_sum, sort_key
from lagrangelab.core.symbolic.trig_ring import TrigRing, expanded_jacobian, expanded_product
from urdf_published import published_arm

q1, q2, q3, l, m = sp.symbols("q1 q2 q3 l m", real=True)
ATOMS = [sp.sin(q1), sp.cos(q1), sp.sin(q2), sp.cos(q2), sp.cos(q3), l, m, q1, q3]


def _old_back(ring: TrigRing, p) -> sp.Expr:
    """The route before: every product and the sum made by sympy's evaluating constructors."""
    to_sympy = ring.R.domain.to_sympy
    return sp.Add(*[sp.Mul(to_sympy(c), *[g ** e for g, e in zip(ring._meanings, mon) if e]) for mon, c in p.terms()])


def _random_expr(rng: random.Random) -> sp.Expr:
    terms = []
    for _ in range(rng.randint(0, 12)):
        c = sp.Rational(rng.randint(-9, 9), rng.randint(1, 5)) if rng.random() < 0.7 else sp.Float(rng.uniform(-3, 3))
        terms.append(sp.Mul(c, *[a ** rng.randint(1, 3) for a in rng.sample(ATOMS, rng.randint(0, 4))]))
    return sp.Add(*terms)


def test_sort_key_orders_as_basic_compare():
    rng = random.Random(3)
    exprs = list({t for _ in range(40) for t in sp.Add.make_args(_random_expr(rng))} | set(ATOMS) | {sp.Integer(2), sp.Rational(1, 3), sp.Float(0.5), sp.S.NegativeOne})
    assert sorted(exprs, key=sort_key) == sorted(exprs, key=cmp_to_key(sp.Basic.compare))


def test_canonical_sum_is_add():
    rng = random.Random(4)
    for _ in range(50):
        terms = list(sp.Add.make_args(_random_expr(rng)))
        rng.shuffle(terms)
        assert sp.srepr(canonical_sum(terms)) == sp.srepr(sp.Add(*terms))


def test_back_is_the_old_route_on_random_polynomials():
    rng = random.Random(5)
    for floating in (False, True):
        for _ in range(150):
            e = _random_expr(rng)
            ring = TrigRing.build([e, sp.sin(q1) * sp.cos(q2) * sp.cos(q3) * l * m * q1 * q3], floating=floating)
            assert ring is not None
            p = ring.to(e)
            new, old = ring.back(p), _old_back(ring, p)
            assert new == old and sp.srepr(new) == sp.srepr(old)


def test_back_is_the_old_route_on_an_arms_mass_matrix():
    """A 6-joint published-style arm (exact rationals, and again in floating point): the mass
    matrix's entries, their derivatives and a product, every entry ==, a sample by srepr."""
    data, _ = import_urdf(published_arm(1, 6), parameters="numeric")
    model = load_model(data)
    coms = [e for b in model.bodies for e in b.com]
    for floating in (False, True):
        ring = TrigRing.build(coms, [*model.qd], floating=floating)
        assert ring is not None
        elements = [ring.to(e) for e in coms]
        elements += [ring.diff(x, q) for x in elements[-3:] for q in model.q]
        elements.append(ring.mul(elements[-1], elements[-2]))
        for k, p in enumerate(elements):
            new, old = ring.back(p), _old_back(ring, p)
            assert new == old
            if k % 5 == 0:
                assert sp.srepr(new) == sp.srepr(old)


def test_expanded_jacobian_is_sympys():
    """J = ∂r/∂q read from the polynomials is the tree ``Matrix.jacobian`` gives (==, srepr):
    a 7-joint arm with a prismatic joint, a symbolic 4-joint one; None off the polynomials."""
    for text, parameters in ((published_arm(2, 7, prismatic=3), "numeric"), (published_arm(0, 4), "symbolic")):
        data, _ = import_urdf(text, parameters=parameters)
        model = load_model(data)
        for b in model.bodies:
            got, want = expanded_jacobian(list(b.com), model.q), sp.Matrix(b.com).jacobian(model.q)
            assert got is not None and got == want and sp.srepr(got) == sp.srepr(want)
    assert expanded_jacobian([sp.cos(q1 + q2)], [q1, q2]) is None  # an angle sum
    assert expanded_jacobian([sp.Float(0.5) * sp.sin(q1)], [q1]) is None  # a float coefficient
    assert expanded_jacobian([l * (sp.sin(q1) + 1)], [q1]) is None  # not expanded


def test_expanded_product_is_sympys():
    """δr = J δq expanded, read from the polynomials, is ``(J * dq).applyfunc(sp.expand)``."""
    data, _ = import_urdf(published_arm(2, 7, prismatic=3), parameters="numeric")
    model = load_model(data)
    dq = sp.Matrix(sp.symbols(f"dq1:{model.n + 1}", real=True))
    for b in model.bodies[-3:]:
        J = sp.Matrix(b.com).jacobian(model.q)
        got, want = expanded_product(J, list(dq)), (J * dq).applyfunc(sp.expand)
        assert got is not None and got == want and sp.srepr(got) == sp.srepr(want)
    assert expanded_product(sp.Matrix([[q1, q2]]), [q1, q2]) is None  # v inside J
