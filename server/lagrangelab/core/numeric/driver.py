"""The integration driver: one run of an integrator object over a batch of initial states.

A fixed-step method (:class:`.integrators.FixedStep`) runs on one of three paths, the first
that applies: the straightforward numpy loop (``fast=False``: lambdified functions and
``np.linalg.solve`` at every stage), numba's compiled loop (chosen by :mod:`.loop_choice`), or
the generated Python loop (one function per model, inputs and method, holding the whole loop).
An adaptive method (:class:`.integrators.Adaptive`) runs once per state with its own step-size
control, on the generated right-hand side or the numpy one. The driver asks the method object
which kind it is; it never tests a name.

The time limit counts the integration only (:class:`Budget`): its clock starts when the loop
does, after the loop's code has been generated and compiled (once per model, then cached), so
a first run of a large model is not refused for the time its compilation took.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.integrators import (
    Adaptive,
    FixedStep,
    IntegrationFailure,
    Integrator,
    integrate_fixed,
)
from lagrangelab.core.numeric.loop_choice import (
    DEFAULT_POLICY,
    LoopPolicy,
    loop_source_for,
    native_key,
    native_loop,
    run_batch_loop,
    single_run_loop,
)
from lagrangelab.core.numeric.requests import SimulationLimits
from lagrangelab.core.numeric.rhs import (
    GeneralizedForce,
    compiled_function,
    generic_accel,
    rates_function,
    runtime_values,
)
from lagrangelab.core.numeric.tree_path import tree_adaptive, tree_fixed_step, tree_plan

__all__ = ["Run", "Budget", "integrate", "failure_error"]

#: the kept coordinates and rates (B, S, n), and (B, S, 2) = (K, V) when the loop computed them
Result = tuple[np.ndarray, np.ndarray, np.ndarray | None]


@dataclass
class Budget:
    """The integration's time limit: ``seconds`` of computing from the moment the integration
    starts (:meth:`start`). Generating and compiling the loop's code before it is not counted,
    only measured (:meth:`preparation`) for the message; a compile in the request (numba's)
    must fit the same limit on its own clock (:meth:`compile_deadline`)."""

    seconds: float
    created: float = field(default_factory=time.perf_counter)
    started: float | None = None

    def start(self) -> float:
        """Start the integration's clock (once); its deadline."""
        if self.started is None:
            self.started = time.perf_counter()
        return self.started + self.seconds

    def compile_deadline(self) -> float:
        """When a compile starting now must be done to fit the limit."""
        return time.perf_counter() + self.seconds

    def preparation(self) -> float:
        """Seconds from the run's creation to the integration's start (or to now)."""
        return (self.started if self.started is not None else time.perf_counter()) - self.created


@dataclass(frozen=True)
class Run:
    """One integration: the model, the initial states Q0, V0 (B, n), ``steps`` steps of ``dt``
    kept at the indices ``idx``, the inputs, the added force, Baumgarte's ω (``stab``), the
    tolerances of an adaptive method, the integration's time ``budget`` and the path options."""

    num: NumericModel
    Q0: np.ndarray
    V0: np.ndarray
    dt: float
    steps: int
    idx: np.ndarray
    u_exprs: list[sp.Expr]
    force: GeneralizedForce | None
    stab: float
    rtol: float
    atol: float
    budget: Budget
    fast: bool = True
    policy: LoopPolicy = DEFAULT_POLICY
    #: what the run says of itself: ``path``, the path that integrated it (see :func:`integrate`)
    notes: dict[str, str] = field(default_factory=dict)
    #: columns of the answer the integration computed on its way (the recursive RK4 loop's
    #: ``multipliers`` at the kept states), so that the answer does not evaluate them again
    columns: dict[str, np.ndarray] = field(default_factory=dict)

    def keep(self) -> list[bool]:
        """Whether each state k = 0..N is recorded."""
        keep = np.zeros(self.steps + 1, dtype=bool)
        keep[self.idx] = True
        return keep.tolist()


def integrate(run: Run, method: Integrator) -> Result:
    """The kept states of ``run`` integrated by ``method``; ``run.notes["path"]`` says on which
    path: ``tree`` (the recursive algorithm of :mod:`.tree_path`, for a tree model whose
    structure allows it, unless the model's own numba loop is compiled here already or a large
    batch of a small tree pays its compile: :func:`_own_loop_preferred`), ``numba`` (the model's
    compiled loop), ``python`` (its generated Python loop), ``numpy`` (the straightforward reference) or ``generated`` (an adaptive method's
    generated right-hand side)."""
    plan = tree_plan(run.num, run.u_exprs, run.force, run.stab) if run.fast and run.policy.tree else None
    if plan is not None and isinstance(method, FixedStep) and _own_loop_preferred(run, method):
        plan = None  # (the model's own numba loop: faster per state once compiled)
    if plan is not None:
        run.notes["path"] = "tree"
        if isinstance(method, FixedStep):
            return tree_fixed_step(plan, method, run.Q0, run.V0, run.dt, run.steps, run.idx, run.keep(), run.budget.start, run.columns)
        assert isinstance(method, Adaptive)
        return tree_adaptive(plan, method, run.Q0, run.V0, run.idx * run.dt, run.rtol, run.atol,
                             lambda rhs: _timed(rhs, run.budget.start()))
    if isinstance(method, FixedStep):
        return _fixed_step(run, method)
    assert isinstance(method, Adaptive)
    run.notes["path"] = "generated" if run.fast else "numpy"
    return _adaptive(run, method)


def _own_loop_preferred(run: Run, method: FixedStep) -> bool:
    """Whether ``run`` should take the model's own numba loop rather than the recursive path:
    that loop is compiled in this process already (a dictionary look-up), or ``run`` is a batch
    of a small tree (:attr:`.LoopPolicy.tree_own_batch_max_n` coordinates) with enough work to pay
    the loop's printing and compile (:attr:`.LoopPolicy.tree_own_batch_min_state_steps`) and stage
    code short enough to compile (:func:`.loop_choice.loop_source_for`). A larger tree's batch
    takes the recursive path (:func:`.tree_loops.rk4_loop`, one compiled loop over the states):
    printing its stage code, the symbolic M and h cse'd, took minutes for a 7-joint arm."""
    stab, policy = bool(run.stab), run.policy
    if run.num.core.compiled_batch.get(native_key(method.name, run.u_exprs, run.force, stab)):
        return True
    return (len(run.Q0) >= policy.batch_min and run.num.n <= policy.tree_own_batch_max_n
            and len(run.Q0) * run.steps >= policy.tree_own_batch_min_state_steps
            and loop_source_for(run.num, method.name, run.u_exprs, run.force, stab) is not None)


def _fixed_step(run: Run, method: FixedStep) -> Result:
    if not run.fast:
        run.notes["path"] = "numpy"
        return _numpy_loop(run, method)
    out = _numba_loop(run, method)
    run.notes["path"] = "numba" if out is not None else "python"
    return out if out is not None else _python_loop(run, method)


def _numpy_loop(run: Run, method: FixedStep) -> Result:
    """The reference path: :func:`.integrators.integrate_fixed` on arrays of all states."""
    accel = generic_accel(run.num, run.u_exprs, run.force, run.stab)
    with np.errstate(all="ignore"):
        Qs, Vs = integrate_fixed(method, accel, run.Q0, run.V0, run.dt, run.steps, run.keep(), run.budget.start(), rates_function(run.num))
    return np.swapaxes(Qs, 0, 1), np.swapaxes(Vs, 0, 1), None


def _numba_loop(run: Run, method: FixedStep) -> Result | None:
    """numba's loop for a large batch (compiled now if that fits the deadline), or for a
    smaller run when :func:`.loop_choice.single_run_loop` finds it pays; None: another path."""
    num, stab = run.num, bool(run.stab)
    if len(run.Q0) >= run.policy.batch_min:
        loop = native_loop(num, method.name, run.u_exprs, run.force, stab, True, run.budget.compile_deadline(), run.policy)
    elif run.policy.single_runs:
        loop = single_run_loop(num, method.name, run.steps, run.u_exprs, run.force, stab, run.budget.compile_deadline(), run.policy)
    else:
        loop = None
    if loop is None:
        return None
    run.budget.start()  # (the compiled loop has no clock: its work is bounded by the request limits)
    return run_batch_loop(num, loop, run.Q0, run.V0, run.dt, run.steps, run.idx, run.force, run.stab)


def _python_loop(run: Run, method: FixedStep) -> Result:
    """The generated Python loop: on floats for one state, on numpy columns for a batch."""
    num, (B, n) = run.num, run.Q0.shape
    backend = "math" if B == 1 else "numpy"
    loop = compiled_function(num, "loop", method.name, backend, run.u_exprs, run.force, bool(run.stab))
    y0 = [float(x) for x in np.concatenate([run.Q0[0], run.V0[0]])] if B == 1 else list(np.concatenate([run.Q0, run.V0], axis=1).T)
    rec: list[tuple] = [tuple(y0)]
    with np.errstate(all="ignore"):
        loop(y0, run.dt, run.steps, run.keep(), rec, run.budget.start(), time.perf_counter, runtime_values(num, run.stab, run.force))
    Y = np.array(rec, dtype=float)  # (S, 2n) or (S, 2n, B)
    Y = Y[None] if B == 1 else np.moveaxis(Y, 2, 0)
    return Y[:, :, :n], Y[:, :, n:], None


def _adaptive(run: Run, method: Adaptive) -> Result:
    """One adaptive run per initial state (each with its own step-size control)."""
    n = run.Q0.shape[1]
    rhs = _timed(_compiled_rhs(run, method) if run.fast else _numpy_rhs(run), run.budget.start())
    t_eval = run.idx * run.dt
    out = [method.integrate(rhs, np.concatenate([q, v]), t_eval, run.rtol, run.atol) for q, v in zip(run.Q0, run.V0)]
    Y = np.stack(out)
    return Y[:, :, :n], Y[:, :, n:], None


def _compiled_rhs(run: Run, method: Adaptive) -> Any:
    """ẏ = (q̇, v̇) of the generated right-hand side, with its run-time values bound."""
    rhs_p = compiled_function(run.num, "rhs", method.name, "math", run.u_exprs, run.force, bool(run.stab))
    pvals = runtime_values(run.num, run.stab, run.force)

    def rhs(t: float, y: Any) -> Any:
        return rhs_p(t, y, pvals)

    return rhs


def _numpy_rhs(run: Run) -> Any:
    """ẏ = (q̇, v̇) on arrays: q̇ = v, or P(q) v for a state in speeds."""
    n = run.Q0.shape[1]
    accel = generic_accel(run.num, run.u_exprs, run.force, run.stab)
    rates = rates_function(run.num)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        a = accel(t, y[None, :n], y[None, n:])[0]
        qd = y[n:] if rates is None else rates(t, y[None, :n], y[None, n:])[0]
        return np.concatenate([qd, a])

    return rhs


def _timed(rhs: Any, deadline: float) -> Any:
    def wrapped(t: float, y: Any) -> Any:
        if time.perf_counter() > deadline:
            raise IntegrationFailure("timeout", t)
        return rhs(t, y)

    return wrapped


def failure_error(exc: IntegrationFailure, limits: SimulationLimits, budget: Budget | None = None) -> ModelError:
    """The contract's error for a stopped integration: ``timeout`` (saying that the integration
    ran out, and how long the code's preparation took, not counted), ``singular_mass_matrix`` or
    ``diverged``."""
    t = f"t = {exc.t:.6g} s" if np.isfinite(exc.t) else "an undefined time (the step size became undefined)"
    if exc.kind == "timeout":
        prepared = f", not counting the {budget.preparation():.3g} s spent generating and compiling its code" if budget is not None else ""
        return ModelError("timeout", f"The simulation's integration ran out of time: it took longer than {limits.max_seconds:g} s of "
                                     f"computing time (stopped at {t}){prepared}; use fewer steps or a smaller batch.", "")
    if exc.kind == "singular" and np.all(np.isfinite(np.asarray(exc.detail, dtype=float))):
        return ModelError("singular_mass_matrix", f"The mass matrix is singular or not positive definite at {t} (or the constraints are dependent there); check the masses and inertias or the configuration.", "")
    return ModelError("diverged", f"The simulation diverged at {t}: the state became infinite or undefined; try a smaller dt or another integrator.", "")
