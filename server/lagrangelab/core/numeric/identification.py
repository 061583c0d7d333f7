"""Identification of the base parameters from measured motions, by least squares.

The equations are linear in the grouped parameters Θ_b (:mod:`lagrangelab.core.symbolic.regressor`):

.. math:: \\tau = Y_b(q, \\dot q, \\ddot q)\\,\\Theta_b \\;(+\\; F_v \\dot q + F_c\\,\\mathrm{sign}(\\dot q) + I_a \\ddot q)

Friction (viscous, Coulomb) and rotor inertias add one column per joint each, and one unknown.
Stacking Y at N samples gives W (N·n rows) and the measured torques y; then

.. math:: \\hat\\Theta = \\arg\\min \\lVert W\\Theta - y\\rVert,\\quad
          \\hat\\sigma^2 = \\frac{\\lVert W\\hat\\Theta - y\\rVert^2}{N n - p},\\quad
          \\mathrm{cov}(\\hat\\Theta) = \\hat\\sigma^2 (W^\\top W)^{-1}.

The condition number of W says how well the motion excites the parameters: the standard errors
grow with it. A rotor-inertia column equal to a column of Y_b (the first joint of a chain:
its rotor adds to I₁ + …) is merged into that parameter, as :func:`.regressor.base_parameters`
merges any dependent column.

>>> from lagrangelab.core.model.builtin import load_builtin
>>> from lagrangelab.core.symbolic.derivation import derive_equations
>>> reg = identification_regressor(derive_equations(load_builtin("two_link_arm")), Friction(rotor=True))
>>> reg.names[0], reg.names[-1]
('I1 + l1**2*m2 + lc1**2*m1 + rotor_q1', 'rotor_q2')
"""

from __future__ import annotations

import csv
import io
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.printing import ChunkedNumPy
from lagrangelab.core.symbolic.derivation import Derivation
from lagrangelab.core.symbolic.regressor import base_parameters

__all__ = ["Friction", "IdentificationRegressor", "identification_regressor", "identify", "samples_from_csv",
           "MAX_SAMPLES", "MAX_ENTRIES"]

#: the most samples (rows of q) one request may carry
MAX_SAMPLES = 100_000
#: the most entries of the stacked regressor W (rows × columns)
MAX_ENTRIES = 20_000_000

SAMPLE_FIELDS = ("q", "qdot", "qddot", "tau")


@dataclass(frozen=True)
class Friction:
    """Which extra columns to add, one per joint each: q̇_i, sign(q̇_i), q̈_i."""

    viscous: bool = False
    coulomb: bool = False
    rotor: bool = False


@dataclass(eq=False)
class IdentificationRegressor:
    """Y_b with the asked extra columns, merged to independent columns, lambdified once."""

    n: int
    names: list[str]
    theta: sp.Matrix
    #: parameters that stay inside Y (known geometry): their values are arguments
    params: list[sp.Symbol]
    function: Callable

    def evaluate(self, Q: np.ndarray, V: np.ndarray, A: np.ndarray, pvals: Sequence[float]) -> np.ndarray:
        """Y at each sample: (N, n, p)."""
        N, p = Q.shape[0], len(self.names)
        with np.errstate(all="ignore"):
            out = self.function(*Q.T, *V.T, *A.T, *pvals)
        cols = [np.broadcast_to(np.asarray(v, dtype=float), (N,)) for v in out]
        return np.stack(cols, axis=-1).reshape(N, self.n, p)


_GUARD = threading.Lock()
_BUILDING: dict[tuple[int, Any], threading.Lock] = {}


