"""Feedback controllers for a forward simulation, evaluated on a *controller model*.

A controller is read from a request's ``controller`` object into a :class:`ControlPlan`: either a
generalized force f(t, q, q̇) added to τ on every coordinate (``pd_gravity``, ``computed_torque``,
``expression``) or the model's inputs u(t, q, q̇) (``lqr``). The terms the controller takes from
the dynamics (g(q), M(q), h(q, q̇)) are the model's expressions at the *controller's* parameter
values, which may differ from the plant's: that is how a model error is simulated.

* ``pd_gravity``:       τ = K_p (q_d − q) − K_d q̇ + ĝ(q)
* ``computed_torque``:  τ = M̂(q) (q̈_d + K_d ė + K_p e) + ĥ(q, q̇, t),  e = q_d − q
  (ĥ = Ĉ q̇ + ĝ + ∂D̂/∂q̇ − Q̂ with the inputs at zero)
* ``expression``:       τ_i = an expression of q, q̇, t, the parameters, the reference and the
  controller model's M_ij, h_i, g_i, energy at the state (:mod:`.state_names`)
* ``lqr``:              u = u_eq − K (x − x_eq), x = (q, q̇), on the actuated inputs

The gains and the controller's parameters are run-time values of the generated code (the
symbols of :class:`.rhs.GeneralizedForce`): new gains recompile nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.forward import simulate
from lagrangelab.core.numeric.rhs import GeneralizedForce, vector_function
from lagrangelab.core.numeric.state_names import parse_state_expression

__all__ = ["ControlPlan", "CONTROLLER_KINDS", "plan_controller", "controller_columns", "simulate_controlled",
           "read_matrix", "read_vector", "read_actuated"]

CONTROLLER_KINDS = ("pd_gravity", "computed_torque", "expression", "lqr")
MAX_GAIN = 1e8


@dataclass(frozen=True)
class ControlPlan:
    """What a controller adds to a run: a generalized force, or the inputs (LQR), and the
    reference q_d(t) its error is measured from (None: no reference)."""

    kind: str
    force: GeneralizedForce | None = None
    inputs: list[sp.Expr] | None = None
    reference: list[sp.Expr] | None = None


def _number(x: Any, where: str, low: float = -math.inf, high: float = math.inf) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not low <= x <= high:
        raise ModelError("bad_shape", f"'{where}' must be a finite number from {low:g} to {high:g}.", where)
    return float(x)


def read_gains(value: Any, n: int, where: str) -> list[float]:
    """A gain per coordinate from one number or a list of n numbers, each from 0 to MAX_GAIN."""
    if value is None:
        raise ModelError("bad_shape", f"'{where}' is required: a number or {n} numbers, one per coordinate.", where)
    if isinstance(value, (list, tuple)):
        if len(value) != n:
            raise ModelError("bad_shape", f"'{where}' must have {n} gains, one per coordinate (it has {len(value)}).", where)
        return [_number(k, f"{where}[{i}]", 0.0, MAX_GAIN) for i, k in enumerate(value)]
    return [_number(value, where, 0.0, MAX_GAIN)] * n


def read_matrix(value: Any, rows: int, cols: int, where: str, limit: float = math.inf) -> np.ndarray:
    """A rows × cols matrix of finite numbers (|x| ≤ ``limit``) given as a list of rows."""
    if not isinstance(value, (list, tuple)) or len(value) != rows:
        raise ModelError("bad_shape", f"'{where}' must be {rows} rows of {cols} numbers.", where)
    out = np.empty((rows, cols))
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)) or len(row) != cols:
            raise ModelError("bad_shape", f"'{where}[{i}]' must have {cols} numbers.", f"{where}[{i}]")
        out[i] = [_number(x, f"{where}[{i}][{j}]", -limit, limit) for j, x in enumerate(row)]
    return out


def read_vector(value: Any, n: int, where: str, limit: float = math.inf) -> np.ndarray:
    """n finite numbers, each |x| ≤ ``limit``."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ModelError("bad_shape", f"'{where}' must have {n} numbers.", where)
    return np.array([_number(x, f"{where}[{i}]", -limit, limit) for i, x in enumerate(value)])


def read_actuated(num: NumericModel, value: Any, where: str) -> list[int]:
    """Indices of the model inputs a controller drives, by name or index (default: all)."""
    names = [str(u) for u in num.form.inputs]
    if value is None:
        return list(range(len(names)))
    if not isinstance(value, (list, tuple)) or not value:
        raise ModelError("bad_shape", f"'{where}' must be a non-empty list of input names ({', '.join(names)}).", where)
    out = []
    for i, a in enumerate(value):
        if isinstance(a, str) and a in names:
            k = names.index(a)
        elif isinstance(a, int) and not isinstance(a, bool) and 0 <= a < len(names):
            k = a
        else:
            raise ModelError("unknown_symbol", f"'{where}[{i}]' = {a!r} is not an input of the model ({', '.join(names)}).", f"{where}[{i}]")
        if k in out:
            raise ModelError("bad_shape", f"'{where}[{i}]' repeats the input {names[k]}.", f"{where}[{i}]")
        out.append(k)
    return out


