"""Forward simulation: integrate

.. math:: M(q)\\,\\dot v = \\tau(u) + f - h(q, v, t, u), \\qquad u = u(t, q, v)

(with :math:`A^\\top\\lambda` added on the right and :math:`A\\ddot q + \\dot A\\dot q = 0` for a
constrained model) from (q0, v0), v = q̇ or the model's speeds, sampled at t_k = k·dt, and
assemble the answer: the states, the inputs, the energy K + V, and for a constrained model the
multipliers and the constraint residuals.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.driver import Budget, Run, failure_error, integrate
from lagrangelab.core.numeric.integrators import IntegrationFailure, integrator_named
from lagrangelab.core.numeric.loop_choice import DEFAULT_POLICY, LoopPolicy
from lagrangelab.core.numeric.requests import (
    DEFAULT_LIMITS,
    SimulationLimits,
    initial_states,
    parse_inputs,
    read_stabilization,
    sample_indices,
    time_steps,
)
from lagrangelab.core.numeric.rhs import GeneralizedForce, as_force, vector_function
from lagrangelab.core.numeric.starts import check_constant_mass_matrix, check_initial_constraints
from lagrangelab.core.numeric.tree_path import tree_constraint_columns, tree_plan

__all__ = ["simulate", "DOP853_RTOL", "DOP853_ATOL"]

DOP853_RTOL = 1e-10
DOP853_ATOL = 1e-12


def simulate(
    num: NumericModel,
    q0: Any,
    qdot0: Any,
    inputs: Sequence[Any] | None = None,
    *,
    t_final: float,
    dt: float,
    integrator: str = "rk4",
    rtol: float | None = None,
    atol: float | None = None,
    samples: int | None = None,
    limits: SimulationLimits = DEFAULT_LIMITS,
    fast: bool = True,
    generalized_force: list[sp.Expr] | GeneralizedForce | None = None,
    stabilization: float = 0.0,
    policy: LoopPolicy = DEFAULT_POLICY,
    notes: dict[str, str] | None = None,
) -> dict[str, np.ndarray]:
    """Integrate :math:`M(q)\\ddot q = \\tau(u) + f - h(q, \\dot q, t, u)` from (q0, q̇0).

    ``inputs``: expression strings u_j(t, q, q̇) (zeros by default), one per model input.
    ``generalized_force``: sympy expressions f(t, q, q̇) added to τ, or a :class:`.rhs.GeneralizedForce`
    (the round trip's feed-forward and feedback).
    ``stabilization``: Baumgarte's ω (1/s) for a constrained model, 0 for none (see
    :meth:`.compiled.NumericModel.accelerations`). A constrained model's answer also holds
    ``constraint_residual`` (S, c), each constraint as stated (h(q), or a(q)·q̇ for a Pfaffian
    row), and ``constraint_rate_residual`` (S, c) = A(q) q̇: how far the motion has drifted.
    ``policy``: when the numba loop runs (:class:`.loop_choice.LoopPolicy`).
    ``notes``: a dict that receives ``path``, the path that integrated the run
    (:func:`.driver.integrate`: ``tree``, ``numba``, ``python``, ...); the answer is the same on every path.
    Returns numpy arrays ``t`` (S,), ``q`` and ``qdot`` (S, n), ``inputs`` (S, m), ``energy``
    (S,) = K + V, and ``multipliers`` (S, c) for a constrained model; with a batch of initial
    states every array gains a leading batch axis (``t`` included). Units are the model's
    (seconds for t, dt and t_final).
    """
    method = integrator_named(integrator)
    stab = read_stabilization(num, stabilization)
    steps = time_steps(t_final, dt, limits)
    idx = sample_indices(steps, samples)
    Q0, V0, batch = initial_states(num, q0, qdot0, limits)
    _check_size(num, len(Q0), steps, len(idx), limits)
    if num.n_constraints and not stab:
        check_initial_constraints(num, Q0, V0, batch)
    check_constant_mass_matrix(num, Q0)
    run = Run(num, Q0, V0, float(dt), steps, idx, parse_inputs(num, inputs), as_force(generalized_force), stab,
              DOP853_RTOL if rtol is None else float(rtol), DOP853_ATOL if atol is None else float(atol),
              Budget(limits.max_seconds), fast, policy)
    try:
        Qs, Vs, KV = integrate(run, method)
    except IntegrationFailure as exc:
        raise failure_error(exc, limits, run.budget) from None
    finally:
        if notes is not None:
            notes.update(run.notes)
    out = _answer(run, Qs, Vs, KV)
    return {k: v[0] for k, v in out.items()} if not batch else out


def _check_size(num: NumericModel, B: int, steps: int, S: int, limits: SimulationLimits) -> None:
    """The work (B × N state-steps) and the answer (B × S samples × its columns) within the limits."""
    if B * steps > limits.max_state_steps:
        raise ModelError("too_large", f"{B} initial states × {steps} steps exceeds {limits.max_state_steps} state-steps; use fewer states or steps.", "q0")
    width = 2 * num.n + 2 + num.n_inputs + 3 * num.n_constraints
    if B * S * width > limits.max_values:
        raise ModelError("too_large", f"The answer would hold {B * S * width} numbers (limit {limits.max_values}); ask for fewer 'samples'.", "samples")


def _answer(run: Run, Qs: np.ndarray, Vs: np.ndarray, KV: np.ndarray | None) -> dict[str, np.ndarray]:
    """The batch answer (B, S, ...): t, q, qdot, the inputs u(t, q, v) and the energy K + V at
    each sample, then what constraints and speeds add."""
    num, (B, S, n) = run.num, Qs.shape
    T = run.idx * run.dt
    Qf, Vf, Tf = Qs.reshape(B * S, n), Vs.reshape(B * S, -1), np.tile(T, B)
    with np.errstate(all="ignore"):
        if all(sp.sympify(e) == 0 for e in run.u_exprs):  # (no inputs: nothing to lambdify)
            U = np.zeros((Qf.shape[0], len(run.u_exprs)))
        else:
            U = vector_function(num, run.u_exprs)(Tf, Qf, Vf)
        K, P = num.energies(Qf, Vf) if KV is None else (KV[:, :, 0].reshape(-1), KV[:, :, 1].reshape(-1))
    energy = K + P
    if not (np.all(np.isfinite(U)) and np.all(np.isfinite(energy))):
        bad = int(np.argmax(~(np.all(np.isfinite(U), axis=1) & np.isfinite(energy))))
        raise ModelError("diverged", f"The inputs or the energy are not finite at t = {Tf[bad]:.6g} s (the state is too large or an input is undefined there).", "")
    out = {"t": np.tile(T, (B, 1)), "q": Qs, "qdot": Vs, "inputs": U.reshape(B, S, -1), "energy": energy.reshape(B, S)}
    if num.n_constraints:
        out |= _constraint_columns(run, Tf, Qf, Vf, U, B, S)
    out |= _speed_columns(num, Tf, Qf, Vf, U, B, S)
    return out


def _constraint_columns(run: Run, Tf: np.ndarray, Qf: np.ndarray, Vf: np.ndarray, U: np.ndarray, B: int, S: int) -> dict[str, np.ndarray]:
    """λ of M q̈ + h = τ + f + Aᵀλ at each sample, and the residuals h(q) (or a(q)·q̇) and A q̇
    (from the tree on the recursive path: no symbolic M, h is evaluated)."""
    num, force = run.num, run.force
    plan = tree_plan(num, run.u_exprs, force, run.stab) if run.notes.get("path") == "tree" else None
    if plan is not None:
        lam = run.columns.get("multipliers")
        lam = lam.reshape(B * S, -1) if lam is not None else None
        return {k: v.reshape(B, S, -1) for k, v in tree_constraint_columns(plan, Tf, Qf, Vf, lam).items()}
    F = vector_function(num, force.bound())(Tf, Qf, Vf) if force is not None else None
    lam = num.accelerations(Tf, Qf, Vf, U, F, run.stab)[1]
    assert lam is not None, "a constrained model has multipliers"
    residual, rate = num.constraint_residuals(Qf, Vf)
    return {"multipliers": lam.reshape(B, S, -1), "constraint_residual": residual.reshape(B, S, -1),
            "constraint_rate_residual": rate.reshape(B, S, -1)}


def _speed_columns(num: NumericModel, Tf: np.ndarray, Qf: np.ndarray, Vf: np.ndarray, U: np.ndarray, B: int, S: int) -> dict[str, np.ndarray]:
    """For a state in speeds: q̇ = P(q) v and all speeds ν; for constraints removed by the choice
    of speeds, their multipliers λ(q, v, v̇)."""
    form, out = num.form, {}
    if form.rates is not None:
        with np.errstate(all="ignore"):
            out["qdot"] = num.coordinate_rates(Qf, Vf).reshape(B, S, num.n)
            out["nu"] = num.all_speeds(Qf, Vf).reshape(B, S, -1)
    if form.multipliers is not None:
        with np.errstate(all="ignore"):
            Vdot = num.accelerations(Tf, Qf, Vf, U)[0]
            out["multipliers"] = num.removed_multipliers(Tf, Qf, Vf, Vdot, U).reshape(B, S, -1)
    return out
