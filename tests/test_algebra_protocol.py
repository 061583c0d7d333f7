"""One algebra interface: both rings implement :class:`.rings.Ring`, the three algebras (the
Fourier ring, the polynomial ring, expression trees) agree on the same operations, the steps
never ask which ring they compute in, and what the steps hand each other is a typed record."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import pytest
import sympy as sp

from lagrangelab.core.symbolic.algebra import ExprAlgebra, RingAlgebra, algebra_for, tree_algebra
from lagrangelab.core.symbolic.fourier_ring import FourierRing
from lagrangelab.core.symbolic.rings import Ring
from lagrangelab.core.symbolic.steps_work import Elements
from lagrangelab.core.symbolic.trig_ring import TrigRing

SYMBOLIC = Path(__file__).resolve().parents[1] / "server" / "lagrangelab" / "core" / "symbolic"
q1, q2, qd1 = sp.symbols("q1 q2 q1_dot", real=True)
l, m = sp.symbols("l m", positive=True)
E1 = l * sp.sin(q1) * sp.cos(q2) + q1
E2 = m * qd1 * sp.cos(q1) - sp.sin(q2) / 3
STATE, EXTRA = [q1, q2, qd1], [l, m, qd1]


def _algebras() -> dict[str, ExprAlgebra]:
    return {
        "fourier ring": algebra_for([E1, E2], STATE, EXTRA, "fourier"),
        "polynomial ring": algebra_for([E1, E2], STATE, EXTRA, "polynomial"),
        "expression trees": tree_algebra([E1, E2], STATE, EXTRA),
    }


def test_both_rings_implement_the_ring_protocol():
    fourier = FourierRing.build([E1, E2], STATE, EXTRA)
    poly = TrigRing.build([E1, E2], EXTRA)
    assert isinstance(fourier, Ring) and isinstance(poly, Ring)
    assert {fourier.name, poly.name} == {"fourier ring", "polynomial ring"}
    for ring in (fourier, poly):
        algebra = RingAlgebra(ring)
        assert algebra.name == ring.name and algebra.zero == ring.zero


def _value(e: sp.Expr, point: dict) -> float:
    return float(sp.sympify(e).xreplace({k: sp.Float(v, 30) for k, v in point.items()}))


@pytest.mark.parametrize("name", ["fourier ring", "polynomial ring", "expression trees"])
def test_the_three_algebras_agree_on_the_ring_operations(name):
    """Sum, product, scaling, derivative, equality, zero test, conversion back to sympy and
    evaluation at a point give the same mathematics in every algebra."""
    A = _algebras()[name]
    assert A.name == name
    a, b = A.to(E1), A.to(E2)
    point = A.random_point(11)
    assert {q1, q2, qd1, l, m} <= set(point)
    checks = {
        "product": (A.mul(a, b), E1 * E2),
        "sum": (A.sum([a, b, A.scale(b, sp.Rational(2, 3))]), E1 + sp.Rational(5, 3) * E2),
        "scale by a symbol": (A.scale(a, qd1), qd1 * E1),
        "derivative": (A.diff(A.mul(a, a), q1), sp.diff(E1 ** 2, q1)),
        "derivative by a rate": (A.diff(b, qd1), sp.diff(E2, qd1)),
    }
    for what, (x, ref) in checks.items():
        value, size = A.evaluate(x, point)
        assert math.isclose(value, _value(ref, point), rel_tol=1e-12, abs_tol=1e-12), what
        assert size >= abs(value) - 1e-12, what
        assert math.isclose(_value(A.back(x), point), _value(ref, point), rel_tol=1e-12, abs_tol=1e-12), what
    pythagoras = A.to(sp.sin(q1) ** 2 + sp.cos(q1) ** 2)
    assert A.equal(pythagoras, A.to(sp.Integer(1)))
    assert A.is_zero(A.sum([a, A.scale(a, -1)])) and not A.is_zero(a)
    assert not A.equal(a, b)
    assert A.agrees(lambda: sp.expand(E1 * E2), A.mul(a, b), A.back(A.mul(a, b)))
    for exact in (True, False):  # expanded in the ring, or at random states (a large M's K)
        assert A.agrees(lambda: E1 * E2, A.mul(a, b), A.back(A.mul(a, b)), exact=exact)
        assert not A.agrees(lambda: E1 * E2 + sp.Rational(1, 10**6) * E1, A.mul(a, b), A.back(A.mul(a, b)), exact=exact)


def _attributes(path: Path) -> set[str]:
    return {node.attr for node in ast.walk(ast.parse(path.read_text(), str(path))) if isinstance(node, ast.Attribute)}


def _names(path: Path) -> set[str]:
    return {node.id for node in ast.walk(ast.parse(path.read_text(), str(path))) if isinstance(node, ast.Name)}


def test_the_steps_never_ask_which_ring_they_compute_in():
    """No step module reads ``.fourier`` or ``.exact`` or names a ring class: what differs
    between the algebras is their own method (an AST scan of every steps*.py)."""
    modules = sorted(SYMBOLIC.glob("steps*.py"))
    assert len(modules) >= 6
    for path in modules:
        assert not _attributes(path) & {"fourier", "exact", "ring"}, path.name
        assert not _names(path) & {"FourierRing", "TrigRing", "RingAlgebra", "isinstance"}, path.name
    assert not _attributes(SYMBOLIC / "algebra.py") & {"fourier", "exact"}


def test_the_steps_hand_on_a_typed_record():
    """A misspelt element name is an error, not a new key of a dict."""
    x = Elements()
    x.Mx = [[1]]
    with pytest.raises(AttributeError):
        x.Mxx = [[1]]  # type: ignore[attr-defined]  # the typo the record refuses
    with pytest.raises(AttributeError):
        _ = x.mass_matrix  # type: ignore[attr-defined]
    assert not hasattr(x, "__dict__")


@pytest.mark.parametrize("builtin", ["two_link_arm", "three_link_arm"])
def test_a_large_mass_matrix_checks_its_kinetic_energy_at_random_states_and_says_so(builtin, monkeypatch):
    """Past KINETIC_EXACT_MAX_TERMS (here lowered to 0), K from the velocities is compared with
    ½ q̇ᵀ M q̇ at random states: the check still holds, and the mass-matrix step says how it was made."""
    from lagrangelab.core.model.builtin import load_builtin
    from lagrangelab.core.symbolic import steps_energy
    from lagrangelab.core.symbolic.derivation import derive_equations

    exact = derive_equations(load_builtin(builtin))
    monkeypatch.setattr(steps_energy, "KINETIC_EXACT_MAX_TERMS", 0)
    sampled = derive_equations(load_builtin(builtin))
    exact_text, sampled_text = (next(s.text for s in d.steps if s.id == "mass_matrix") for d in (exact, sampled))
    assert sampled.checks.kinetic_energy_matches_velocities and exact.checks.kinetic_energy_matches_velocities
    assert "random states" in sampled_text and "random states" not in exact_text
    assert sampled.mass_matrix == exact.mass_matrix
