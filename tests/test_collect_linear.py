"""``collect_linear`` (terms grouped by the one mass or inertia they are linear in) gives the very
tree it gave when each group's terms were divided by the symbol (``term / sym``): ``==`` and
``srepr``, on random expanded sums with rational and float coefficients."""

from __future__ import annotations

import random

import pytest
import sympy as sp

from lagrangelab.core.symbolic import simplify
from lagrangelab.core.symbolic.simplify import collect_linear


def test_collect_linear_is_the_dividing_route(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = random.Random(11)
    q = sp.symbols("q1:4", real=True)
    m = sp.symbols("m1:4", positive=True)
    l, x = sp.symbols("l x", real=True)
    for _ in range(200):
        terms = []
        for _ in range(rng.randint(1, 25)):
            c = rng.choice([sp.Rational(rng.randint(-9, 9) or 1, rng.randint(1, 9)), sp.Float(rng.uniform(-5, 5), 17), sp.Integer(1),
                            sp.Integer(-1)])
            t = c * sp.Mul(*rng.sample(m, rng.randint(0, 2))) * l ** rng.randint(0, 2)
            t *= sp.sin(rng.choice(q)) ** rng.randint(0, 2) * sp.cos(rng.choice(q)) ** rng.randint(0, 2)
            if rng.random() < 0.1:
                t *= rng.choice(m) ** 2
            if rng.random() < 0.05:
                t = rng.choice(m) * (x + l)
            terms.append(t)
        e = sp.Add(*terms)
        got = collect_linear(e, m)
        with monkeypatch.context() as patched:  # collect_linear as it was: each grouped term divided
            patched.setattr(simplify, "_without", lambda term, factors, sym: term / sym)
            want = collect_linear(e, m)
        assert got == want and sp.srepr(got) == sp.srepr(want), e
