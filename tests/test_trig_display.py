"""The display forms a polynomial ring reads from its terms (``core/symbolic/trig_display.py``)
are the trees the expression-tree route makes of the expanded sum: ``simplify.display`` (the terms
grouped by the masses) and ``simplify.factor_groups`` of that (each group's common state factor
pulled out), ``srepr`` for ``srepr``. Checked on every element a derivation shows (exact and
floating-point rings, symbolic and numeric URDF arms, a built-in), and on random elements; the
answers print the same bytes either way."""

from __future__ import annotations

import random
import re

import pytest
import sympy as sp

from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.output.outline import Display
from lagrangelab.core.symbolic import trig_ring
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.simplify import display, factor_groups
from lagrangelab.core.symbolic.trig_display import collected, factored
from lagrangelab.core.symbolic.trig_ring import TrigRing
from urdf_random import random_chain


def _aligned_arm(n: int) -> str:
    """A UR-like serial arm written here: revolute joints about z, y, y, y, z, y…, link offsets
    along two axes, diagonal inertias with the centres of mass off the joint axes."""
    axes = ["0 0 1", "0 1 0", "0 1 0", "0 1 0", "0 0 1", "0 1 0"]
    links = ['<link name="base"/>']
    joints = []
    for k in range(n):
        links.append(f'<link name="l{k}"><inertial><origin xyz="0 {0.01 * (k + 1)} {0.1 + 0.02 * k}"/>'
                     f'<mass value="{2.5 - 0.3 * k}"/><inertia ixx="{0.01 + k * 0.002}" ixy="0" ixz="0" '
                     f'iyy="{0.012 + k * 0.001}" iyz="0" izz="{0.004 + k * 0.001}"/></inertial></link>')
        parent = "base" if k == 0 else f"l{k - 1}"
        joints.append(f'<joint name="j{k}" type="revolute"><parent link="{parent}"/><child link="l{k}"/>'
                      f'<origin xyz="0 {0.05 * (k % 2)} {0.2 + 0.05 * k}"/><axis xyz="{axes[k % 6]}"/>'
                      f'<limit lower="-3" upper="3" effort="10" velocity="1"/></joint>')
    return f'<robot name="aligned">{"".join(links)}{"".join(joints)}</robot>'


#: models derived in a polynomial ring: exact with numbers (the built-in), in floating point with
#: symbols (unsnapped turns), exact with symbols (a UR-like arm)
MODELS = {
    "six_axis_arm": lambda: builtin_data("six_axis_arm"),
    "random_chain(0, 3) symbolic": lambda: import_urdf(random_chain(0, 3), parameters="symbolic")[0],
    "aligned arm of 5 symbolic": lambda: import_urdf(_aligned_arm(5), parameters="symbolic")[0],
}


def _same(got: sp.Expr, want: sp.Expr) -> bool:
    return got == want and sp.srepr(got) == sp.srepr(want)


def _printed(spec: dict, monkeypatch: pytest.MonkeyPatch, calls: list | None = None, trees: bool = False) -> bytes:
    """The full answer of ``spec`` derived and printed (a polynomial ring's: asserted), its
    derivation times left out; ``calls`` gets the ring's display requests (ring, element,
    collect_by, keep or None); ``trees``: made on the expression trees."""
    with monkeypatch.context() as patched:
        for name in ("display_terms", "factored_terms"):
            real = getattr(TrigRing, name)

            def recorded(self, p, collect_by, *keep, _real=real):
                if calls is not None:
                    calls.append((self, p, tuple(collect_by), set(keep[0]) if keep else None))
                return None if trees else _real(self, p, collect_by, *keep)

            patched.setattr(TrigRing, name, recorded)
        d = derive_equations(load_model(spec))
        assert "polynomial ring" in d.algebra
        text = Display.of(d).text("full")
    return re.sub(rb'"seconds":[-0-9.e]+', b"", text)


#: the UR-like arm (10-20 s a case) in the reference run
_SLOW = {"aligned arm of 5 symbolic"}


def _cases(names: list[str]) -> list:
    return [pytest.param(n, marks=pytest.mark.reference) if n in _SLOW else n for n in names]


