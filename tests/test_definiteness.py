"""How M(q) > 0 is decided, and that the answer says what it is: proved (by construction, by a
kinematic tree's structure, by Sylvester's criterion), checked at N configurations, or refuted."""

from __future__ import annotations

import sympy as sp

from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.model import load_model
from lagrangelab.core.model.urdf import import_urdf
from lagrangelab.core.symbolic.properties import (
    CHECK_CONFIGURATIONS,
    positive_definite,
    tree_positive_definite,
)
from shared import shared_service
from urdf_random import random_chain


def _derived(data):
    return shared_service().derive(data)


def test_a_tree_is_proved_by_its_structure():
    model, _ = import_urdf(random_chain(3, 3, aligned=False), "numeric")
    props = _derived(model).properties
    assert props["mass_matrix_positive_definite"] is True
    evidence = props["mass_matrix_positive_definite_evidence"]
    assert evidence["status"] == "proved" and "structure" in evidence["method"]


def test_symbolic_products_of_inertia_are_an_assumption_said_aloud():
    model, _ = import_urdf(random_chain(3, 2, aligned=True), "symbolic")
    m = load_model(model)
    text = tree_positive_definite(m.tree, m.parameters)
    assert text is not None and "taken positive definite" in text


def test_a_massless_revolute_child_gives_no_structural_proof():
    model, _ = import_urdf(random_chain(3, 2, aligned=True), "numeric")
    model["links"][1].pop("inertial")
    m = load_model(model)
    assert tree_positive_definite(m.tree, m.parameters) is None


def test_too_large_for_sylvester_is_checked_not_proved():
    d = _derived(builtin_data("two_link_arm"))
    m = d.model
    pd = positive_definite(d.mass_matrix, m.q, m.parameters, terms=10**6)
    assert pd.status == "checked" and pd.value == "unknown"
    assert pd.configurations == CHECK_CONFIGURATIONS + 9  # the random ones and the 3² grid
    assert positive_definite(d.mass_matrix, m.q, m.parameters, psd_by_construction=True).status == "proved"  # small: Sylvester


def test_an_indefinite_matrix_is_refuted_with_its_configuration():
    q = sp.symbols("q1 q2", real=True)
    M = sp.Matrix([[1, sp.cos(q[1]) * 2], [sp.cos(q[1]) * 2, 1]])
    pd = positive_definite(M, q, {}, terms=10**6)
    assert pd.status == "refuted" and pd.value is False and "q = (" in pd.method
