"""A model in speeds (the mobile robot, the differential drive): its initial state (q0, ν0) and
the speeds and dual forces of a sampled motion, with q̇ = P(q) ν and w = Pᵀ τ.

The numeric adapter of the speeds extension (:class:`~lagrangelab.core.symbolic.extensions.SpeedsExtension`):
it reads that extension's result (:func:`speeds_of`), and :mod:`.extension_adapters` registers
its functions under the extension's names.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.compiled import NumericModel
from lagrangelab.core.numeric.form import declared_speeds
from lagrangelab.core.numeric.requests import read_states
from lagrangelab.core.numeric.rhs import vector_function
from lagrangelab.core.numeric.starts import CONSTRAINT_TOLERANCE
from lagrangelab.core.symbolic.speeds import SpeedsResult

__all__ = ["speed_state", "speed_view", "speeds_of"]


def speeds_of(num: NumericModel) -> SpeedsResult:
    """The equations in the speeds of ``num``'s model (a ModelError when it declares none)."""
    return declared_speeds(num.derivation)


def speed_state(num: NumericModel, q0: Any, nu0: Any = None, qdot0: Any = None) -> tuple[list, list]:
    """Initial (q0, ν0) of a model in speeds (``num`` of its speed form), as lists (batches kept).

    ``q0`` defaults to zeros. ``nu0`` gives all n speeds, or for a constrained model only the
    independent ones η (ν0 = S(q0) η0, Kane's choice in :mod:`.speeds`); ``qdot0`` instead gives
    the coordinate rates, and ν0 solves P(q0) ν0 = q̇0. Without either the speeds start at 0.
    """
    n = num.n
    Q0, qb = read_states([0.0] * n if q0 is None else q0, n, "q0")
    if nu0 is not None and qdot0 is not None:
        raise ModelError("bad_shape", "Give the initial speeds as 'nu0' or as 'qdot0', not both.", "qdot0")
    V0, vb = _initial_speeds(num, Q0, nu0, qdot0)
    rows = max(len(Q0), len(V0))
    Q0, V0 = _broadcast(Q0, rows), _broadcast(V0, rows)
    if qb or vb:
        return Q0.tolist(), V0.tolist()
    return Q0[0].tolist(), V0[0].tolist()


def _initial_speeds(num: NumericModel, Q0: np.ndarray, nu0: Any, qdot0: Any) -> tuple[np.ndarray, bool]:
    """The state's velocities ν0 (or Kane's η0) from ``nu0`` or ``qdot0``; zeros without either."""
    n, speeds = num.n, speeds_of(num)
    red = speeds.reduced
    k = n if red is None else len(red.independent)  # the state's velocities: ν, or Kane's η
    if nu0 is None and qdot0 is None:
        return np.zeros((1, k)), False
    if red is not None and qdot0 is None and _width(nu0) == k:
        return read_states(nu0, k, "nu0")
    if qdot0 is not None:
        QD, vb = read_states(qdot0, n, "qdot0")
        NU = _solve_rows(_map_values(num, speeds.map, Q0, len(QD)), QD)
    else:
        NU, vb = read_states(nu0, n, "nu0")
    return (NU if red is None else _independent(num, red, Q0, NU, "qdot0" if qdot0 is not None else "nu0")), vb


def _map_values(num: NumericModel, exprs: sp.Matrix, Q: np.ndarray, count: int) -> np.ndarray:
    """A matrix of expressions of q evaluated at the rows of Q (broadcast to ``count``)."""
    rows = max(len(Q), count)
    Qb = _broadcast(Q, rows)
    with np.errstate(all="ignore"):  # lambdified once per model (the core's cache), not per request
        vals = num.state_values(list(exprs), Qb, np.zeros((rows, len(num.form.v))))
    return vals.reshape(rows, *exprs.shape)


def _independent(num: NumericModel, red: Any, Q0: np.ndarray, NU: np.ndarray, where: str) -> np.ndarray:
    """η0 of full initial speeds ν0, which must satisfy the constraints B(q0) ν0 = 0."""
    rows = max(len(Q0), len(NU))
    Bm = _map_values(num, red.constraint, Q0, rows)
    NU = _broadcast(NU, rows)
    residual = np.einsum("bkn,bn->bk", Bm, NU)
    names = [c.name for c in num.derivation.model.constraints]
    for b in range(rows):
        for j, value in enumerate(residual[b]):
            if not abs(value) <= CONSTRAINT_TOLERANCE * (1.0 + np.abs(NU[b]).max()):
                raise ModelError("bad_shape", f"The initial speeds violate the constraint {names[j]} (B ν = {value:.3g}, not 0); "
                                              f"give speeds that satisfy it, or only the independent ones "
                                              f"({', '.join(str(speeds_of(num).nu[i]) for i in red.independent)}).", where)
    return NU[:, red.independent]


def _width(value: Any) -> int:
    first = value[0] if isinstance(value, (list, tuple)) and value and isinstance(value[0], (list, tuple)) else value
    return len(first) if isinstance(first, (list, tuple)) else -1


def _broadcast(rows: np.ndarray, count: int) -> np.ndarray:
    if len(rows) not in (1, count):
        raise ModelError("bad_shape", f"The initial coordinates and speeds hold different numbers of states ({len(rows)} and {count}).", "nu0")
    return np.broadcast_to(rows, (count, rows.shape[1])).copy()


def _solve_rows(P: np.ndarray, QD: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.solve(P, _broadcast(QD, len(P))[..., None])[..., 0]
    except np.linalg.LinAlgError:
        raise ModelError("bad_shape", "The speeds' map P(q0) is singular here: no speeds give these rates.", "q0") from None


def speed_view(num: NumericModel, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray) -> dict[str, np.ndarray]:
    """The speeds of samples of a motion and the forces dual to them: ν solving P(q) ν = q̇ and
    w = Pᵀ τ (for the mobile robot u, v, r and the body-frame wrench F_x, F_y, M_z at B), for
    ``num`` of the coordinate form of a model with speeds; nothing when it has constraints
    (their speeds are Kane's, and the samples' ν would not be independent)."""
    if num.n_constraints:
        return {}
    speeds = speeds_of(num)
    Q, V = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
    n = num.n
    with np.errstate(all="ignore"):
        P = vector_function(num, list(speeds.map))(0.0, Q, V).reshape(-1, n, n)
    return {"nu": _solve_rows(P, V), "wrench": np.einsum("bji,bj->bi", P, np.asarray(tau, dtype=float))}
