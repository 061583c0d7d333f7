"""``tree_value`` (a sympy tree's value at floats, node by node) against sympy's own evaluation,
and the floating-point kinetic-energy check that uses it: K from the velocities' values agrees
with ½ q̇ᵀ M q̇ of the ring, and a K that differs is refused."""

from __future__ import annotations

import random

import sympy as sp

from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.symbolic.algebra import algebra_for
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.tree_values import tree_value
from urdf_random import random_chain


def _random_tree(rng: random.Random, symbols: list[sp.Symbol], depth: int = 3) -> sp.Expr:
    if depth == 0 or rng.random() < 0.2:
        return rng.choice([*symbols, sp.Rational(rng.randint(-10**40, 10**40), rng.randint(10**39, 10**40)),
                           sp.Float(rng.uniform(-3, 3), 17), sp.pi])
    kind = rng.choice(["add", "mul", "pow", "sin", "cos", "sqrt", "atan"] + (["exp"] if depth < 3 else []))
    a = _random_tree(rng, symbols, depth - 1)
    if kind == "add":
        return a + _random_tree(rng, symbols, depth - 1)
    if kind == "mul":
        return a * _random_tree(rng, symbols, depth - 1)
    if kind == "pow":
        return a ** rng.randint(1, 3)
    if kind == "sqrt":
        return sp.sqrt(a)
    return getattr(sp, kind)(a)


def test_tree_value_is_sympys_value():
    rng = random.Random(5)
    x, y, z = sp.symbols("x y z", real=True)
    for _ in range(300):
        e = _random_tree(rng, [x, y, z])
        point = {x: rng.uniform(0.3, 1.7), y: rng.uniform(-1.7, -0.3), z: rng.uniform(0.3, 1.7)}
        want = complex(e.xreplace({s: sp.Float(v, 30) for s, v in point.items()}).evalf(30))
        got = tree_value(e, point)
        assert abs(got - want) <= 1e-9 * max(1.0, abs(want)), (e, got, want)


def test_floating_kinetic_energy_check_refuses_a_wrong_energy():
    d = derive_equations(load_model(import_urdf(random_chain(1, 3), parameters="numeric")[0]))
    assert d.algebra == "floating-point polynomial ring"
    assert d.checks.kinetic_energy_matches_velocities
    K = d.kinetic_energy  # (a ring of the derivation's kind)
    A = algebra_for([K], [], sorted(K.free_symbols, key=str), "polynomial", floating=True)
    Kx = A.to(K)
    value = lambda point: complex(K.xreplace({s: sp.Float(v) for s, v in point.items()}))  # noqa: E731
    assert A.agrees(lambda: K, Kx, K, value)
    assert not A.agrees(lambda: K, Kx, K, lambda point: value(point) * (1 + 1e-6))
