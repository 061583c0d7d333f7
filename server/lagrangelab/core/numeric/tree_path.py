"""The recursive path of a simulation: a tree model integrated by :mod:`.tree_kernels` and :mod:`.tree_loops`.

When a model's structure allows it (:func:`.tree_model.tree_arrays`) and numba is there, a run
needs no code of its own: the kernels are compiled once for every model and kept on disk, so the
first run of a newly imported arm is as fast as its hundredth. Classical RK4 runs entirely in
the compiled loop (:func:`.tree_loops.rk4_loop`, the inputs by :mod:`.tree_inputs`); another
fixed-step method runs its own step (:func:`.integrators.integrate_fixed`, with the time limit)
and an adaptive one its own integration, both on the compiled acceleration; the energies K + V
come from the tree too. Constraints with constant rows (c(q) = A q + c₀: a mimic joint) are
solved as the symbolic path solves them (the KKT system, Baumgarte's terms when asked: ABA and
one force-only pass per row, :func:`.tree_loops.forward_dynamics`), and their multipliers λ and residuals come from the tree
(:func:`tree_constraint_columns`; under RK4, λ from the loop's first stage at each kept state).
Anything else (an added generalized force, inputs without a program)
returns None, and the symbolic path runs.

The compiled loop has no clock: like the numba loop of :mod:`.loop_choice`, its work is bounded by
the request's step limit, and the time limit (which counts the integration) starts with it.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.compiled import PIVOT_TOLERANCE, NumericModel
from lagrangelab.core.numeric.integrators import (
    RK4,
    Adaptive,
    FixedStep,
    IntegrationFailure,
    integrate_fixed,
)
from lagrangelab.core.numeric.tree_inputs import InputProgram, input_program
from lagrangelab.core.numeric.tree_model import TreeArrays, tree_arrays

__all__ = ["TreePlan", "tree_plan", "tree_fixed_step", "tree_adaptive", "tree_energies", "kernels", "warm_tree_kernels",
           "TreeState", "tree_state", "tree_constraint_columns"]

log = logging.getLogger(__name__)

#: the compiled RK4 loop runs this many state-steps × coordinates between two looks at the
#: clock (about 10-50 ms of a 7-joint arm): the time limit counts the integration
CHUNK_STATE_STEPS = 50_000

_lock = threading.Lock()
_kernels: Any = None


def kernels() -> Any:
    """The module :mod:`.tree_loops` (the kernels of :mod:`.tree_kernels` with it) with every kernel loaded from numba's disk cache (or
    compiled, the first time on a machine), or None without numba. The first call pays that,
    before any run's clock starts (the time limit counts the integration)."""
    global _kernels
    with _lock:
        if _kernels is None:
            try:
                from lagrangelab.core.numeric import tree_loops

                _touch(tree_loops)
                _kernels = tree_loops
            except Exception as exc:  # noqa: BLE001 - no numba (or it refuses the kernels): the symbolic path runs
                log.warning("the recursive tree path is off: %s", exc)
                _kernels = False
    return _kernels or None


def _touch(k: Any) -> None:
    """Call every kernel a run uses once on a two-link chain (a revolute and a prismatic joint),
    with the argument types of the runs, so that each is loaded or compiled now, without and with
    a constraint row (the same types: one compile); ``crba`` and ``rnea``, which only the tests
    call to check ``aba``, compile on their first call."""
    z3, e = np.zeros(3), np.eye(3)
    program = input_program([0, 0], [], {})
    assert program is not None
    for m in (0, 1):
        a = TreeArrays(np.array([-1, 0]), np.array([1, 2]), np.tile(np.array([0.0, 0.0, 1.0]), (2, 1)), np.stack([e, e]),
                       np.stack([z3, z3]), np.tile(np.eye(6), (2, 1, 1)), np.ones(2), np.zeros((2, 3)), np.array([0.0, 0.0, -9.81]),
                       np.array([0, 1]), np.zeros((2, 2)), 0.0, np.ones((m, 2)), np.zeros(m))
        Z, ws, cws = np.zeros((1, 2)), k.workspace(2), k.constraint_workspace(m, 2)
        k.accel_batch(*a.dynamics(), a.damping, *a.constraints(0.0), *program, np.zeros(1), Z, Z, np.empty((1, 2)), np.empty((1, m)),
                      PIVOT_TOLERANCE)
        k.rk4_loop(*a.kinematics(), a.damping, a.v_fixed, *a.constraints(0.0), *program, np.zeros((1, 4)), 1e-3, 0, 2, np.array([0, 2]),
                   np.empty((1, 2, 6 + m)), np.zeros(1, dtype=np.int64), np.zeros(1), PIVOT_TOLERANCE)
        k.energies(*a.kinematics(), np.zeros(2), np.zeros(2), a.v_fixed, ws)
        k.forward_dynamics(*a.dynamics(), *a.constraints(0.0), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(max(m, 1)),
                           PIVOT_TOLERANCE, ws, cws)
    k.aba(*a.dynamics(), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), PIVOT_TOLERANCE, ws)


