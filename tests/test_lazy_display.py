"""Display forms made when printed (``core/symbolic/shown.py``): an outline that defers an entry
does not make its display form, and what it says of it (terms, nodes, summary, rounded) is what
the made form would give; the answers are the same bytes as from forms made beforehand; a form
not made pickles as its element and is made after unpickling to the same tree."""

from __future__ import annotations

import pickle
import re

import pytest
import sympy as sp

from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.output.answer_size import AnswerSize
from lagrangelab.core.output.forms import DEFER_NODES, Printers, _Scan, _tree_nodes
from lagrangelab.core.output.outline import Display
from lagrangelab.core.output.printed_steps import held_values, print_steps
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.shown import Shown, ShownMatrix
from urdf_random import random_chain

_CACHE: dict[str, object] = {}


def _model(name: str):
    if name == "random_chain(0, 4)":
        return load_model(import_urdf(random_chain(0, 4), parameters="numeric")[0])
    return load_model(builtin_data(name))


def _derived(name: str):
    return derive_equations(_model(name))


def _forms(d) -> list[Shown]:
    """The display forms the steps hold (each entry of a held matrix too)."""
    return [v for v in held_values(d.steps) if isinstance(v, Shown)]


def _without_seconds(text: bytes) -> bytes:
    return re.sub(rb'"seconds":[0-9.e-]+', b"", text)


@pytest.mark.parametrize("name", ["six_axis_arm", "random_chain(0, 4)"])
def test_outline_does_not_make_the_deferred_forms_and_says_what_the_made_form_would(name):
    lazy, eager = _derived(name), _derived(name)
    forms = _forms(lazy)
    deferred = [f for f in forms if f.plain() is not None and f.plain().nodes > DEFER_NODES]
    assert len(deferred) >= 5 and not any(f.made for f in forms)
    outline = Display.of(lazy).text("outline")
    assert not any(f.made for f in deferred)
    assert all(f.made for f in forms if f not in deferred)  # (the small ones are printed)
    for f in _forms(eager):  # the same derivation with every form made first: the outline's bytes are the same
        assert f.value is not None
    assert _without_seconds(Display.of(eager).text("outline")) == _without_seconds(outline)
    # and what the outline said of each deferred form is its made tree's (independently counted)
    for f in deferred:
        stats, tree = f.plain(), f.value
        scan = _Scan(tree)
        assert stats.terms == len(tree.args) and tree.is_Add
        assert stats.nodes == _tree_nodes(tree, {}) == sum(1 for _ in sp.preorder_traversal(tree))
        assert stats.symbols == scan.symbols and stats.functions == {k: frozenset(v) for k, v in scan.functions.items()}
        assert stats.rounded == (bool(scan.long) or scan.floats)
    assert any(f.made for f in deferred)  # (made now, by the comparison)


def test_a_part_makes_its_form_and_the_full_answer_is_unchanged():
    lazy, eager = _derived("six_axis_arm"), _derived("six_axis_arm")
    display = Display.of(lazy)
    display.text("outline")
    made_before = sum(f.made for f in _forms(lazy))
    part = display.part("steps/coriolis/equations/1/entries/0")
    assert "latex" in part and sum(f.made for f in _forms(lazy)) == made_before + 1
    for f in _forms(eager):
        assert f.value is not None
    assert _without_seconds(display.text("full")) == _without_seconds(Display.of(eager).text("full"))
    assert all(f.made for f in _forms(lazy))


def test_printing_ahead_does_not_make_the_deferred_forms():
    d = _derived("six_axis_arm")
    printed = print_steps(d.steps, Printers.for_model(d.model).outline())
    forms = _forms(d)
    assert any(not f.made for f in forms)
    assert all(f.made for f in forms if f.plain() is None or f.plain().nodes <= DEFER_NODES)
    assert len(printed.latex) == len(printed.sizes)


