"""Arms in the style of published URDFs (``urdf_published.py``: four-digit lengths, quarter turns
rounded to 1.5708 and -3.1416, six- and seven-digit full inertia tensors, a fixed flange and tool
merged into the last link, a prismatic joint), derived with numeric parameters and checked
against pinocchio on the file as the importer read it (the rounded turns written back as the
multiples of pi/2 they were snapped to): M(q) and h(q, q̇) = C q̇ + g to 1e-9 relative.

The 6- and 7-joint arms (the sizes that made published files slow) are in the reference set
(``pytest -m reference``); the default run derives a 3-joint one, and a 3-joint one with two
gripper fingers (one a mimic of the other, the Panda's structure). The polynomial ring's reduction
s² = 1 − c² and its sums, which made them slow, are checked here against sympy directly."""

from __future__ import annotations

import random

import pytest
import sympy as sp

from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.trig_ring import TrigRing
from urdf_published import pinocchio_disagreement, published_arm, written_back

#: (seed, joints, prismatic joint)
CASES = [(1, 3, 1), (0, 6, None), (0, 7, None), (2, 7, 2)]
REFERENCE = {(0, 6, None), (0, 7, None), (2, 7, 2)}


@pytest.mark.parametrize("case", [pytest.param(c, marks=[pytest.mark.reference] if c in REFERENCE else [],
                                                id=f"seed{c[0]}-{c[1]}dof{'-prismatic' if c[2] is not None else ''}") for c in CASES])
def test_published_style_arm_agrees_with_pinocchio(case):
    seed, n, prismatic = case
    text = published_arm(seed, n, prismatic=prismatic)
    data, warnings = import_urdf(text, parameters="numeric")
    assert any("snapped" in w for w in warnings)  # the rounded turns were snapped, and said
    d = derive_equations(load_model(data))
    assert d.algebra.endswith("ring")
    err_M, err_h = pinocchio_disagreement(written_back(text), d)
    assert err_M < 1e-9 and err_h < 1e-9, (err_M, err_h)


@pytest.mark.parametrize("case", [pytest.param((1, 3), id="seed1-3dof-fingers"),
                                  pytest.param((0, 7), id="seed0-7dof-fingers", marks=[pytest.mark.reference])])
def test_arm_with_mimic_fingers_agrees_with_pinocchio(case):
    """A gripper on the tool (the Panda's structure): two prismatic fingers, leaves of the tree,
    the second a ``<mimic>`` of the first, imported as the holonomic constraint q_f2 = q_f1.
    M, h = C q̇ + g of all n + 2 coordinates (the constraint adds only Aᵀλ) against pinocchio,
    which reads the mimic joint as a joint of its own; the constraint's row A = ∂h/∂q."""
    seed, n = case
    text = published_arm(seed, n, fingers=True)
    data, warnings = import_urdf(text, parameters="numeric")
    assert any("mimics 'finger_joint1'" in w for w in warnings)
    d = derive_equations(load_model(data))
    q = d.model.q
    assert len(q) == n + 2 and d.constraint_matrix is not None
    assert list(d.constraint_matrix) == [0] * n + [-1, 1] and d.checks.canonical_matches
    err_M, err_h = pinocchio_disagreement(written_back(text), d)
    assert err_M < 1e-9 and err_h < 1e-9, (err_M, err_h)
    # each finger's rate enters only its own row and column and its ancestors' (no body moves with both)
    assert d.mass_matrix[n, n + 1] == 0 and d.mass_matrix[n + 1, n] == 0


@pytest.mark.reference
def test_literal_file_arm_agrees_with_pinocchio():
    """``snap: false`` keeps the file's rounded turns (-1.570796, 1.5708, 3.1416): the 7-joint arm
    then agrees with pinocchio on the literal file to 1e-9 (issue 23: a rotation 3.3e-7 off, from a
    rational tangent of denominator below 10⁶, made M differ by 1.3e-8)."""
    text = published_arm(8, 7, prismatic=4)
    data, warnings = import_urdf(text, parameters="numeric", snap=False)
    assert not any("snapped" in w for w in warnings)
    err_M, err_h = pinocchio_disagreement(text, derive_equations(load_model(data)))
    assert err_M < 1e-9 and err_h < 1e-9, (err_M, err_h)

def test_polynomial_ring_reduction_and_sums_equal_sympy():
    """High powers of sin reduced by s² = 1 − c² (binomially, term by term), products and sums of
    many elements: the ring's results equal sympy's expansion at random points."""
    q = sp.symbols("q1:4", real=True)
    l = sp.Symbol("l", positive=True)
    rng = random.Random(7)

    def element() -> sp.Expr:
        out = sp.Integer(0)
        for _ in range(6):
            t = sp.Rational(rng.randint(-9, 9), rng.randint(1, 9)) * l ** rng.randint(0, 2)
            for a in q:
                t *= sp.sin(a) ** rng.randint(0, 5) * sp.cos(a) ** rng.randint(0, 3)
            out += t
        return out

    es = [element() for _ in range(4)]
    R = TrigRing.build(es)
    assert R is not None
    xs = [R.to(e) for e in es]
    for x in xs:
        assert all(mon[i] < 2 for mon in x for i in range(len(q)))  # each sine to the first power at most
    product, total = R.mul(xs[0], xs[1]), R.sum(xs)
    assert R.sum([xs[0], R.scale(xs[0], sp.Integer(-1))]) == R.zero
    for _ in range(3):
        point = {s: rng.uniform(-2, 2) for s in (*q, l)}
        for got, want in ((R.back(product), es[0] * es[1]), (R.back(total), sum(es))):
            assert abs(float(got.xreplace(point)) - float(want.xreplace(point))) < 1e-9 * (1 + abs(float(want.xreplace(point))))