@pytest.mark.parametrize("name", _cases(list(MODELS)))
def test_every_shown_element_reads_as_its_tree(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list = []
    _printed(MODELS[name](), monkeypatch, calls)
    assert calls
    if "symbolic" in name:  # (masses to collect by)
        assert any(len(p) > 1 and cb for _, p, cb, _ in calls)
    if "symbolic" in name:  # (their Coriolis entries are factored)
        assert any(keep is not None and len(p) > 1 for _, p, _, keep in calls)
    for ring, p, collect_by, keep in calls:
        tree = display(ring.back(p), collect_by)
        if keep is None:
            assert _same(collected(ring, p, collect_by), tree), p
        else:
            assert _same(factored(ring, p, collect_by, keep), factor_groups(tree, keep)), p


@pytest.mark.parametrize("name", _cases(["random_chain(0, 3) symbolic", "aligned arm of 5 symbolic"]))
def test_the_answer_prints_the_same_bytes_as_from_trees(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    assert _printed(MODELS[name](), monkeypatch) == _printed(MODELS[name](), monkeypatch, trees=True)


@pytest.mark.parametrize("floating", [False, True])
def test_random_elements_read_as_their_trees(floating: bool) -> None:
    rng = random.Random(5 + floating)
    q = list(sp.symbols("q1:4", real=True))
    m = list(sp.symbols("m1:4", positive=True))
    l, x, qd = sp.symbols("l x q1_dot", real=True)
    ring = TrigRing(q, [*m, l, x, qd, *q], floating)
    keep = {*m, l}
    for _ in range(60):
        terms = []
        for _ in range(rng.randint(1, 20)):
            c = rng.choice([sp.Rational(rng.randint(-9, 9) or 1, rng.randint(1, 9)), sp.Integer(1), sp.Integer(-1), sp.Integer(2)])
            t = c * sp.Mul(*rng.sample(m, rng.choice([0, 1, 1, 1, 2]))) * l ** rng.randint(0, 2) * qd ** rng.randint(0, 2)
            t *= sp.sin(rng.choice(q)) ** rng.randint(0, 2) * sp.cos(rng.choice(q)) ** rng.randint(0, 3) * x ** rng.randint(0, 1)
            if rng.random() < 0.1:
                t *= rng.choice(m) ** 2
            terms.append(t)
        p = ring.to(sp.Add(*terms))
        for collect_by in (tuple(m), (m[0],), ()):
            tree = display(ring.back(p), collect_by)
            assert _same(collected(ring, p, collect_by), tree), p
            assert _same(factored(ring, p, collect_by, keep), factor_groups(tree, keep)), p


def test_the_ring_reads_its_display_forms_from_the_terms() -> None:
    """What ``RingAlgebra`` asks the ring for is answered, never None (the tree route is left to
    the rings that need it)."""
    q1, m1, l = sp.symbols("q1 m1 l")
    ring = TrigRing([q1], [m1, l, q1])
    p = ring.to(m1 * l * sp.cos(q1) + m1 * l ** 2)
    assert ring.display_terms(p, (m1,)) == m1 * (l * sp.cos(q1) + l ** 2)
    assert trig_ring.TrigRing.factored_terms(ring, p, (m1,), {m1, l}) is not None


def test_equal_elements_share_their_display_trees() -> None:
    """An element shown twice (the canonical form's entries are the Euler-Lagrange equations',
    the regressor's the dynamics') gets the same tree, factored or not, and one term in two
    elements is one object: the printers' memos then find them by identity, not by comparing
    equal trees node by node. The forms are those of the tree route all the same."""
    from lagrangelab.core.symbolic.algebra import RingAlgebra

    q1, q2, m1, m2, l = sp.symbols("q1 q2 m1 m2 l")
    ring = TrigRing([q1, q2], [m1, m2, l, q1, q2])
    alg = RingAlgebra(ring)
    e = m1 * l * sp.cos(q1) * sp.sin(q2) + m1 * l ** 2 + m2 * l * sp.cos(q1) * sp.sin(q2)
    a, b = ring.to(e), ring.to(sp.expand(e))  # (two elements, equal term for term)
    assert a is not b
    keep = {m1, m2, l}
    assert alg.factored(a, (m1, m2), keep) is alg.factored(b, (m1, m2), keep)
    assert _same(alg.factored(a, (m1, m2), keep), factor_groups(display(ring.back(a), (m1, m2)), keep))
    assert alg.display(a, (m1, m2)) is alg.display(b, (m1, m2))
    assert alg.factored(a, (m1,), keep) is not alg.factored(a, (m1, m2), keep)  # (another collecting)
    other = ring.to(m1 * l * sp.cos(q1) * sp.sin(q2) - q1 * l)
    shared = {id(t) for t in sp.Add.make_args(ring.back(a))} & {id(t) for t in sp.Add.make_args(ring.back(other))}
    assert len(shared) == 1  # m1*l*cos(q1)*sin(q2), made once
