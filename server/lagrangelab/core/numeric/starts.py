"""Whether a run may start: on its constraints, with a mass matrix that can be inverted.

Checked before integrating, so that the student reads which constraint or parameter is at
fault instead of a failure somewhere along the motion.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.tree_model import tree_arrays
from lagrangelab.core.numeric.tree_path import tree_state

__all__ = ["CONSTRAINT_TOLERANCE", "check_initial_constraints", "check_constant_mass_matrix"]

#: how far an initial state may be from the constraints (|h(q0)|, and |A q̇0| relative to |A||q̇0|)
CONSTRAINT_TOLERANCE = 1e-6


def check_initial_constraints(num: NumericModel, Q0: np.ndarray, V0: np.ndarray, batch: bool) -> None:
    """A constrained motion must start on the constraints: the solver keeps ḧ = 0, so a start
    with h(q0) ≠ 0 (or A q̇0 ≠ 0) would keep that error for ever and follow another system.
    Constant rows of a tree (:func:`.tree_model.tree_arrays`) are read from its arrays."""
    rows = tree_arrays(num) if num.derivation.model.tree is not None else None
    with np.errstate(all="ignore"):
        if rows is not None and rows.crow.shape[0] == num.n_constraints:  # constant rows: c(q) = A q + c₀, nothing lambdified
            residual, rate = Q0 @ rows.crow.T + rows.c0, V0 @ rows.crow.T
            scale = 1.0 + np.linalg.norm(rows.crow) * np.linalg.norm(V0, axis=1)
        else:
            residual, rate = num.constraint_residuals(Q0, V0)
            scale = 1.0 + np.linalg.norm(num.constraint_matrices(Q0), axis=(1, 2)) * np.linalg.norm(V0, axis=1)
    constraints = num.derivation.model.constraints
    names = [c.name or f"constraint {k + 1}" for k, c in enumerate(constraints)]
    holonomic = [c.kind == "holonomic" for c in constraints]
    for b in range(Q0.shape[0]):
        at = f"[{b}]" if batch else ""
        for k in range(num.n_constraints):
            if holonomic[k] and not abs(residual[b, k]) <= CONSTRAINT_TOLERANCE:
                raise ModelError("bad_shape", f"The initial state{at} is off the constraint {names[k]}: h(q0) = {residual[b, k]:.3g}, "
                                              f"not 0. Start on it, or set 'stabilization' to pull the motion onto it.", "q0")
            if not abs(rate[b, k]) <= CONSTRAINT_TOLERANCE * scale[b]:
                raise ModelError("bad_shape", f"The initial rates{at} violate the constraint {names[k]}: A(q0)·q̇0 = {rate[b, k]:.3g}, "
                                              f"not 0. Choose q̇0 along the constraint, or set 'stabilization'.",
                                 "qdot0" if num.form.rates is None else "nu0")


def check_constant_mass_matrix(num: NumericModel, Q0: np.ndarray | None = None) -> None:
    """A mass matrix that depends on no coordinate (the mobile robot's M_RB) and is singular at
    these parameters is the parameters' fault (a zero inertia where the speeds need one): say so
    before integrating. A configuration-dependent M is checked by the solver, step by step.
    On the recursive path, M regular at the first start (its ABA pivots, :class:`.tree_path.TreeState`)
    settles it without reading the symbolic M (a 9-coordinate arm's took seconds to scan for q)."""
    if Q0 is not None and len(Q0) and _regular_on_the_tree(num, Q0[0]):
        return
    form = num.form
    # (whether M depends on q is a fact of the model: looked up once, not per request)
    if num.core.once(num.core.sources, ("mass-matrix-varies",), lambda: bool(form.mass_matrix.free_symbols & set(form.q))):
        return
    ok = num.facts.get("mass-matrix-ok")
    if ok is None:  # (a fact of the model at these parameter values: found once per numeric model)
        ok = num.facts["mass-matrix-ok"] = _positive_definite(form.mass_matrix, num)
    if not ok:
        raise ModelError("singular_mass_matrix", "The mass matrix is constant and singular (or not positive definite) for these "
                         "parameters: check the masses and inertias (is an inertia zero?).", "params")


def _regular_on_the_tree(num: NumericModel, q0: np.ndarray) -> bool:
    """Whether ``num`` is on the recursive path and its M is regular at ``q0`` (so a constant M,
    if it is one, is regular everywhere)."""
    state = tree_state(num)
    if state is None:
        return False
    try:
        state.forward(q0, np.zeros_like(q0), np.zeros_like(q0))
    except ModelError:
        return False
    return True


def _positive_definite(mass_matrix: sp.Matrix, num: NumericModel) -> bool:
    """Whether the constant M at ``num``'s parameters is finite with its smallest eigenvalue above
    10⁻¹² max(1, max |M_ii|)."""
    M = np.array(mass_matrix.xreplace({p: sp.Float(v) for p, v in zip(num.core.params, num.pvals)}).tolist(), dtype=float)
    scale = max(1.0, float(np.abs(np.diag(M)).max())) if M.size else 1.0
    return bool(np.all(np.isfinite(M)) and np.linalg.eigvalsh(M).min() > 1e-12 * scale)
