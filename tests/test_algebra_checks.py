"""The derivation's checks in the polynomial ring (a spatial chain): D'Alembert's balance at
random states (and that it can fail), the regressor read from the ring's terms reproducing the
equations, against sympy evaluating the printed Y and Θ. The chain is derived once for the module
(up to D'Alembert's step, which is idempotent: it sets its check and returns its step)."""

from __future__ import annotations

import random

import pytest
import sympy as sp

from lagrangelab.core import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.symbolic.derivation import Derivation, basis_of
from lagrangelab.core.symbolic.steps import COMPUTE_ORDER, Work
from lagrangelab.core.symbolic.steps_dalembert import _dalembert_numeric, dalembert
from urdf_random import random_chain


def _work_until_dalembert() -> Work:
    """A five-revolute spatial chain (the polynomial basis), derived up to D'Alembert's step."""
    data, _ = import_urdf(random_chain(2, 5, aligned=True, prismatic=None), "numeric")
    model = load_model(data)
    d = Derivation(model=model)
    d.trig_basis = basis_of(model)
    w = Work(d, sorted(model.mass_symbols, key=str))
    for fn in COMPUTE_ORDER[:COMPUTE_ORDER.index(dalembert)]:
        fn(w)
    return w


@pytest.fixture(scope="module")
def work() -> Work:
    """The module's chain, derived up to D'Alembert's step (the regressor test finishes it)."""
    return _work_until_dalembert()


def test_dalembert_at_random_states_in_the_polynomial_ring(work: Work):
    w = work
    A, m, n = w.alg, w.m, w.m.n
    assert A.name == "polynomial ring"
    ci = [A.sum([*(A.scale(w.x.Mx[k][j], m.qdd[j]) for j in range(n)), *(A.scale(w.x.Cx[k][j], m.qd[j]) for j in range(n))])
          for k in range(n)]
    assert _dalembert_numeric(w, ci)
    wrong = list(ci)
    wrong[2] = wrong[2] + A.scale(A.to(sp.cos(m.q[1])), m.qd[0] * m.qd[1] / 1000)  # a small Coriolis error
    assert not _dalembert_numeric(w, wrong)
    text = dalembert(w)[0].text
    assert w.d.checks.dalembert_matches and "random configurations" in text


def test_ring_regressor_reproduces_the_printed_equations(work: Work):
    """Y Θ (sympy, as printed) equals the equations (sympy, as printed) at random states."""
    w = work
    for fn in COMPUTE_ORDER[COMPUTE_ORDER.index(dalembert):]:
        fn(w)
    d, m = w.d, w.m
    assert d.properties["regressor_reproduces_equations"]
    rng = random.Random(3)
    syms = sorted(set().union(*(e.free_symbols for e in d.equations)) | d.regressor_Y.free_symbols | d.regressor_theta.free_symbols, key=str)
    for _ in range(2):
        point = {s: sp.Float(rng.uniform(-1.5, 1.5), 30) for s in syms}
        lhs = (d.regressor_Y.xreplace(point) * d.regressor_theta.xreplace(point))
        for k in range(m.n):
            ref = d.equations[k].xreplace(point)
            assert abs(sp.N(lhs[k] - ref, 25)) <= 1e-15 * (1 + abs(sp.N(ref)))
