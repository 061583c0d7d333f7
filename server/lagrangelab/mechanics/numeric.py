"""Numeric functions of a derivation, compiled once per model and parameter set.

``lambdify`` with common-subexpression elimination turns the symbolic M(q), h(q, q̇, t, u) =
C q̇ + g + ∂D/∂q̇ − Q and the energies into numpy functions. Forward dynamics solves

.. math:: M(q)\\,\\ddot q = \\tau - h(q, \\dot q, t, u)

by a linear solve (never a symbolic inverse); inverse dynamics evaluates τ = M q̈ + h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import sympy as sp

from .derivation import Derivation
from .errors import ModelError

__all__ = ["NumericModel", "compile_numeric"]


def _lambdify(args: list, expr: Any) -> Callable:
    return sp.lambdify(args, expr, modules="numpy", cse=True)


@dataclass
class NumericModel:
    """Compiled numeric functions of one model at fixed parameter values."""

    derivation: Derivation
    params: dict[sp.Symbol, float]
    n: int
    _M: Callable
    _h: Callable
    _C: Callable
    _g: Callable
    _K: Callable
    _V: Callable
    input_direct: bool

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._M(*q), dtype=float).reshape(self.n, self.n)

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.asarray(self._C(*q, *qd), dtype=float).reshape(self.n, self.n)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._g(*q), dtype=float).reshape(self.n)

    def bias(self, q: np.ndarray, qd: np.ndarray, t: float = 0.0, u: np.ndarray | None = None) -> np.ndarray:
        """h = C q̇ + g + ∂D/∂q̇ − Q(q, q̇, t, u)."""
        u = np.zeros(len(self.derivation.model.inputs)) if u is None else u
        return np.asarray(self._h(*q, *qd, t, *u), dtype=float).reshape(self.n)

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        return float(self._K(*q, *qd))

    def potential_energy(self, q: np.ndarray) -> float:
        return float(self._V(*q))

    def generalized_input(self, u: np.ndarray) -> np.ndarray:
        """τ from the input values (the inputs themselves when they act directly)."""
        if self.input_direct:
            return np.asarray(u, dtype=float).reshape(self.n)
        return np.zeros(self.n)

    def forward(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray, t: float = 0.0) -> np.ndarray:
        """q̈ = M⁻¹(τ − h)."""
        M = self.mass_matrix(q)
        rhs = self.generalized_input(u) - self.bias(q, qd, t, u)
        try:
            qdd = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:
            raise ModelError("singular_mass_matrix", "The mass matrix is singular at this configuration.", "q") from None
        return qdd

    def inverse(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, t: float = 0.0, u: np.ndarray | None = None) -> np.ndarray:
        """τ = M q̈ + h."""
        return self.mass_matrix(q) @ qdd + self.bias(q, qd, t, u)


def compile_numeric(d: Derivation, params: dict[sp.Symbol, float]) -> NumericModel:
    """Compile the derivation's functions with ``params`` substituted."""
    m = d.model
    sub = {k: sp.Float(v) for k, v in params.items()}
    q, qd = list(m.q), list(m.qd)
    u = list(m.inputs)
    if d.multipliers:
        raise ModelError("bad_shape", "Models with constraints are simulated by the constrained solver.", "model.constraints")
    M = d.mass_matrix.xreplace(sub)
    h = d.bias_vector.xreplace(sub)
    return NumericModel(
        derivation=d,
        params=params,
        n=m.n,
        _M=_lambdify(q, M),
        _h=_lambdify(q + qd + [m.t] + u, h),
        _C=_lambdify(q + qd, d.coriolis_matrix.xreplace(sub)),
        _g=_lambdify(q, d.gravity_vector.xreplace(sub)),
        _K=_lambdify(q + qd, d.kinetic_energy.xreplace(sub)),
        _V=_lambdify(q, d.potential_energy.xreplace(sub)),
        input_direct=d.inputs_direct,
    )


def finite(values: Any) -> bool:
    arr = np.asarray(values, dtype=float)
    return bool(np.all(np.isfinite(arr)))


_ = math