def identification_regressor(d: Derivation, friction: Friction = Friction()) -> IdentificationRegressor:
    """The regressor of ``d`` for identification, built once per derivation and ``friction``
    (kept in ``d.compiled``, which pickling leaves out)."""
    key = ("identification", friction)
    cache: dict[Any, Any] = d.compiled  # keyed by (name, friction) here, not by str alone
    hit = cache.get(key)
    if hit is None:
        with _GUARD:  # one lock per derivation and key: a slow build does not hold up other models
            lock = _BUILDING.setdefault((id(d), key), threading.Lock())
        try:
            with lock:
                hit = cache.get(key)
                if hit is None:
                    hit = cache[key] = _build(d, friction)
        finally:
            with _GUARD:
                _BUILDING.pop((id(d), key), None)
    return hit


def _build(d: Derivation, friction: Friction) -> IdentificationRegressor:
    m = d.model
    if d.constraint_matrix is not None:
        raise ModelError("bad_shape", "Identification needs an unconstrained model: with constraints τ alone does not "
                                      "determine the motion (the multipliers are unknown).", "model.constraints")
    Y, theta = d.base_Y, d.base_theta
    if Y is None or theta is None or not d.properties.get("regressor_reproduces_equations"):
        raise ModelError("not_identifiable", "This model's equations could not be written as Y·Θ with Y free of the "
                                             "masses, so there is no regressor to identify with.", "model")
    n = len(m.q)
    extra_cols: list[sp.Matrix] = []
    extra_syms: list[sp.Symbol] = []
    for flag, label, of in ((friction.viscous, "viscous", m.qd), (friction.coulomb, "coulomb", [sp.sign(v) for v in m.qd]),
                            (friction.rotor, "rotor", m.qdd)):
        if not flag:
            continue
        for i, name in enumerate(m.coordinate_names):
            col = sp.zeros(n, 1)
            col[i] = of[i]
            extra_cols.append(col)
            extra_syms.append(sp.Symbol(f"{label}_{name}", real=True))
    if extra_cols:
        Y = Y.row_join(sp.Matrix.hstack(*extra_cols))
        theta = theta.col_join(sp.Matrix(extra_syms))
        Y, theta = base_parameters(Y, theta)
    state = list(m.q) + list(m.qd) + list(m.qdd)
    params = sorted(Y.free_symbols - set(state), key=str)
    unknown = [s for s in params if s not in m.parameters]
    if unknown:
        raise ModelError("not_identifiable", f"The regressor depends on {', '.join(map(str, unknown))}, which samples of "
                                             "q, q̇, q̈ do not give.", "model")
    f = sp.lambdify(state + params, list(Y), modules="numpy", cse=True, printer=ChunkedNumPy({"fully_qualified_modules": True}))
    return IdentificationRegressor(n=n, names=[str(t) for t in theta], theta=theta, params=params, function=f)


def _matrix(rows: Any, field: str, n: int) -> np.ndarray:
    """One field of the samples as an (N, n) array of finite numbers, or a clear error."""
    where = f"samples.{field}"
    if not isinstance(rows, (list, tuple)) or not rows:
        raise ModelError("bad_shape", f"'{where}' must be a non-empty list of samples, each a list of {n} numbers.", where)
    if len(rows) > MAX_SAMPLES:
        raise ModelError("too_large", f"At most {MAX_SAMPLES} samples per request; '{where}' has {len(rows)}.", where)
    for k, row in enumerate(rows):
        if not isinstance(row, (list, tuple)) or len(row) != n:
            raise ModelError("bad_shape", f"Each sample of '{where}' must have {n} entries, one per coordinate; "
                                          f"sample {k} has {len(row) if isinstance(row, (list, tuple)) else 'none'}.", f"{where}[{k}]")
    try:
        out = np.asarray(rows, dtype=float)
    except (TypeError, ValueError):
        raise ModelError("bad_shape", f"'{where}' must hold numbers only.", where) from None
    bad = np.argwhere(~np.isfinite(out))
    if len(bad):
        k, i = (int(x) for x in bad[0])
        raise ModelError("bad_shape", f"'{where}[{k}][{i}]' is not a finite number (NaN or infinite): drop or repair "
                                      "that sample.", f"{where}[{k}][{i}]")
    return out


