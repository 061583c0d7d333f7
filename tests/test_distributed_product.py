"""δr = J δq distributed term by term (``kinematics.distributed_product``) is the very tree
``(J * δq).applyfunc(sp.expand)`` gives (``==`` and ``srepr``): on random sums of monomials with
float and rational coefficients, and on the floating-point Jacobians of an arbitrary-axis chain."""

from __future__ import annotations

import random

import sympy as sp

from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.kinematics import distributed_product
from urdf_random import random_chain


def _same(a: sp.Matrix, b: sp.Matrix) -> bool:
    return a.shape == b.shape and all(x == y and sp.srepr(x) == sp.srepr(y) for x, y in zip(a, b))


def test_distributed_product_is_expand_on_random_sums():
    rng = random.Random(2)
    q = sp.symbols("q1:4", real=True)
    l, m = sp.symbols("l m", positive=True)
    dq = sp.symbols("delta_q1:4", real=True)
    for _ in range(60):
        def entry() -> sp.Expr:
            out = sp.Integer(0)
            for _ in range(rng.randint(0, 12)):
                c = rng.choice([sp.Float(rng.uniform(-3, 3), 17), sp.Rational(rng.randint(-9, 9), rng.randint(1, 9)),
                                sp.Integer(1), sp.Integer(-1)])
                t = c * l ** rng.randint(0, 2) * m ** rng.randint(0, 1)
                for a in q:
                    t *= sp.sin(a) ** rng.randint(0, 2) * sp.cos(a) ** rng.randint(0, 2)
                out += t
            return out
        J = sp.Matrix(3, 3, [entry() for _ in range(9)])
        got = distributed_product(J, list(dq))
        assert got is not None and _same(got, (J * sp.Matrix(dq)).applyfunc(sp.expand))


def test_distributed_product_is_expand_on_a_floating_point_chain():
    d = derive_equations(load_model(import_urdf(random_chain(2, 3), parameters="numeric")[0]))
    assert d.algebra == "floating-point polynomial ring"
    dq = sp.symbols("delta_q1:4", real=True)
    for J in d.jacobians:
        got = distributed_product(J, list(dq))
        assert got is not None and _same(got, (J * sp.Matrix(dq)).applyfunc(sp.expand))


def test_not_monomials_are_left_to_sympy():
    x, y, d = sp.symbols("x y d")
    assert distributed_product(sp.Matrix([[sp.sin(x + y)]]), [d]) is None
    assert distributed_product(sp.Matrix([[d * x]]), [d]) is None
