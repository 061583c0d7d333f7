"""The optional parts of a derivation come from the extension registry, never from if-checks.

The derivation, the check targets and the JSON sections loop over
:data:`lagrangelab.core.symbolic.extensions.EXTENSIONS`; a new entry (here a toy one) gets its
steps run, its targets checked and its section written without touching any of them, and
reaches the scene kind, the simulator's result aliases and the numeric answers' columns through
the registries of the layers above (``scene.hub.SCENE_SESSIONS``,
``core.numeric.extension_adapters``). No module outside the extensions themselves reads a
derivation's ``speeds`` or ``body_frame`` (an AST scan).
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy as sp

from lagrangelab.api.routes.simulate import _run_simulation
from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import load_builtin
from lagrangelab.core.model.model import Model
from lagrangelab.core.numeric import extension_adapters
from lagrangelab.core.numeric.inverse import inverse_dynamics
from lagrangelab.core.numeric.output import inverse_dynamics_csv
from lagrangelab.core.output import sections
from lagrangelab.core.output.forms import expr_json
from lagrangelab.core.output.serialize import derivation_json
from lagrangelab.core.symbolic import derivation, extensions
from lagrangelab.core.symbolic.check import TARGETS, check_answer, resolve_target
from lagrangelab.core.symbolic.derivation import derive_equations
from lagrangelab.core.symbolic.records import Equation, Step
from lagrangelab.scene import hub
from lagrangelab.scene.mechanism_scene import MechanismSession

PKG = Path(__file__).resolve().parents[1] / "server" / "lagrangelab"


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


class _ToyScene(MechanismSession):
    """The session a toy scene kind names (never built here)."""


class _Drawn(_TwiceKinetic):
    """The toy extension with a scene kind, a result alias and an extra numeric column."""

    simulator_form = None
    output_aliases = (("angles", "q"),)

    def scene_kind(self, d: Any, result: sp.Expr) -> str | None:
        return "toy_scene"

    def output_columns(self, d: Any, result: sp.Expr) -> dict[str, list[str]]:
        return {"twice_k": ["K2"]}


def _twice_k(num: Any, Q: Any, V: Any, tau: Any) -> dict[str, Any]:
    K, _ = num.energies(Q, V)
    return {"twice_k": 2 * K[:, None]}


def test_a_registered_extension_reaches_the_scene_and_the_numeric_answers(monkeypatch: pytest.MonkeyPatch) -> None:
    registry = (*extensions.EXTENSIONS, _Drawn())
    for module in (derivation, extensions, sections):
        monkeypatch.setattr(module, "EXTENSIONS", registry)
    monkeypatch.setitem(sections.JSON_SECTIONS, "twice_kinetic", lambda d, result, printers: {})
    monkeypatch.setitem(hub.SCENE_SESSIONS, "toy_scene", _ToyScene)
    monkeypatch.setitem(extension_adapters.SAMPLE_VIEWS, "twice_kinetic", _twice_k)
    svc = ModelService()  # its own cache: the derivations hold the toy's results
    d = svc.derive("pendulum")
    assert hub.session_kind(d) is _ToyScene and hub.session_kind(svc.derive("two_link_arm")) is not _ToyScene
    out = _run_simulation(svc, {"model": "pendulum", "q0": [0.3], "qdot0": [0.0], "t_final": 0.1, "dt": 0.05})
    assert out["angles"] == out["q"]
    num = svc.numeric("pendulum")
    result = inverse_dynamics(num, ["0.2*sin(t)"], t_final=0.2, dt=0.1)
    K, _ = num.energies(result["q"], result["qdot"])
    assert np.allclose(result["twice_k"][:, 0], 2 * K)
    assert inverse_dynamics_csv(result, num).splitlines()[0].endswith(",K2")


#: the modules that are an extension (or its registry) and may read its result by attribute
_EXTENSION_MODULES = {"core/symbolic/extensions.py", "core/symbolic/speeds.py", "core/symbolic/planar_body.py",
                      "core/symbolic/planar_body_steps.py"}
#: ``<x>.speeds`` is the model's own field (or a numeric form's) when ``<x>`` is one of these
_NOT_A_DERIVATION = {"model", "m", "form"}


def _reads(tree: ast.AST) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in ("speeds", "body_frame"):
            owner = node.value
            name = owner.id if isinstance(owner, ast.Name) else owner.attr if isinstance(owner, ast.Attribute) else ""
            if node.attr == "body_frame" or name not in _NOT_A_DERIVATION:
                out.append((node.lineno, ast.unparse(node)))
    return sorted(out)


def test_no_module_outside_the_extensions_reads_a_derivations_speeds_or_body_frame() -> None:
    found = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).as_posix()
        if rel not in _EXTENSION_MODULES:
            hits = _reads(ast.parse(path.read_text(), rel))
            if hits:
                found[rel] = hits
    assert not found, found
    assert _reads(ast.parse("d.speeds.nu\nnum.derivation.body_frame\nself.model.speeds")) == [
        (1, "d.speeds"), (2, "num.derivation.body_frame")]
