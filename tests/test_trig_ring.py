"""The polynomial basis (sin q_i, cos q_i as ring generators): canonical, exact, and the same
derivatives as sympy's; and the choice of basis by a model's structure."""

from __future__ import annotations

import random

import sympy as sp

from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.symbolic.derivation import basis_of
from lagrangelab.core.symbolic.simplify import (
    numerically_zero,
    polynomial_basis,
    trig_basis,
    trig_expand,
)
from lagrangelab.core.symbolic.trig_ring import TrigRing, polynomial_form
from urdf_random import random_chain

q1, q2, x, l = sp.symbols("q1 q2 x l", real=True)


def _random_trig_polynomial(seed: int) -> sp.Expr:
    rng = random.Random(seed)
    atoms = [sp.sin(q1), sp.cos(q1), sp.sin(q2), sp.cos(q2), x, l]
    return sp.Add(*[sp.Rational(rng.randint(-9, 9), rng.randint(1, 5)) * sp.Mul(*rng.choices(atoms, k=rng.randint(1, 5)))
                    for _ in range(8)])


def test_equal_trigonometric_polynomials_have_one_form():
    e = _random_trig_polynomial(1)
    same = sp.expand(e + l * (sp.sin(q1) ** 2 + sp.cos(q1) ** 2 - 1) * sp.cos(q2) ** 3)
    assert polynomial_form(e) == polynomial_form(same)
    assert numerically_zero(polynomial_form(e) - e)
    assert polynomial_form(sp.cos(q1 + q2)) is None and polynomial_form(sp.sin(q1) / l) is None


def test_ring_derivatives_are_sympys():
    for seed in range(4):
        e = _random_trig_polynomial(seed) + x * q1 * sp.sin(q1)
        ring = TrigRing.build([e])
        p = ring.to(e)
        for v in (q1, q2, x):
            assert numerically_zero(ring.back(ring.diff(p, v)) - sp.diff(e, v))


def test_the_basis_follows_the_kinematics():
    five, _ = import_urdf(random_chain(2, 5, aligned=True, prismatic=None), "numeric")
    three, _ = import_urdf(random_chain(2, 3, aligned=True), "numeric")
    assert basis_of(load_model(five)) == "polynomial" and basis_of(load_model(three)) == "fourier"
    assert not polynomial_basis([sp.cos(q1 + q2)] * 5)
    with trig_basis("polynomial"):
        assert trig_expand(sp.sin(q1) ** 2 + sp.cos(q1) ** 2) == 1
        assert trig_expand(sp.cos(q1 + q2)) == sp.cos(q1 + q2)  # an angle sum: the Fourier path
    assert trig_expand(sp.sin(q1) * sp.cos(q1)) == sp.sin(2 * q1) / 2


def test_back_is_the_tree_sympy_builds():
    """The ring's sympy form is made without Add's and Mul's flattening (sorting whole trees by
    ``Basic.compare`` was most of a 9-coordinate arm's derivation): it must be the very tree
    ``sp.Add(*(sp.Mul(c, *g^e)))`` builds, arguments in the same order (so equal, of equal hash),
    for exact and floating-point coefficients, constants, lone generators and powers."""
    qs = sp.symbols("q1:5", real=True)
    a, b = sp.symbols("a b", positive=True)
    for floating in (False, True):
        ring = TrigRing([*qs], [a, b, *qs], floating)
        rng = random.Random(1)
        for _ in range(150):
            e = sp.Integer(0)
            for _ in range(rng.randint(0, 25)):
                t = sp.Float(rng.uniform(-3, 3)) if floating else sp.Rational(rng.randint(-50, 50), rng.randint(1, 9))
                for _ in range(rng.randint(0, 4)):
                    t *= rng.choice([sp.sin(rng.choice(qs)), sp.cos(rng.choice(qs)), a, b, rng.choice(qs)]) ** rng.randint(1, 3)
                e += t
            p = ring.to(e)
            to_sympy = ring.R.domain.to_sympy
            built = sp.Add(*(sp.Mul(to_sympy(c), *(ring._meanings[i] ** k for i, k in enumerate(mon) if k)) for mon, c in p.terms()))
            got = ring.back(p)
            assert type(got) is type(built) and got.args == built.args and got == built and hash(got) == hash(built)


def test_packed_elements_unpack_to_themselves() -> None:
    """``pack`` / ``unpack`` (how a display form not made yet travels to the step printer and in
    a kept derivation's pickle) give back the element, term for term: exponents of a byte each,
    exponents past 255 (16 bits), no terms, exact and floating-point coefficients."""
    for floating in (False, True):
        ring = TrigRing([q1, q2], [x, l], floating)
        cases = [_random_trig_polynomial(seed) for seed in range(6)]
        cases += [sp.Integer(0), sp.Integer(7), x ** 200 * sp.cos(q2) ** 3 - l, x ** 300 + sp.sin(q1) ** 256 * l]
        for e in cases:
            p = ring.to(sp.Float(1.5) * e if floating else e)
            packed = ring.pack(p)
            assert packed[1] == ("|u1" if all(max(m, default=0) < 256 for m in p) else "<i2")
            back = ring.unpack(*packed)
            assert dict(back.items()) == dict(p.items()) and back == p, e
