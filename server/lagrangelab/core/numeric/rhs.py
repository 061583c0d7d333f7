"""The right-hand side of a run: v̇ = a(t, q, v) with the inputs and an added force, as numpy
functions on arrays (the reference path) or as generated stage code (the fast paths).

The stage code computes, at one stage of a step, the inputs ``_u{j}``, the added generalized
force ``_f{i}`` and the accelerations ``_a{i}`` of

.. math:: M(q)\\,\\dot v = \\tau(u) + f - h(q, v, t, u)

(with :math:`A^\\top\\lambda` and the constraint rows for a constrained model), reading the
parameters from the run-time array ``_P`` (:func:`runtime_values`), so new parameter values or
gains recompile nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.compiled import NumericModel, code_lines
from lagrangelab.core.numeric.integrators import IntegrationFailure
from lagrangelab.core.numeric.loops import compile_source, fused_source, rhs_source

__all__ = [
    "GeneralizedForce",
    "compiled_function_in_memory",
    "as_force",
    "vector_function",
    "generic_accel",
    "rates_function",
    "stage_lines",
    "runtime_values",
    "compiled_function",
    "energy_lines",
]


@dataclass(frozen=True)
class GeneralizedForce:
    """A generalized force f(t, q, q̇) added to τ in :func:`.forward.simulate`.

    ``exprs`` (one per coordinate) may use the model's parameters and the extra ``symbols``,
    whose ``values`` the generated code reads at run time like the parameters: a new value
    (a feedback gain moved on a slider) recompiles nothing. ``key``, when given, stands for the
    expressions in the compiled-code cache: the caller vouches that equal keys mean equal
    ``exprs``, and printing large expressions for the key is no longer needed.
    """

    exprs: tuple[sp.Expr, ...]
    key: Any = None
    symbols: tuple[sp.Symbol, ...] = ()
    values: tuple[float, ...] = ()

    def cache_key(self) -> Any:
        return (self.key if self.key is not None else tuple(map(sp.srepr, self.exprs)), tuple(map(str, self.symbols)))

    def bound(self) -> list[sp.Expr]:
        """The expressions with the extra symbols replaced by their values."""
        sub = {s: sp.Float(v) for s, v in zip(self.symbols, self.values)}
        return [e.xreplace(sub) for e in self.exprs] if sub else list(self.exprs)


def as_force(value: Any) -> GeneralizedForce | None:
    """A :class:`GeneralizedForce` from one, from a list of expressions, or None."""
    if value is None or isinstance(value, GeneralizedForce):
        return value
    return GeneralizedForce(tuple(sp.sympify(e) for e in value))


# ---- on arrays (the reference path) -----------------------------------------------------------

def vector_function(num: NumericModel, exprs: list[sp.Expr]) -> Any:
    """exprs(t, q, q̇, p) on arrays of states, at the model's parameter values."""
    f = num.core.vector_function(exprs)
    pvals = num.pvals

    def evaluate(T: Any, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        B = Q.shape[0]
        vals = f(*Q.T, *V.T, np.broadcast_to(np.asarray(T, dtype=float), (B,)), *pvals)
        cols = [np.broadcast_to(np.asarray(v, dtype=float), (B,)) for v in vals]
        return np.stack(cols, axis=-1) if cols else np.zeros((B, 0))

    return evaluate


def generic_accel(num: NumericModel, u_exprs: list[sp.Expr], f: GeneralizedForce | None, stab: float = 0.0) -> Any:
    """v̇ = a(t, Q, V) on arrays, solving the (KKT) system with numpy at every call."""
    inputs = vector_function(num, u_exprs)
    force = vector_function(num, f.bound()) if f is not None else None

    def accel(t: float, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        U = inputs(t, Q, V)
        F = force(t, Q, V) if force is not None else None
        try:
            return num.accelerations(t, Q, V, U, F, stab)[0]
        except ModelError:
            raise IntegrationFailure("singular", t, 0.0) from None

    return accel


def rates_function(num: NumericModel) -> Any:
    """q̇ = P(q) v on arrays for a state in speeds; None when v = q̇."""
    rates = num.form.rates
    return None if rates is None else vector_function(num, list(rates))


# ---- generated code ---------------------------------------------------------------------------

def stage_lines(num: NumericModel, u_exprs: list[sp.Expr], f: GeneralizedForce | None, backend: str,
                stab: bool = False, sums: bool | None = None) -> tuple[list[str], list[str], list[str] | None]:
    """Source computing the inputs (``_u``), the added force (``_f``) and v̇ (``_a``) at a stage,
    after the constants of the parameters (the first list: run once per trajectory); the third
    computes the coordinate rates ``_qd`` of a state in speeds (None when v = q̇)."""
    sub: dict[Any, Any] = num.core.code_symbols()
    lines = code_lines([f"_u{j}" for j in range(len(u_exprs))], [e.xreplace(sub) for e in u_exprs], backend, "_w")
    if f is not None:
        first = len(num.core.params) + (2 if stab else 0)  # after the parameters and Baumgarte's terms
        sub |= {s: sp.Symbol(f"_pp{first + j}", real=True) for j, s in enumerate(f.symbols)}
        lines += code_lines([f"_f{i}" for i in range(num.n)], [e.xreplace(sub) for e in f.exprs], backend, "_z")
    kernel = num.kernel(backend, extra=f is not None, stabilized=stab, sums=sums)
    return kernel.pre, lines + kernel.lines, kernel.rates


def runtime_count(num: NumericModel, stab: bool, f: GeneralizedForce | None) -> int:
    """How many values :func:`runtime_values` gives (the generated code's ``_pp{k}``)."""
    return len(num.pvals) + (2 if stab else 0) + (len(f.symbols) if f is not None else 0)


def runtime_values(num: NumericModel, stab: float, f: GeneralizedForce | None = None) -> tuple[float, ...]:
    """The values the generated code reads as ``_P``: the parameters, then 2ω and ω² when the
    constraints are stabilised, then the added force's own values."""
    return num.pvals + ((2.0 * stab, stab * stab) if stab else ()) + (tuple(map(float, f.values)) if f is not None else ())


def compiled_function(num: NumericModel, kind: str, method: str, backend: str, u_exprs: list[sp.Expr],
                      f: GeneralizedForce | None, stab: bool = False) -> Any:
    """The generated Python loop of ``method`` (``kind="loop"``) or scipy right-hand side
    (``"rhs"``), cached on the core by method, inputs, added force and stabilisation."""
    key = _function_key(kind, method, backend, u_exprs, f, stab)

    def build() -> Any:
        pre, body, rates = stage_lines(num, u_exprs, f, backend, stab)
        k = runtime_count(num, stab, f)
        if kind == "loop":
            return compile_source(fused_source(method, num.n, body, backend, pre, k, rates, len(num.form.v)), "_run")
        return compile_source(rhs_source(num.n, body, pre, k, rates, len(num.form.v)), "_rhs")

    return num.core.once(num._compiled, key, build)


def compiled_function_in_memory(num: NumericModel, kind: str, method: str, backend: str, u_exprs: list[sp.Expr],
                                f: GeneralizedForce | None, stab: bool = False) -> Any:
    """:func:`compiled_function` when it is built already, else None (builds nothing)."""
    return num._compiled.get(_function_key(kind, method, backend, u_exprs, f, stab))


def _function_key(kind: str, method: str, backend: str, u_exprs: list[sp.Expr], f: GeneralizedForce | None, stab: bool) -> tuple:
    return (kind, method, backend, tuple(map(sp.srepr, u_exprs)), None if f is None else f.cache_key(), stab)


def energy_lines(num: NumericModel) -> list[str]:
    """``_Ek = K``, ``_Ep = V`` of the state ``_yq{i}``, ``_yv{i}`` (the batch loop's names) and the
    parameters ``_pp{k}``, for :func:`.loops.batch_source`."""
    form = num.form
    sub = num.core.code_symbols("_yq", "_yv")
    exprs = [sp.sympify(form.kinetic_energy).xreplace(sub), sp.sympify(form.potential_energy).xreplace(sub)]
    return code_lines(["_Ek", "_Ep"], exprs, "math", "_en")