@pytest.mark.parametrize("name", ["six_axis_arm", "random_chain(0, 4)"])
def test_a_form_not_made_pickles_as_its_element_and_is_made_the_same_after(name):
    d = _derived(name)
    blob = pickle.dumps(d, protocol=pickle.HIGHEST_PROTOCOL)
    assert not any(f.made for f in _forms(d))  # (pickling made nothing)
    back = pickle.loads(blob)
    again = _forms(back)
    assert len(again) == len(_forms(d)) and not any(f.made for f in again)
    for a, b in zip(d.steps, back.steps, strict=True):
        for x, y in zip(a.equations, b.equations, strict=True):
            assert x.rhs == y.rhs  # the same tree, made in each
    assert back.coriolis_matrix == d.coriolis_matrix and back.christoffel == d.christoffel
    step = back.step("coriolis")
    assert isinstance(step.equations[1].rhs, sp.MatrixBase)  # rhs: the made matrix
    # a made form pickles as its tree
    f = _forms(d)[0]
    assert pickle.loads(pickle.dumps(f)) == f.value and isinstance(pickle.loads(pickle.dumps(f)), sp.Basic)


def test_a_model_collected_by_its_masses_makes_its_forms_when_printed():
    def derived():
        return derive_equations(load_model(import_urdf(random_chain(0, 2), parameters="symbolic")[0]))

    d = derived()
    lazy = _forms(d)
    assert lazy and all(f.plain() is None for f in lazy)  # (collected by the masses: its own tree decides)
    eager = derived()
    for f in _forms(eager):
        assert f.value is not None
    assert _without_seconds(Display.of(d).text("outline")) == _without_seconds(Display.of(eager).text("outline"))
    assert all(f.made for f in lazy)


def test_a_held_record_is_made_on_first_read_and_is_the_steps_form():
    d = _derived("six_axis_arm")
    held = d.form("coriolis_matrix")
    assert isinstance(held, ShownMatrix) and not any(f.made for f in held.entries)
    step_c = d.step("coriolis").equations[0]
    assert step_c.form is held  # (the step and the record hold the same forms: made once for both)
    C = d.coriolis_matrix
    assert isinstance(C, sp.MatrixBase) and C.shape == (6, 6) and C is held.value
    assert all(f.made for f in held.entries)
    # C q̇ + g + ... agrees with the equations' form at a random state (both made from the ring)
    m = d.model
    point = {s: sp.Rational(k + 3, 7) for k, s in enumerate([*m.q, *m.qd, *m.qdd])}
    lhs = (d.mass_matrix * sp.Matrix(m.qdd) + d.bias_vector).xreplace(point)
    rhs = sp.Matrix(d.equations).xreplace(point)
    assert all(abs(float(a - b)) < 1e-9 for a, b in zip(lhs, rhs, strict=True))
    assert d.christoffel[0][1][2] == d.christoffel[1][0][2]


@pytest.mark.parametrize("name", ["six_axis_arm", "random_chain(0, 4)"])
def test_the_estimate_of_a_form_not_made_is_that_of_its_made_tree(name):
    """:meth:`.answer_size.AnswerSize.held` reads from a form's element (exact, and floating
    point) what the estimate's pass finds on the tree ``ring.back(x)`` it would be made as."""
    d = _derived(name)
    size = AnswerSize(d.model)
    checked = 0
    for f in _forms(d):
        ring, x = f.plain_element()
        est = size.held(f)
        assert not f.made
        tree = ring.back(x)
        assert est[:3] == size._node(tree)[1:4]
        assert est[3] == len(x)
        assert tree == f.value  # (the form made is that tree)
        checked += 1
    assert checked > 50


def test_a_form_pickled_keeps_its_packed_terms_and_reads_the_same():
    """Pickling a derivation packs each form not made (:meth:`.TrigRing.pack`); the form then
    holds the packed terms, not the element (what a worker keeping the derivation holds), and
    its figures, its estimate and its made tree are those read from the element before."""
    d, fresh = _derived("six_axis_arm"), _derived("six_axis_arm")
    before = [(f.plain(), f.is_zero(), AnswerSize(d.model).held(f)) for f in _forms(d)]
    pickle.dumps(d, protocol=pickle.HIGHEST_PROTOCOL)
    forms = _forms(d)
    assert all(f._x is None and f._packed is not None for f in forms)
    assert [(f.plain(), f.is_zero(), AnswerSize(d.model).held(f)) for f in forms] == before
    assert not any(f.made for f in forms)
    assert [f.value for f in forms] == [f.value for f in _forms(fresh)]
