"""The Newton-Euler route of a model as JSON (``POST /api/derive/newton-euler``), and the worker job
that computes it.

The steps are in the contract's step shape (:func:`~.forms.step_json`); ``tau`` lists one
equation per coordinate; ``agrees`` and ``checked`` say whether τ_NE − (M q̈ + C q̇ + g) = 0 and how
that was found ("symbolic", or "numeric at K states"); ``cost`` counts both routes
(:mod:`lagrangelab.core.symbolic.newton_euler_cost`).
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from typing import Any

import sympy as sp

from lagrangelab.core.output.forms import Printers, equation_json, step_json
from lagrangelab.core.symbolic.newton_euler import AGREEMENT_STATES, agreement, newton_euler
from lagrangelab.core.symbolic.newton_euler_cost import lagrange_ops, recursion_ops
from lagrangelab.core.symbolic.records import Derivation, Equation, Step

__all__ = ["newton_euler_json", "newton_euler_job"]


def _check_step(agrees: bool, checked: str, worst: float) -> Step:
    verdict = "equal" if agrees else "NOT equal"
    how = ("identically, by exact expansion of the difference" if checked == "symbolic"
           else f"at {AGREEMENT_STATES} random states (q, q̇, q̈), the largest difference {worst:.1e} of the torques' size")
    return Step(
        "ne_check", "The same torques as Euler-Lagrange",
        f"The recursion's torques and the Euler-Lagrange equations M q̈ + C q̇ + g of this model are {verdict}: "
        f"checked {how}.",
        [Equation.named("residual", sp.Integer(0) if agrees else sp.nan,
                        f"τ_NE − (M q̈ + C q̇ + g), checked {checked}",
                        lhs_latex=r"\tau_{NE} - (M\ddot q + C\dot q + g)")],
    )


def newton_euler_json(d: Derivation, values: dict[sp.Symbol, float]) -> dict[str, Any]:
    """The recursion on ``d.model``, compared with the derivation ``d`` at the parameter ``values``."""
    model = d.model
    ne = newton_euler(model)
    agrees, checked, worst = agreement(ne, d, values)
    names = Printers.for_model(model)
    steps = [*ne.steps, _check_step(agrees, checked, worst)]
    tau = [Equation.named(f"tau_{q}", t, lhs_latex=rf"\tau_{{{sp.latex(q)}}}") for q, t in zip(model.q, ne.tau)]
    return {
        "model": model.name,
        "steps": [step_json(s, names) for s in steps],
        "tau": [equation_json(e, names) for e in tau],
        "agrees": agrees,
        "checked": checked,
        "max_residual": worst,
        "cost": {"newton_euler_ops": recursion_ops(model), "lagrange_ops": lagrange_ops(d)},
    }


def newton_euler_job(send: Callable[[str, Any], None], derivation: bytes,
                     params: dict[str, float] | None) -> dict[str, Any]:
    """:func:`newton_euler_json` in a worker of the pool (``derivation``: the pickled derivation)."""
    d = pickle.loads(derivation)
    return newton_euler_json(d, d.model.defaults(params))
