"""A switching controller: run ``first`` until ``when`` > 0, then ``then`` for good.

``{"kind": "switch", "first": <controller>, "then": <controller>, "when": "<expression>"}``:
``when`` is an expression of the state with the names of an expression controller (the
coordinates, rates, t, the controller's parameters and the dynamics' names of
:mod:`.state_names`). It is checked at every step t_k = k·dt of the run under ``first``; at the
first step where it is positive the controller *latches* to ``then`` (it never switches back),
and the run goes on from that state. ``then`` sees the same clock t as ``first``.

The answer is that of :func:`.controller.simulate_controlled` (``tau``; ``reference`` and
``error`` when both controllers have a reference) plus ``switch_time``: the time of the switch,
or None when ``when`` never became positive (one per initial state for a batch).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.controller import (
    CONTROLLER_KINDS,
    ControlPlan,
    check_kind,
    controller_columns,
    controller_symbols,
    plan_controller,
    simulate_controlled,
)
from lagrangelab.core.numeric.forward import simulate
from lagrangelab.core.numeric.requests import (
    DEFAULT_LIMITS,
    initial_states,
    parse_inputs,
    sample_indices,
    time_steps,
)
from lagrangelab.core.numeric.rhs import GeneralizedForce, vector_function
from lagrangelab.core.numeric.state_names import parse_state_expression

__all__ = ["SwitchPlan", "plan_switch", "simulate_with_controller", "simulate_switched", "MAX_SWITCH_STEPS"]

MAX_SWITCH_STEPS = 200_000  #: the run is checked at every step, so it is kept whole in memory
SWITCH_KEYS = {"kind", "first", "then", "when"}


@dataclass(frozen=True)
class SwitchPlan:
    """The two controllers' plans and ``when`` at the controller model's parameter values."""

    first: ControlPlan
    then: ControlPlan
    when: sp.Expr


def _sub_plan(num: NumericModel, spec: Any, part: str, pvals: tuple[float, ...] | None) -> ControlPlan:
    """The plan of ``controller.<part>``, its errors named under that field."""
    where = f"controller.{part}"
    if isinstance(spec, dict) and spec.get("kind") == "switch":
        raise ModelError("bad_shape", f"'{where}' cannot be another switch.", f"{where}.kind")
    if spec is None:
        raise ModelError("bad_shape", f"'{where}' is required: a controller object.", where)
    try:
        return plan_controller(num, spec, None if isinstance(spec, dict) and spec.get("kind") == "lqr" else pvals)
    except ModelError as err:
        err.where = where + err.where.removeprefix("controller") if err.where.startswith("controller") else err.where
        raise


def plan_switch(num: NumericModel, spec: dict[str, Any], controller_pvals: tuple[float, ...] | None = None) -> SwitchPlan:
    """Read a switch controller; ``controller_pvals``: the values its model believes."""
    for key in spec:
        if key not in SWITCH_KEYS:
            raise ModelError("bad_shape", f"'controller.{key}' is not a field of a switch controller ({', '.join(sorted(SWITCH_KEYS))}).", f"controller.{key}")
    first = _sub_plan(num, spec.get("first"), "first", controller_pvals)
    then = _sub_plan(num, spec.get("then"), "then", controller_pvals)
    if controller_pvals is not None and first.kind == then.kind == "lqr":
        raise ModelError("bad_shape", "Neither controller of this switch uses a model of its own; leave 'controller_params' out.", "controller_params")
    if _width(num, first) != _width(num, then):
        raise ModelError("bad_shape", "'controller.then' must act through the same channel as 'controller.first' "
                                      "(generalized forces or the model's inputs: their sizes differ here).", "controller.then")
    pvals = num.pvals if controller_pvals is None else tuple(controller_pvals)
    csub = controller_symbols(num)
    if spec.get("when") is None:
        raise ModelError("bad_shape", "'controller.when' is required: an expression of the state, positive where to switch.", "controller.when")
    when = parse_state_expression(num, spec["when"], "controller.when", csub)
    when = when.xreplace({c: sp.Float(v) for c, v in zip(csub.values(), pvals)})
    return SwitchPlan(first, then, when)


def _width(num: NumericModel, plan: ControlPlan) -> int:
    return num.n if plan.force is not None else num.n_inputs


def _shifted(plan: ControlPlan, t: sp.Symbol, t0: float) -> ControlPlan:
    """The plan on a clock that starts at t0 (the run after the switch starts at its own 0)."""
    moved = t + sp.Float(t0)
    force = plan.force
    if force is not None:
        t0s = sp.Symbol("_t_switch", real=True)
        force = GeneralizedForce(tuple(sp.sympify(e).xreplace({t: t + t0s}) for e in force.exprs),
                                 symbols=force.symbols + (t0s,), values=tuple(force.values) + (t0,))
    inputs = None if plan.inputs is None else [sp.sympify(e).xreplace({t: moved}) for e in plan.inputs]
    ref = None if plan.reference is None else [sp.sympify(e).xreplace({t: moved}) for e in plan.reference]
    return replace(plan, force=force, inputs=inputs, reference=ref)


def _phase(num: NumericModel, plan: ControlPlan, q0: Any, v0: Any, user: list[sp.Expr] | None,
           steps: int, dt: float, options: dict[str, Any]) -> dict[str, np.ndarray]:
    """One controller's run over ``steps`` steps, every step sampled, with its columns."""
    result = simulate(num, q0, v0, plan.inputs if plan.inputs is not None else user,
                      generalized_force=plan.force, t_final=steps * dt, dt=dt, samples=None, **options)
    return result | controller_columns(num, plan, result)