def _arrays(samples: Any, n: int) -> list[np.ndarray]:
    if not isinstance(samples, dict):
        raise ModelError("bad_shape", "'samples' must be an object with q, qdot, qddot and tau.", "samples")
    missing = [f for f in SAMPLE_FIELDS if f not in samples]
    if missing:
        raise ModelError("bad_shape", f"'samples' lacks {', '.join(missing)}.", f"samples.{missing[0]}")
    arrays = [_matrix(samples[f], f, n) for f in SAMPLE_FIELDS]
    lengths = {f: len(a) for f, a in zip(SAMPLE_FIELDS, arrays)}
    if len(set(lengths.values())) > 1:
        listed = ", ".join(f"{f}: {k}" for f, k in lengths.items())
        raise ModelError("bad_shape", f"q, qdot, qddot and tau must have as many samples each ({listed}).",
                         f"samples.{next(f for f in SAMPLE_FIELDS if lengths[f] != lengths['q'])}")
    return arrays


def samples_from_csv(text: str, names: Sequence[str]) -> dict[str, list[list[float]]]:
    """Samples from CSV text with a header naming ``<q>``, ``<q>_dot``, ``<q>_ddot`` and
    ``tau_<q>`` for each coordinate (what ``POST /api/inverse-dynamics`` writes; other columns
    are ignored)."""
    try:
        return _read_csv(csv.reader(io.StringIO(text)), names)
    except csv.Error as err:
        raise ModelError("bad_shape", f"The CSV text cannot be read: {err}.", "csv") from None


def _read_csv(reader: Any, names: Sequence[str]) -> dict[str, list[list[float]]]:
    header = [h.strip() for h in next(reader, [])]
    want = {"q": list(names), "qdot": [f"{c}_dot" for c in names], "qddot": [f"{c}_ddot" for c in names],
            "tau": [f"tau_{c}" for c in names]}
    missing = [c for cols in want.values() for c in cols if c not in header]
    if missing:
        raise ModelError("bad_shape", f"The CSV header lacks the column(s) {', '.join(missing)} (it needs <q>, <q>_dot, "
                                      "<q>_ddot and tau_<q> for every coordinate).", "csv")
    index = {h: j for j, h in enumerate(header)}
    out: dict[str, list[list[float]]] = {f: [] for f in SAMPLE_FIELDS}
    for line, row in enumerate(reader, start=2):
        if not row:
            continue
        if len(row) != len(header):
            raise ModelError("bad_shape", f"CSV line {line} has {len(row)} fields; the header has {len(header)}.", "csv")
        try:
            for f, cols in want.items():
                out[f].append([float(row[index[c]]) for c in cols])
        except ValueError:
            raise ModelError("bad_shape", f"CSV line {line} has a field that is not a number.", "csv") from None
        if len(out["q"]) > MAX_SAMPLES:
            raise ModelError("too_large", f"At most {MAX_SAMPLES} samples per request.", "csv")
    return out