class TreePlan:
    """What one run on the recursive path needs: the tree, the inputs' program and Baumgarte's ω
    of its constraints (``stab``, 0 for none)."""

    def __init__(self, arrays: TreeArrays, program: InputProgram, stab: float = 0.0) -> None:
        self.arrays, self.program, self.stab = arrays, program, float(stab)
        self.rows = arrays.constraints(self.stab)

    def accel(self, T: float | np.ndarray, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        """v̇ (B, n) of each state; IntegrationFailure("singular") at a singular one (its
        detail the state (t, q, q̇): not finite, the run diverged)."""
        return self.accel_and_multipliers(T, Q, V)[0]

    def accel_and_multipliers(self, T: float | np.ndarray, Q: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v̇ (B, n), λ (B, m)) of each state, as :meth:`accel`."""
        k = kernels()
        Q, V = np.ascontiguousarray(Q, dtype=float), np.ascontiguousarray(V, dtype=float)
        T = np.array(np.broadcast_to(np.asarray(T, dtype=float), (Q.shape[0],)))  # (a writable copy: the kernels' one signature)
        A, L = np.empty_like(Q), np.empty((Q.shape[0], self.arrays.crow.shape[0]))
        a = self.arrays
        bad = k.accel_batch(*a.dynamics(), a.damping, *self.rows, *self.program, T, Q, V, A, L, PIVOT_TOLERANCE)
        if bad >= 0:  # (the state as detail: a non-finite one is a diverged run, not a singular M)
            raise IntegrationFailure("singular", float(T[bad]), np.concatenate([T[bad:bad + 1], Q[bad], V[bad]]))
        return A, L


def tree_constraint_columns(plan: TreePlan, T: np.ndarray, Q: np.ndarray, V: np.ndarray,
                            lam: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """λ of M q̈ + h = τ + Aᵀλ at each state (B, n) (with the run's Baumgarte terms, as the
    symbolic path; ``lam`` when the integration computed them already, :func:`tree_fixed_step`),
    the residual c(q) = A q + c₀ and the rate residual A q̇: (B, m) each."""
    if lam is None:
        with np.errstate(all="ignore"):
            lam = plan.accel_and_multipliers(T, Q, V)[1]
    a = plan.arrays
    return {"multipliers": lam, "constraint_residual": Q @ a.crow.T + a.c0, "constraint_rate_residual": V @ a.crow.T}


def tree_plan(num: NumericModel, u_exprs: list, force: Any, stab: float = 0.0) -> TreePlan | None:
    """The plan of a run of ``num`` with these inputs (and Baumgarte's ω ``stab`` of its
    constraints), or None (the symbolic path)."""
    if force is not None or num.derivation.model.tree is None or kernels() is None:
        return None
    arrays = tree_arrays(num)
    if arrays is None:
        return None
    form = num.form
    key = ("tree-inputs", tuple(map(sp.srepr, u_exprs)), num.pvals)
    program = num.core.once(num.core.sources, key, lambda: input_program(u_exprs, list(form.q) + list(form.v) + [form.t], num.params) or False)
    return TreePlan(arrays, program, stab) if program else None


def tree_energies(plan: TreePlan, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
    """(K, V) of each state (B, n) → (B, 2)."""
    k, a = kernels(), plan.arrays
    out = np.empty((Q.shape[0], 2))
    ws = k.workspace(a.n)
    for b in range(Q.shape[0]):
        out[b] = k.energies(*a.kinematics(), np.ascontiguousarray(Q[b], dtype=float), np.ascontiguousarray(V[b], dtype=float), a.v_fixed, ws)
    return out


def tree_fixed_step(plan: TreePlan, method: FixedStep, Q0: np.ndarray, V0: np.ndarray, dt: float, steps: int,
                    idx: np.ndarray, keep: list[bool], start: Any,
                    columns: dict[str, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kept states (B, S, n) twice and (K, V) (B, S, 2). ``start()`` starts the time limit's
    clock and returns its deadline. Classical RK4 also puts the multipliers λ (B, S, m) of a
    constrained tree into ``columns["multipliers"]`` (its loop has them at the kept states)."""
    B, n = Q0.shape
    if type(method) is RK4:  # the classical formulas, compiled with the tree
        k, a = kernels(), plan.arrays
        Y0 = np.ascontiguousarray(np.concatenate([Q0, V0], axis=1), dtype=float)
        m = a.crow.shape[0]
        out = np.empty((B, idx.size, 2 * n + 2 + m))
        status, tfail = np.zeros(B, dtype=np.int64), np.zeros(B)
        keep_at = np.asarray(idx, dtype=np.int64)
        chunk = max(1, CHUNK_STATE_STEPS // (B * n))
        deadline = start()
        for k0 in range(0, max(steps, 1), chunk):
            if time.perf_counter() > deadline:
                raise IntegrationFailure("timeout", k0 * dt)
            k.rk4_loop(*a.kinematics(), a.damping, a.v_fixed, *plan.rows, *plan.program, Y0, float(dt), k0, min(k0 + chunk, steps),
                       keep_at, out, status, tfail, PIVOT_TOLERANCE)
        bad = np.flatnonzero(status)
        if bad.size:
            b = bad[np.argmin(tfail[bad])]
            raise IntegrationFailure("singular" if status[b] == 2 else "diverged", tfail[b], 0.0)
        if m and columns is not None:
            columns["multipliers"] = out[:, :, 2 * n + 2:]
        return out[:, :, :n], out[:, :, n:2 * n], out[:, :, 2 * n:2 * n + 2]
    with np.errstate(all="ignore"):
        Qs, Vs = integrate_fixed(method, plan.accel, Q0, V0, dt, steps, keep, start())
    Qs, Vs = np.swapaxes(Qs, 0, 1), np.swapaxes(Vs, 0, 1)
    KV = tree_energies(plan, Qs.reshape(-1, n), Vs.reshape(-1, n)).reshape(B, -1, 2)
    return Qs, Vs, KV


def tree_adaptive(plan: TreePlan, method: Adaptive, Q0: np.ndarray, V0: np.ndarray, t_eval: np.ndarray, rtol: float,
                  atol: float, timed: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One adaptive run per state on the compiled acceleration; ``timed(rhs)``: the rhs under the
    time limit."""
    n = Q0.shape[1]

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[n:], plan.accel(np.array([t]), y[None, :n], y[None, n:])[0]])

    f = timed(rhs)
    Y = np.stack([method.integrate(f, np.concatenate([q, v]), t_eval, rtol, atol) for q, v in zip(Q0, V0)])
    Qs, Vs = Y[:, :, :n], Y[:, :, n:]
    KV = tree_energies(plan, Qs.reshape(-1, n), Vs.reshape(-1, n)).reshape(Y.shape[0], -1, 2)
    return Qs, Vs, KV


class TreeState:
    """One state at a time on the recursive path (a 3D scene's real-time motion): q̈ by the
    articulated-body algorithm with τ = u − B q̇ (and λ under constraints of constant rows, with
    Baumgarte's terms when asked: :meth:`solve`), and (K, V), from the tree's arrays; no symbolic
    M, h, K of the model is built or lambdified."""

    def __init__(self, arrays: TreeArrays) -> None:
        self.arrays, self._k = arrays, kernels()
        self._ws = self._k.workspace(arrays.n)
        self._cws = self._k.constraint_workspace(arrays.crow.shape[0], arrays.n)

    def forward(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """q̈ = FD(q, q̇, u − B q̇) (under the constraints' constant rows, unstabilized);
        ModelError ``singular_mass_matrix`` at a singular state."""
        return self.solve(q, qd, u)[0]

    def solve(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray, stab: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(q̈, λ) of M q̈ + h = u − B q̇ + Aᵀλ with A q̈ = −2ω A q̇ − ω² c(q), Baumgarte's ω
        ``stab`` (0: A q̈ = 0; λ has m entries, none without constraints), as
        :meth:`.compiled.NumericModel.accelerations` solves it with Ȧ = 0; ModelError
        ``singular_mass_matrix`` at a singular state (or dependent rows)."""
        a = self.arrays
        q, qd = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qd, dtype=float)
        tau = np.asarray(u, dtype=float) - a.damping @ qd
        m = a.crow.shape[0]
        qdd, lam = np.empty_like(q), np.empty(max(m, 1))
        if self._k.forward_dynamics(*a.dynamics(), *a.constraints(stab), q, qd, tau, qdd, lam, PIVOT_TOLERANCE, self._ws, self._cws) < 0:
            rows = " (or the constraint rows are dependent)" if m else ""
            raise ModelError("singular_mass_matrix", f"The mass matrix is singular at this configuration{rows}.", "q")
        return qdd, lam[:m]

    def energies(self, q: np.ndarray, qd: np.ndarray) -> tuple[float, float]:
        """(K, V) at one state."""
        a = self.arrays
        K, V = self._k.energies(*a.kinematics(), np.ascontiguousarray(q, dtype=float),
                                np.ascontiguousarray(qd, dtype=float), a.v_fixed, self._ws)
        return float(K), float(V)


def tree_state(num: NumericModel) -> TreeState | None:
    """The single-state recursive path of ``num``, or None (its structure does not allow it, or
    no numba): then the caller evaluates the symbolic M, h."""
    if num.derivation.model.tree is None or kernels() is None:
        return None
    arrays = tree_arrays(num)
    return TreeState(arrays) if arrays is not None else None


def warm_tree_kernels() -> float:
    """Load (or, the first time on a machine, compile) the kernels ahead of the requests (a
    server's start-up); the seconds it took (0 when done already or without numba)."""
    t0 = time.perf_counter()
    kernels()
    return time.perf_counter() - t0
