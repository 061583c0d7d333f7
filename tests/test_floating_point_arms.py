"""Arbitrary-axis chains (``urdf_random.random_chain``: joint axes and rpy of any direction) whose
constant rotations are rational stand-ins of hundreds of digits for irrational numbers are derived
in the floating-point polynomial ring, checked against pinocchio (M(q) and h(q, q̇) = C q̇ + g to
1e-9 relative), and every step after the kinematics says that it computed in floating point and to
which tolerances. Models with exact numbers keep exact rationals (the golden answers of the
built-ins are ``tests/test_golden.py``'s)."""

from __future__ import annotations

import random

import pytest
import sympy as sp

from lagrangelab.core.model.builtin import load_builtin
from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.symbolic.derivation import STEP_IDS, derive_equations
from lagrangelab.core.symbolic.trig_ring import APPROXIMATE_DIGITS, TrigRing, approximate_constants
from urdf_published import pinocchio_disagreement, published_arm, written_back
from urdf_random import random_chain


def test_arbitrary_axis_chain_in_floating_point_agrees_with_pinocchio_and_says_so():
    text = random_chain(0, 4)
    d = derive_equations(load_model(import_urdf(text, parameters="numeric")[0]))
    assert d.algebra == "floating-point polynomial ring"
    checks = d.checks
    assert all(getattr(checks, k) for k in ("gravity_matches_potential", "kinetic_energy_matches_velocities",
                                            "mass_matrix_constructions_agree", "dalembert_matches", "canonical_matches"))
    err_M, err_h = pinocchio_disagreement(text, d)
    assert err_M < 1e-9 and err_h < 1e-9, (err_M, err_h)
    texts = {st.id: st.text for st in d.steps}
    assert set(STEP_IDS) <= set(texts)
    assert "floating point" not in texts["kinematics"]
    first = texts["virtual_displacements"]
    assert "double-precision floating point" in first and "1e-13" in first and "1e-10" in first
    assert "more than 30 digits" in first
    for sid in STEP_IDS[2:]:
        assert "floating point" in texts[sid], sid
    assert any(isinstance(a, sp.Float) for a in d.mass_matrix[0, 0].atoms(sp.Number))


@pytest.mark.parametrize("model", ["six_axis_arm", "elbow_arm", "published_arm(1, 3)"])
def test_models_with_exact_numbers_stay_exact(model):
    """Round numbers and quarter turns (the built-ins, a published-style arm whose rounded turns
    are snapped): exact rationals, no floating point said or used."""
    if model.startswith("published"):
        text = published_arm(1, 3, prismatic=1)
        m = load_model(import_urdf(text, parameters="numeric")[0])
    else:
        m = load_builtin(model)
    d = derive_equations(m)
    assert "floating" not in d.algebra
    assert not any("floating point" in st.text for st in d.steps)
    assert not any(isinstance(a, sp.Float) for a in d.mass_matrix.atoms(sp.Number))
    if model.startswith("published"):
        err_M, err_h = pinocchio_disagreement(written_back(text), d)
        assert err_M < 1e-9 and err_h < 1e-9


def test_approximate_constants_by_their_digits():
    x = sp.Symbol("x")
    assert not approximate_constants([sp.Rational(621, 2000) * x, sp.Rational(10**APPROXIMATE_DIGITS - 1, 7)])
    assert approximate_constants([x + sp.Rational(1, 10**APPROXIMATE_DIGITS + 1)])


def test_floating_ring_drops_rounding_residue_and_decides_identities_to_its_tolerance():
    q1, q2, l = sp.symbols("q1 q2 l", real=True)
    e = sp.Float(0.3) * l * sp.sin(q1) * sp.cos(q2) + sp.Float(1.7) * sp.cos(q1) ** 2
    R = TrigRing.build([e], floating=True)
    assert R is not None and R.floating
    x = R.to(e)
    one = R.to(sp.sin(q1) ** 2 + sp.cos(q1) ** 2)
    assert len(one) == 1  # s² = 1 − c², the c² terms cancelled
    third = R.to(sp.Float(1) / 3)
    residue = R.sum([R.mul(R.mul(x, third), R.to(sp.Integer(3))), R.scale(x, sp.Integer(-1))])
    assert R.negligible(residue)
    assert not R.negligible(R.to(sp.Float(1e-6) * l))  # small is not zero
    point = {q1: 0.4, q2: -1.1, l: 0.7}
    assert abs(R.evaluate(R.mul(x, x), point)[0] - float((e * e).xreplace(point))) < 1e-12


def test_back_builds_the_canonical_tree():
    """The ring's conversion back to sympy (each product made in Mul's canonical factor order
    without flattening) is the tree ``sp.Add(*(sp.Mul(c, *g^e)))`` node for node, exact and
    floating."""
    q = sp.symbols("q1:4", real=True)
    l, qd = sp.Symbol("l", positive=True), sp.Symbol("q1_dot", real=True)
    rng = random.Random(3)

    def element() -> sp.Expr:
        out = 1 - sp.sin(q[0])
        for _ in range(30):
            t = sp.Rational(rng.randint(-9, 9), rng.randint(1, 9)) * l ** rng.randint(0, 2) * qd ** rng.randint(0, 2)
            for a in q:
                t *= sp.sin(a) ** rng.randint(0, 3) * sp.cos(a) ** rng.randint(0, 4)
            out += t
        return out

    for floating in (False, True):
        es = [element() for _ in range(4)]
        R = TrigRing.build(es, floating=floating)
        assert R is not None
        for e in es:
            x = R.to(e)
            want = sp.Add(*[sp.Mul(R.R.domain.to_sympy(c), *[g ** k for g, k in zip(R._meanings, mon)]) for mon, c in x.terms()])
            assert sp.srepr(R.back(x)) == sp.srepr(want)