def _one_start(num: NumericModel, plan: SwitchPlan, q0: Any, v0: Any, user: list[sp.Expr] | None,
               steps: int, dt: float, idx: np.ndarray, options: dict[str, Any]) -> tuple[dict[str, np.ndarray], float | None]:
    """The switched run from one initial state, sampled at ``idx``, and its switch time."""
    t = num.form.t
    a = _phase(num, plan.first, q0, v0, user, steps, dt, options)
    with np.errstate(all="ignore"):
        w = vector_function(num, [plan.when])(a["t"], a["q"], a["qdot"])[:, 0]
    hits = np.flatnonzero(w > 0)
    keys = ["t", "q", "qdot", "inputs", "energy", "tau"]
    if plan.first.reference is not None and plan.then.reference is not None:
        keys += ["reference", "error"]
    if not len(hits) or hits[0] == steps:
        return {k: a[k][idx] for k in keys}, None if not len(hits) else float(hits[0] * dt)
    k = int(hits[0])
    moved = [sp.sympify(e).xreplace({t: t + sp.Float(k * dt)}) for e in user] if user is not None else None
    b = _phase(num, _shifted(plan.then, t, k * dt), a["q"][k], a["qdot"][k], moved, steps - k, dt, options)
    b["t"] = b["t"] + k * dt
    before, after = idx[idx < k], idx[idx >= k] - k
    return {key: np.concatenate([a[key][before], b[key][after]]) for key in keys}, float(k * dt)


def simulate_switched(num: NumericModel, spec: dict[str, Any], q0: Any, qdot0: Any, inputs: Any = None,
                      controller_pvals: tuple[float, ...] | None = None, *, t_final: float, dt: float,
                      samples: int | None = None, **options: Any) -> dict[str, Any]:
    """The plant ``num`` under the switch controller ``spec`` (see the module docstring)."""
    plan = plan_switch(num, spec, controller_pvals)
    if inputs is not None and "lqr" in (plan.first.kind, plan.then.kind):
        raise ModelError("bad_shape", "An lqr controller sets the inputs; leave 'inputs' out.", "inputs")
    steps = time_steps(t_final, dt)
    if steps > MAX_SWITCH_STEPS:
        raise ModelError("too_large", f"A switch controller is checked at every step: at most {MAX_SWITCH_STEPS} steps "
                                      f"(this run has {steps}); use a larger 'dt' or a shorter 't_final'.", "dt")
    idx = sample_indices(steps, samples)
    Q0, V0, batch = initial_states(num, q0, qdot0, DEFAULT_LIMITS)
    user = None if inputs is None else parse_inputs(num, inputs)
    runs = [_one_start(num, plan, Q0[b], V0[b], user, steps, float(dt), idx, options) for b in range(len(Q0))]
    if not batch:
        return runs[0][0] | {"switch_time": runs[0][1]}
    out: dict[str, Any] = {k: np.stack([r[k] for r, _ in runs]) for k in runs[0][0]}
    return out | {"switch_time": [s for _, s in runs]}


def simulate_with_controller(num: NumericModel, spec: Any, q0: Any, qdot0: Any, inputs: Any = None,
                             controller_pvals: tuple[float, ...] | None = None, **options: Any) -> dict[str, Any]:
    """A run under any controller of the request: a switch, or one of :mod:`.controller`."""
    if isinstance(spec, dict) and check_kind(spec, (*CONTROLLER_KINDS, "switch")) == "switch":
        return simulate_switched(num, spec, q0, qdot0, inputs, controller_pvals, **options)
    return simulate_controlled(num, spec, q0, qdot0, inputs, controller_pvals, **options)