# ---- the controller's model -------------------------------------------------------------------

def controller_symbols(num: NumericModel) -> dict[sp.Symbol, sp.Symbol]:
    """The model's parameters → the controller's own parameter symbols ``_cp{k}``."""
    return {p: sp.Symbol(f"_cp{k}", real=True) for k, p in enumerate(num.core.params)}


def _check_model(num: NumericModel) -> None:
    if num.n_constraints or num.form.rates is not None:
        raise ModelError("bad_shape", "A controller needs a model in its coordinates without constraints or speeds.", "controller")


def check_kind(spec: dict[str, Any], kinds: tuple[str, ...]) -> str:
    """``spec["kind"]``, refused with the list of ``kinds`` when it is not one of them."""
    kind = spec.get("kind")
    if kind not in kinds:
        raise ModelError("bad_shape", f"'controller.kind' must be one of {', '.join(kinds)}.", "controller.kind")
    return kind


def plan_controller(num: NumericModel, spec: Any, controller_pvals: tuple[float, ...] | None = None) -> ControlPlan:
    """The :class:`ControlPlan` of the request's ``controller`` on the plant ``num``;
    ``controller_pvals``: the controller model's parameter values (default: the plant's)."""
    if not isinstance(spec, dict):
        raise ModelError("bad_shape", "'controller' must be an object with a 'kind'.", "controller")
    kind = check_kind(spec, CONTROLLER_KINDS)
    _check_model(num)
    allowed = {"pd_gravity": {"kp", "kd", "reference"}, "computed_torque": {"kp", "kd", "reference"},
               "expression": {"tau", "reference"}, "lqr": {"K", "x_eq", "u_eq", "actuated"}}[kind] | {"kind"}
    for key in spec:
        if key not in allowed:
            raise ModelError("bad_shape", f"'controller.{key}' is not a field of a {kind} controller ({', '.join(sorted(allowed))}).", f"controller.{key}")
    if kind == "lqr":
        return _lqr_plan(num, spec)
    pvals = num.pvals if controller_pvals is None else tuple(controller_pvals)
    csub = controller_symbols(num)
    ref = _reference(num, spec.get("reference"), required=kind != "expression")
    symbols: list[sp.Symbol] = []
    values: list[float] = []
    if kind == "expression":
        exprs = _expression_law(num, spec.get("tau"), ref, csub)
    else:
        kp, kd = read_gains(spec.get("kp"), num.n, "controller.kp"), read_gains(spec.get("kd"), num.n, "controller.kd")
        KP = [sp.Symbol(f"_kp{i}", real=True) for i in range(num.n)]
        KD = [sp.Symbol(f"_kd{i}", real=True) for i in range(num.n)]
        law = _pd_gravity if kind == "pd_gravity" else _computed_torque
        exprs, symbols, values = law(num, ref, KP, KD, csub), KP + KD, kp + kd
    force = GeneralizedForce(tuple(exprs), symbols=tuple(symbols) + tuple(csub.values()), values=tuple(values) + pvals)
    return ControlPlan(kind, force=force, reference=None if ref is None else ref[0])


def _reference(num: NumericModel, ref: Any, required: bool) -> tuple[list, list, list] | None:
    """(q_d, q̇_d, q̈_d) as expressions of t; q̇_d and q̈_d are q_d's derivatives unless given."""
    if ref is None:
        if required:
            raise ModelError("bad_shape", "'controller.reference' is required: {\"q\": [one expression of t per coordinate]}.", "controller.reference")
        return None
    if not isinstance(ref, dict) or "q" not in ref or set(ref) - {"q", "qdot", "qddot"}:
        raise ModelError("bad_shape", "'controller.reference' must be {\"q\": [...], \"qdot\"?: [...], \"qddot\"?: [...]}.", "controller.reference")
    t = num.form.t
    out: list[list[sp.Expr]] = []
    for name in ("q", "qdot", "qddot"):
        texts, where = ref.get(name), f"controller.reference.{name}"
        if texts is None:
            out.append([sp.diff(e, t) for e in out[-1]])
            continue
        if not isinstance(texts, (list, tuple)) or len(texts) != num.n:
            raise ModelError("bad_shape", f"'{where}' must have {num.n} expressions of t, one per coordinate.", where)
        out.append([parse_expression(x, {"t": t}, f"{where}[{i}]") for i, x in enumerate(texts)])
    return out[0], out[1], out[2]


def _pd_gravity(num: NumericModel, ref: Any, KP: list, KD: list, csub: dict) -> list[sp.Expr]:
    q, v = num.form.q, num.form.v
    g = sp.Matrix(num.derivation.gravity_vector).xreplace(csub)
    return [KP[i] * (ref[0][i] - q[i]) - KD[i] * v[i] + g[i] for i in range(num.n)]


