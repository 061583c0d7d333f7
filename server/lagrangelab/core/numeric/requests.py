"""Reading a simulation request: the time grid, the initial states, the inputs and the options.

Every check here turns bad input into a :class:`.ModelError` naming the field; nothing is
integrated. Samples are at t_k = k·dt, k = 0..N with N = t_final/dt a whole number.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.numeric.compiled import NumericModel

__all__ = [
    "SimulationLimits",
    "DEFAULT_LIMITS",
    "time_steps",
    "sample_indices",
    "read_states",
    "initial_states",
    "parse_inputs",
    "read_stabilization",
    "read_gains",
    "MAX_STABILIZATION",
]

#: the largest Baumgarte ω accepted (1/s); an explicit integrator needs ω·dt well below 1
MAX_STABILIZATION = 1e4


@dataclass(frozen=True)
class SimulationLimits:
    """Bounds on one request (a server may lower them; the benchmarks raise them)."""

    max_steps: int = 200_000  #: N = t_final/dt
    max_batch: int = 1000  #: initial states in one request
    max_state_steps: int = 2_000_000  #: batch × N
    max_values: int = 5_000_000  #: numbers returned
    max_seconds: float = 30.0  #: wall-clock budget of the integration (its code's generation and compilation before it not counted)


DEFAULT_LIMITS = SimulationLimits()


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ModelError("bad_shape", f"'{name}' must be a positive, finite number of seconds.", name)
    return float(value)


def time_steps(t_final: float, dt: float, limits: SimulationLimits = DEFAULT_LIMITS) -> int:
    """N = t_final/dt, which must be a whole number to 1e-9 relative (samples at t_k = k·dt)."""
    t_final, dt = _positive(t_final, "t_final"), _positive(dt, "dt")
    ratio = t_final / dt
    if ratio > 1e12:
        raise ModelError("too_large", f"t_final/dt = {ratio:.3g} steps; the limit is {limits.max_steps}.", "dt")
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-9 * ratio:
        raise ModelError(
            "bad_shape",
            f"t_final/dt = {ratio:.10g} is not a whole number of steps; choose a dt that divides t_final.",
            "dt",
        )
    if steps > limits.max_steps:
        raise ModelError("too_large", f"{steps} steps requested; the limit is {limits.max_steps} (use a larger dt or a shorter t_final).", "dt")
    return steps


def sample_indices(steps: int, samples: int | None = None) -> np.ndarray:
    """Indices k of the returned samples: all of 0..N, or ``samples`` evenly spaced ones
    including the first and the last."""
    if samples is None:
        return np.arange(steps + 1)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise ModelError("bad_shape", "'samples' must be a whole number of at least 2.", "samples")
    if samples >= steps + 1:
        return np.arange(steps + 1)
    return np.unique(np.floor(np.linspace(0, steps, samples) + 0.5).astype(np.int64))


def read_states(values: Any, n: int, name: str) -> tuple[np.ndarray, bool]:
    """(B, n) array from one state (n numbers) or a list of states; and whether it was a batch."""
    if isinstance(values, np.ndarray):
        values = values.tolist()
    if not isinstance(values, (list, tuple)) or not values:
        raise ModelError("bad_shape", f"'{name}' must be a list of {n} numbers (or a list of such lists).", name)
    batch = isinstance(values[0], (list, tuple))
    rows = values if batch else [values]
    for b, row in enumerate(rows):
        at = f"{name}[{b}]" if batch else name
        if not isinstance(row, (list, tuple)) or len(row) != n:
            raise ModelError("bad_shape", f"'{at}' must have {n} number{'s' if n != 1 else ''}, one per coordinate.", at)
        for i, x in enumerate(row):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise ModelError("bad_shape", f"'{at}[{i}]' must be a finite number.", f"{at}[{i}]")
    return np.array(rows, dtype=float).reshape(len(rows), n), batch


def initial_states(num: NumericModel, q0: Any, qdot0: Any, limits: SimulationLimits) -> tuple[np.ndarray, np.ndarray, bool]:
    """(Q0, V0, batch): the initial coordinates and velocities (or speeds), broadcast to one
    batch of B states within ``limits.max_batch``."""
    vname = "qdot0" if num.form.rates is None else "nu0"
    Q0, bq = read_states(q0, num.n, "q0")
    V0, bv = read_states(qdot0, len(num.form.v), vname)
    if bq and bv and len(Q0) != len(V0):
        raise ModelError("bad_shape", f"'q0' has {len(Q0)} initial states but '{vname}' has {len(V0)}.", vname)
    B = max(len(Q0), len(V0))
    if B > limits.max_batch:
        raise ModelError("too_large", f"{B} initial states; the limit is {limits.max_batch}.", "q0")
    return np.broadcast_to(Q0, (B, num.n)).copy(), np.broadcast_to(V0, (B, V0.shape[1])).copy(), bq or bv


def parse_inputs(num: NumericModel, texts: Sequence[Any] | None, where: str = "inputs") -> list[sp.Expr]:
    """The input expressions u_j(t, q, q̇, p), one per model input (zeros when ``texts`` is
    None). The parameters stay symbols: like the model's, they are arguments of the compiled
    code, so the same inputs at new parameter values reuse it."""
    form = num.form
    k = len(form.inputs)
    if texts is None:
        return [sp.Integer(0)] * k
    if isinstance(texts, (list, tuple)) and len(texts) == k and all(isinstance(e, sp.Basic) for e in texts):
        return list(texts)  # already expressions (a controller's inputs)
    if not isinstance(texts, (list, tuple)) or len(texts) != k:
        names = ", ".join(map(str, form.inputs)) or "none"
        raise ModelError("bad_shape", f"'{where}' must have {k} expression{'s' if k != 1 else ''}, one per input ({names}).", where)
    symbols = {str(s): s for s in list(form.q) + list(form.v) + list(form.params)} | {"t": form.t}
    return [parse_expression(text, symbols, f"{where}[{j}]") for j, text in enumerate(texts)]


def read_stabilization(num: NumericModel, value: Any) -> float:
    """Baumgarte's ω (1/s): 0 for none, at most MAX_STABILIZATION, only for a constrained model."""
    if value is None or value == 0:
        return 0.0
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= MAX_STABILIZATION:
        raise ModelError("bad_shape", f"'stabilization' must be a number from 0 to {MAX_STABILIZATION:g} (Baumgarte's ω in 1/s).", "stabilization")
    if not num.n_constraints:
        raise ModelError("bad_shape", "'stabilization' applies to models with constraints; this one has none.", "stabilization")
    return float(value)


def read_gains(feedback: Any) -> tuple[float, float]:
    """(k_p, k_d) of the round trip's PD feedback: two finite numbers ≥ 0."""
    if not isinstance(feedback, (list, tuple)) or len(feedback) != 2 or not all(
            isinstance(k, (int, float)) and not isinstance(k, bool) and math.isfinite(k) and 0 <= k <= 1e6 for k in feedback):
        raise ModelError("bad_shape", "'feedback' must be two gains [k_p, k_d], finite numbers from 0 to 1e6.", "feedback")
    return float(feedback[0]), float(feedback[1])
