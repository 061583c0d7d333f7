"""The optional parts of a derivation come from the extension registry, never from if-checks.

The derivation, the check targets and the JSON sections loop over
:data:`lagrangelab.core.symbolic.extensions.EXTENSIONS`; a new entry (here a toy one) gets its
steps run, its targets checked and its section written without touching any of them.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
import sympy as sp

from lagrangelab.core.model.builtin import load_builtin
from lagrangelab.core.model.model import Model
from lagrangelab.core.output import sections
from lagrangelab.core.output.forms import expr_json
from lagrangelab.core.output.serialize import derivation_json
from lagrangelab.core.symbolic import derivation, extensions
from lagrangelab.core.symbolic.check import TARGETS, check_answer, resolve_target
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.records import Equation, Step


def test_every_extension_has_a_json_section_and_listed_targets() -> None:
    names = [ext.name for ext in extensions.EXTENSIONS]
    assert names == ["speeds", "planar_body"]
    assert set(names) <= set(sections.JSON_SECTIONS)
    for ext in extensions.EXTENSIONS:
        assert set(ext.target_names) <= set(TARGETS)


@pytest.mark.parametrize(("model_id", "applied"), [
    ("pendulum", []), ("mobile_robot", ["speeds", "planar_body"]),
])
def test_the_results_of_the_extensions_that_apply(model_id: str, applied: list[str]) -> None:
    model = load_builtin(model_id)
    assert [e.name for e in extensions.EXTENSIONS if e.applies(model)] == applied
    d = derive_equations(model)
    assert list(d.extensions) == applied
    assert not hasattr(d, "speeds") and not hasattr(d, "body_frame")  # asked of the registry, never of the record
    out = derivation_json(d)
    assert ("speeds" in out) == ("speeds" in applied) and ("body_frame" in out) == ("planar_body" in applied)


def test_records_are_frozen() -> None:
    eq = Equation.named("M_11", sp.Integer(1))
    assert eq.lhs_latex == "M_{11}"
    st = Step("s", "t", "x", [eq])
    with pytest.raises(dataclasses.FrozenInstanceError):
        st.seconds = 1.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        eq.rhs = 2  # type: ignore[misc]


class _TwiceKinetic:
    """A toy extension for one-coordinate models: 2K as a step, a target and a JSON section."""

    name = "twice_kinetic"
    target_names = ("twice_kinetic_energy",)

    def applies(self, model: Model) -> bool:
        return model.n == 1

    def derive(self, d: Any) -> sp.Expr:
        return 2 * d.kinetic_energy

    def steps(self, d: Any, result: sp.Expr) -> list[Step]:
        return [Step("twice_kinetic", "Twice the kinetic energy", "2K.", [Equation.named("K2", result)])]

    def targets(self, result: sp.Expr) -> dict[str, Any]:
        return {"twice_kinetic_energy": result}


def test_a_registered_extension_is_run_checked_and_written(monkeypatch: pytest.MonkeyPatch) -> None:
    registry = (*extensions.EXTENSIONS, _TwiceKinetic())
    for module in (derivation, extensions, sections):
        monkeypatch.setattr(module, "EXTENSIONS", registry)
    monkeypatch.setitem(sections.JSON_SECTIONS, "twice_kinetic",
                        lambda d, result, printers: {"twice_kinetic": expr_json(result, printers)})
    d = derive_equations(load_builtin("pendulum"))
    assert d.steps[-1].id == "twice_kinetic" and list(d.extensions) == ["twice_kinetic"]
    assert sp.simplify(resolve_target(d, "twice_kinetic_energy") - 2 * d.kinetic_energy) == 0
    assert check_answer(d, "twice_kinetic_energy", "m*l**2*theta_dot**2").correct
    out = derivation_json(d)
    assert out["twice_kinetic"]["sympy"] == out["steps"][-1]["equations"][0]["sympy"]
    two = derive_equations(load_builtin("two_link_arm"))
    assert "twice_kinetic" not in two.extensions and "twice_kinetic" not in derivation_json(two)