def _computed_torque(num: NumericModel, ref: Any, KP: list, KD: list, csub: dict) -> list[sp.Expr]:
    form = num.form
    qd, vd, ad = ref
    M = form.mass_matrix.xreplace(csub)
    h = form.bias.xreplace({u: 0 for u in form.inputs}).xreplace(csub)
    a = sp.Matrix([ad[i] + KD[i] * (vd[i] - form.v[i]) + KP[i] * (qd[i] - form.q[i]) for i in range(num.n)])
    return list(M * a + h)


def _expression_law(num: NumericModel, texts: Any, ref: Any, csub: dict) -> list[sp.Expr]:
    """τ_i from expressions of the state, the controller's parameters, the reference
    (``<q>_ref``, ``<q>_ref_dot``, ``<q>_ref_ddot``) and the dynamics' names of the controller's
    model (:mod:`.state_names`: M_ij, h_i, g_i, energy, ...)."""
    form = num.form
    if not isinstance(texts, (list, tuple)) or len(texts) != num.n:
        names = ", ".join(map(str, form.q))
        raise ModelError("bad_shape", f"'controller.tau' must have {num.n} expressions, one generalized force per coordinate ({names}).", "controller.tau")
    extra: dict[str, sp.Expr] = {}
    if ref is not None:
        for i, q in enumerate(form.q):
            extra |= {f"{q}_ref": ref[0][i], f"{q}_ref_dot": ref[1][i], f"{q}_ref_ddot": ref[2][i]}
    return [parse_state_expression(num, x, f"controller.tau[{i}]", csub, extra) for i, x in enumerate(texts)]


def _lqr_plan(num: NumericModel, spec: dict) -> ControlPlan:
    n, m = num.n, num.n_inputs
    actuated = read_actuated(num, spec.get("actuated"), "controller.actuated")
    K = read_matrix(spec.get("K"), len(actuated), 2 * n, "controller.K")
    x_eq = read_vector(spec.get("x_eq"), 2 * n, "controller.x_eq")
    u_eq = np.zeros(m) if spec.get("u_eq") is None else read_vector(spec.get("u_eq"), m, "controller.u_eq")
    x = list(num.form.q) + list(num.form.v)
    dx = [xi - sp.Float(e) for xi, e in zip(x, x_eq)]
    u: list[sp.Expr] = [sp.Float(c) for c in u_eq]
    for row, j in enumerate(actuated):
        u[j] = sp.Float(u_eq[j]) - sum((sp.Float(K[row, k]) * dx[k] for k in range(2 * n)), sp.Integer(0))
    return ControlPlan("lqr", inputs=u)


# ---- the answer's columns ---------------------------------------------------------------------

def controller_columns(num: NumericModel, plan: ControlPlan, result: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``tau`` (the controller's generalized force, or its inputs for LQR) at every sample and,
    with a reference, ``reference`` q_d(t) and ``error`` q_d − q, shaped like ``result["q"]``."""
    T, Q, V = result["t"], result["q"], result["qdot"]
    lead = Q.shape[:-1]
    Tf, Qf, Vf = T.reshape(-1), Q.reshape(-1, num.n), V.reshape(-1, V.shape[-1])
    out: dict[str, np.ndarray] = {}
    with np.errstate(all="ignore"):
        if plan.force is not None:
            out["tau"] = vector_function(num, plan.force.bound())(Tf, Qf, Vf).reshape(*lead, num.n)
        else:
            out["tau"] = np.array(result["inputs"], copy=True)
        if plan.reference is not None:
            ref = vector_function(num, plan.reference)(Tf, Qf, Vf).reshape(*lead, num.n)
            out |= {"reference": ref, "error": ref - Q}
    return out


def simulate_controlled(num: NumericModel, spec: Any, q0: Any, qdot0: Any, inputs: Any = None,
                        controller_pvals: tuple[float, ...] | None = None, **options: Any) -> dict[str, np.ndarray]:
    """:func:`.forward.simulate` of the plant ``num`` under the controller ``spec`` (whose model
    has the parameter values ``controller_pvals``), with the columns of :func:`controller_columns`."""
    plan = plan_controller(num, spec, controller_pvals)
    if plan.inputs is not None and inputs is not None:
        raise ModelError("bad_shape", "An lqr controller sets the inputs; leave 'inputs' out.", "inputs")
    if plan.kind == "lqr" and controller_pvals is not None:
        raise ModelError("bad_shape", "An lqr controller uses no model of its own (its gain is K); leave 'controller_params' out.", "controller_params")
    result = simulate(num, q0, qdot0, plan.inputs if plan.inputs is not None else inputs,
                      generalized_force=plan.force, **options)
    return result | controller_columns(num, plan, result)