def _stack(reg: IdentificationRegressor, arrays: list[np.ndarray], pvals: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    Q, V, A, tau = arrays
    N, p = Q.shape[0], len(reg.names)
    if N * reg.n * p > MAX_ENTRIES:
        raise ModelError("too_large", f"The stacked regressor would have {N * reg.n} × {p} entries; at most {MAX_ENTRIES}.", "samples")
    W = reg.evaluate(Q, V, A, pvals).reshape(N * reg.n, p)
    if not np.all(np.isfinite(W)):
        raise ModelError("bad_shape", "The regressor is not finite at some sample (a state where the model is singular).", "samples.q")
    return W, tau.reshape(N * reg.n)


def _check_rank(W: np.ndarray, names: list[str], N: int, n: int) -> tuple[np.ndarray, int]:
    """Column norms of W and its rank (on unit columns), after checking there are enough
    equations and the rank is full."""
    rows, p = W.shape
    if p == 0:
        raise ModelError("not_identifiable", "This model's equations have no parameters to identify.", "model")
    if rows <= p:
        need = math.ceil((p + 1) / max(n, 1))
        raise ModelError("not_identifiable", f"{p} parameters need more than {p} equations (and one more to estimate the "
                                             f"noise): at least {need} samples of the {n} coordinates; got {N}.", "samples")
    norms = np.linalg.norm(W, axis=0)
    zero = [names[j] for j in np.flatnonzero(norms == 0)]
    if zero:
        raise ModelError("not_identifiable", f"This motion does not excite {', '.join(zero)} (zero at every "
                                             "sample). Move (and accelerate) every joint.", "samples")
    Ws = W / norms
    s, Vt = np.linalg.svd(Ws, full_matrices=False)[1:]
    rank = int(np.sum(s > s[0] * max(W.shape) * np.finfo(float).eps))
    if rank < p:
        involved = [names[j] for j in np.argsort(-np.abs(Vt[-1]))[:3] if abs(Vt[-1][j]) > 0.1]
        raise ModelError("not_identifiable", f"The samples determine only {rank} of the {p} parameters (W has rank {rank}): "
                                             f"{', '.join(involved)} cannot be told apart along this motion. Use a richer one.", "samples")
    return norms, rank


def _solve(W: np.ndarray, y: np.ndarray, norms: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ̂, σ̂²(WᵀW)⁻¹ and the residual, computed on W's columns scaled to unit length (the
    scaling does not change θ̂ but keeps (WᵀW)⁻¹ accurate when the columns differ in size)."""
    Ws = W / norms
    theta = np.linalg.lstsq(Ws, y, rcond=None)[0] / norms
    s, Vt = np.linalg.svd(Ws, full_matrices=False)[1:]
    r = y - W @ theta
    sigma2 = float(r @ r) / (W.shape[0] - W.shape[1])
    cov = sigma2 * (Vt.T / s**2) @ Vt / np.outer(norms, norms)
    return theta, cov, r


def identify(d: Derivation, values: dict[sp.Symbol, float], samples: Any, friction: Friction = Friction()) -> dict[str, Any]:
    """Least-squares estimate of the grouped parameters from ``samples`` {q, qdot, qddot, tau}
    (lists of N rows of n numbers), with the standard errors and the condition number of W."""
    reg = identification_regressor(d, friction)
    arrays = _arrays(samples, reg.n)
    N = arrays[0].shape[0]
    W, y = _stack(reg, arrays, [values[s] for s in reg.params])
    with np.errstate(all="ignore"):
        try:
            norms, rank = _check_rank(W, reg.names, N, reg.n)
            theta, cov, r = _solve(W, y, norms)
            cond = float(np.linalg.cond(W))
        except np.linalg.LinAlgError:
            raise ModelError("not_identifiable", "The least-squares problem of these samples cannot be solved "
                                                 "(its numbers are out of floating-point range).", "samples") from None
    std = np.sqrt(np.diag(cov))
    sigma2 = float(r @ r) / (W.shape[0] - W.shape[1])
    if not (np.all(np.isfinite(cov)) and np.all(np.isfinite(theta)) and math.isfinite(cond) and math.isfinite(sigma2)):
        raise ModelError("not_identifiable", "The samples' numbers are too large (or too small) for the estimate to be "
                                             "finite; measure in SI units.", "samples")
    return {
        "theta": dict(zip(reg.names, theta.tolist())),
        "std": dict(zip(reg.names, std.tolist())),
        "covariance": cov.tolist(),
        "columns": reg.names,
        "condition_number": cond,
        "residual_rms": float(np.sqrt(np.mean(r**2))),
        "sigma": math.sqrt(sigma2),
        "rank": rank,
        "samples": N,
        "tau_predicted": (W @ theta).reshape(N, reg.n).tolist(),  # Y Θ̂ at each sample, beside the measured τ
    }
