"""The memoised printers of the derivation JSON print exactly what sympy's own printers print.

``serialize.Printers`` remembers every subexpression it printed (a derivation repeats the
entries of M inside C, the canonical form and the regressor), which made the JSON of a
six-link arm 3.7x faster; the memo must never change a character.
"""

from __future__ import annotations

import pytest
import sympy as sp

from lagrangelab.app.service import ModelService
from lagrangelab.core.model.expressions import to_sympy_string
from lagrangelab.core.output.serialize import Printers


@pytest.mark.parametrize("model_id", ["three_link_arm", "cart_pole", "differential_drive"])
def test_memoised_printing_equals_sympy_printing(model_id: str, service: ModelService) -> None:
    d = service.derive(model_id)
    names = d.model.latex_names
    printers = Printers(names)  # one for the whole derivation, so later prints hit the memo
    values = [e.rhs for s in d.steps for e in s.equations]
    values += [d.mass_matrix, d.coriolis_matrix, d.gravity_vector, d.kinetic_energy, *d.equations]
    for value in values + values:  # the second pass is all memo hits
        assert printers.latex(value) == sp.latex(value, symbol_names=names)
        items = list(value) if isinstance(value, sp.MatrixBase) else [value]
        for item in items:
            assert printers.sympy(item) == to_sympy_string(item)


def test_equal_subexpressions_in_different_contexts_keep_their_parentheses() -> None:
    x, y = sp.symbols("x y")
    inner = x + y
    printers = Printers({})
    for expr in (inner, 2 * inner, inner**2, sp.sin(inner), -inner, inner / (x - y), sp.sin(inner)**2):
        assert printers.latex(expr) == sp.latex(expr)
        assert printers.sympy(expr) == to_sympy_string(expr)


@pytest.mark.parametrize("after", [{}, {"seconds": 0.5, "display": {"a": [1, 2]}}])
@pytest.mark.parametrize("n_steps", [0, 1, 3])
def test_an_answer_with_steps_printed_elsewhere_is_the_json_of_the_whole(after: dict, n_steps: int) -> None:
    """``answer_text`` writes steps that are JSON texts already (printed by the step printer) in
    as they are: the bytes ``compact_json`` makes of the same answer with those steps as values."""
    from lagrangelab.core.output.serialize import answer_text, compact_json

    steps = [{"id": f"s{i}", "equations": [{"latex": "\\frac{1}{2}", "note": "é"}]} for i in range(n_steps)]
    whole = {"model": "m", "title": "T", "steps": steps} | after
    mixed = whole | {"steps": [compact_json(s) if i % 2 == 0 else s for i, s in enumerate(steps)]}
    assert answer_text(mixed) == compact_json(whole)
