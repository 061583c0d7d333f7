"""Forward simulation and inverse dynamics of a compiled model.

Forward dynamics integrates

.. math:: M(q)\\,\\ddot q + h(q, \\dot q, t, u) = \\tau(u), \\qquad u = u(t, q, \\dot q)

(with :math:`A^\\top\\lambda` added on the right and :math:`A\\ddot q + \\dot A\\dot q = 0` for a
constrained model) from (q0, q̇0) and samples it at t_k = k·dt, k = 0..N, N = t_final/dt. The
inputs are expression strings of t, the coordinates, the rates and the parameters, parsed by
the safe parser. Inverse dynamics evaluates :math:`\\tau = M(q)\\ddot q + h(q, \\dot q, t)` along a
prescribed trajectory q*(t) whose derivatives are taken symbolically.

By default the models run through generated code (see :mod:`.numeric` and :mod:`.integrators`):
one Python function per (model, inputs, integrator) holds the whole fixed-step loop, the
model's cse'd M, h (and A, Ȧq̇) and an unrolled LDLᵀ solve. The same step code compiled by
numba (:mod:`.native`) runs large batches, and single runs once it is compiled (in memory or in
the service's cache folder) or worth compiling (:func:`_single_run_loop`); the two agree to
rounding. ``fast=False`` uses the straightforward path instead: lambdified functions on arrays
and ``np.linalg.solve`` of the (KKT) system every stage; the tests hold the two to 1e-9.

>>> from lagrangelab.app.composition import build_service
>>> r = simulate(build_service().numeric("mass_spring_damper"), [1.0], [0.0], t_final=1.0, dt=0.5)
>>> r["t"].tolist()
[0.0, 0.5, 1.0]
"""

from __future__ import annotations

import io
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.expressions import parse_expression
from lagrangelab.core.numeric.compiled import NumericModel, code_lines
from lagrangelab.core.numeric.integrators import (
    FIXED_STEP,
    INTEGRATORS,
    ROUND_TRIP,
    IntegrationFailure,
    compile_source,
    fused_source,
    integrate_dop853,
    integrate_fixed,
    rhs_source,
)
from lagrangelab.core.numeric.native import LoopSource, NativeCache, loop_source, numba_loaded

__all__ = [
    "SimulationLimits",
    "DEFAULT_LIMITS",
    "simulate",
    "inverse_dynamics",
    "time_steps",
    "sample_indices",
    "parse_inputs",
    "speed_state",
    "speed_view",
    "to_json",
    "to_csv",
    "csv_text",
]

DOP853_RTOL = 1e-10
DOP853_ATOL = 1e-12


@dataclass(frozen=True)
class SimulationLimits:
    """Bounds on one request (a server may lower them; the benchmarks raise them)."""

    max_steps: int = 200_000  #: N = t_final/dt
    max_batch: int = 1000  #: initial states in one request
    max_state_steps: int = 2_000_000  #: batch × N
    max_values: int = 5_000_000  #: numbers returned
    max_seconds: float = 30.0  #: wall-clock budget of the integration


DEFAULT_LIMITS = SimulationLimits()


# ---- request checks ---------------------------------------------------------------------------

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


def _states(values: Any, n: int, name: str) -> tuple[np.ndarray, bool]:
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


def _initial_states(num: NumericModel, q0: Any, qdot0: Any, limits: SimulationLimits) -> tuple[np.ndarray, np.ndarray, bool]:
    vname = "qdot0" if num.form.rates is None else "nu0"
    Q0, bq = _states(q0, num.n, "q0")
    V0, bv = _states(qdot0, len(num.form.v), vname)
    if bq and bv and len(Q0) != len(V0):
        raise ModelError("bad_shape", f"'q0' has {len(Q0)} initial states but '{vname}' has {len(V0)}.", vname)
    B = max(len(Q0), len(V0))
    if B > limits.max_batch:
        raise ModelError("too_large", f"{B} initial states; the limit is {limits.max_batch}.", "q0")
    return np.broadcast_to(Q0, (B, num.n)).copy(), np.broadcast_to(V0, (B, V0.shape[1])).copy(), bq or bv


def speed_state(num: NumericModel, q0: Any, nu0: Any = None, qdot0: Any = None) -> tuple[list, list]:
    """Initial (q0, ν0) of a model in speeds (``num`` of its speed form), as lists (batches kept).

    ``q0`` defaults to zeros. ``nu0`` gives all n speeds, or for a constrained model only the
    independent ones η (ν0 = S(q0) η0, Kane's choice in :mod:`.speeds`); ``qdot0`` instead gives
    the coordinate rates, and ν0 solves P(q0) ν0 = q̇0. Without either the speeds start at 0.
    """
    n = num.n
    q0 = [0.0] * n if q0 is None else q0
    Q0, qb = _states(q0, n, "q0")
    if nu0 is not None and qdot0 is not None:
        raise ModelError("bad_shape", "Give the initial speeds as 'nu0' or as 'qdot0', not both.", "qdot0")
    speeds = num.derivation.speeds
    red = speeds.reduced
    k = n if red is None else len(red.independent)  # the state's velocities: ν, or Kane's η
    where = "qdot0" if qdot0 is not None else "nu0"
    if nu0 is None and qdot0 is None:
        V0, vb = np.zeros((1, k)), False
    elif red is not None and qdot0 is None and _width(nu0) == k:
        V0, vb = _states(nu0, k, "nu0")
    else:
        if qdot0 is not None:
            QD, vb = _states(qdot0, n, "qdot0")
            Pm = _map_values(num, speeds.map, Q0, len(QD))
            NU = _solve_rows(Pm, QD)
        else:
            NU, vb = _states(nu0, n, "nu0")
        V0 = NU if red is None else _independent(num, red, Q0, NU, where)
    rows = max(len(Q0), len(V0))
    Q0, V0 = _broadcast(Q0, rows), _broadcast(V0, rows)
    if qb or vb:
        return Q0.tolist(), V0.tolist()
    return Q0[0].tolist(), V0[0].tolist()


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
                                              f"({', '.join(str(num.derivation.speeds.nu[i]) for i in red.independent)}).", where)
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
    ``num`` of the coordinate form of a model with speeds."""
    speeds = num.derivation.speeds
    Q, V = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
    n = num.n
    with np.errstate(all="ignore"):
        P = _vector_function(num, list(speeds.map))(0.0, Q, V).reshape(-1, n, n)
    return {"nu": _solve_rows(P, V), "wrench": np.einsum("bji,bj->bi", P, np.asarray(tau, dtype=float))}


def _param_floats(num: NumericModel) -> dict[sp.Symbol, sp.Float]:
    return {k: sp.Float(v) for k, v in num.params.items()}


@dataclass(frozen=True)
class GeneralizedForce:
    """A generalized force f(t, q, q̇) added to τ in :func:`simulate`.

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


def _as_force(value: Any) -> GeneralizedForce | None:
    if value is None or isinstance(value, GeneralizedForce):
        return value
    return GeneralizedForce(tuple(sp.sympify(e) for e in value))


def parse_inputs(num: NumericModel, texts: Sequence[Any] | None, where: str = "inputs") -> list[sp.Expr]:
    """The input expressions u_j(t, q, q̇, p), one per model input (zeros when ``texts`` is
    None). The parameters stay symbols: like the model's, they are arguments of the compiled
    code, so the same inputs at new parameter values reuse it."""
    form = num.form
    k = len(form.inputs)
    if texts is None:
        return [sp.Integer(0)] * k
    if not isinstance(texts, (list, tuple)) or len(texts) != k:
        names = ", ".join(map(str, form.inputs)) or "none"
        raise ModelError("bad_shape", f"'{where}' must have {k} expression{'s' if k != 1 else ''}, one per input ({names}).", where)
    symbols = {str(s): s for s in list(form.q) + list(form.v) + list(form.params)} | {"t": form.t}
    return [parse_expression(text, symbols, f"{where}[{j}]") for j, text in enumerate(texts)]


# ---- the two evaluation paths -----------------------------------------------------------------

def _vector_function(num: NumericModel, exprs: list[sp.Expr]) -> Any:
    """exprs(t, q, q̇, p) on arrays of states, at the model's parameter values."""
    f = num.core.vector_function(exprs)
    pvals = num.pvals

    def evaluate(T: Any, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        B = Q.shape[0]
        vals = f(*Q.T, *V.T, np.broadcast_to(np.asarray(T, dtype=float), (B,)), *pvals)
        cols = [np.broadcast_to(np.asarray(v, dtype=float), (B,)) for v in vals]
        return np.stack(cols, axis=-1) if cols else np.zeros((B, 0))

    return evaluate


def _generic_accel(num: NumericModel, u_exprs: list[sp.Expr], f: GeneralizedForce | None, stab: float = 0.0) -> Any:
    inputs = _vector_function(num, u_exprs)
    force = _vector_function(num, f.bound()) if f is not None else None

    def accel(t: float, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        U = inputs(t, Q, V)
        F = force(t, Q, V) if force is not None else None
        try:
            return num.accelerations(t, Q, V, U, F, stab)[0]
        except ModelError:
            raise IntegrationFailure("singular", t, 0.0) from None

    return accel


def _stage_lines(num: NumericModel, u_exprs: list[sp.Expr], f: GeneralizedForce | None, backend: str,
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


def _runtime(num: NumericModel, stab: float, f: GeneralizedForce | None = None) -> tuple[float, ...]:
    """The values the generated code reads as ``_P``: the parameters, then 2ω and ω² when the
    constraints are stabilised, then the added force's own values."""
    return num.pvals + ((2.0 * stab, stab * stab) if stab else ()) + (tuple(map(float, f.values)) if f is not None else ())


def _compiled(num: NumericModel, kind: str, method: str, backend: str, u_exprs: list[sp.Expr], f: GeneralizedForce | None,
              stab: bool = False) -> Any:
    """The generated Python loop (``kind="loop"``) or scipy right-hand side (``"rhs"``), cached on
    the core by method, inputs, added force and stabilisation."""
    key = (kind, method, backend, tuple(map(sp.srepr, u_exprs)), None if f is None else f.cache_key(), stab)

    def build() -> Any:
        pre, body, rates = _stage_lines(num, u_exprs, f, backend, stab)
        k = len(num.pvals) + (2 if stab else 0) + (len(f.symbols) if f is not None else 0)
        if kind == "loop":
            return compile_source(fused_source(method, num.n, body, backend, pre, k, rates, len(num.form.v)), "_run")
        return compile_source(rhs_source(num.n, body, pre, k, rates, len(num.form.v)), "_rhs")

    return num.core.once(num._compiled, key, build)


def _native_key(method: str, u_exprs: list[sp.Expr], f: GeneralizedForce | None, stab: bool) -> tuple:
    return ("batch", method, "math", tuple(map(sp.srepr, u_exprs)), None if f is None else f.cache_key(), stab)


def _loop_source(num: NumericModel, method: str, u_exprs: list[sp.Expr], f: GeneralizedForce | None,
                 stab: bool) -> LoopSource | None:
    """The numba loop's module text (:func:`.native.loop_source`), printed once per key; None
    for a state in speeds and for stage code longer than BATCH_JIT_MAX_LINES (numba's compile
    time grows with the code and cannot be interrupted)."""

    def build() -> Any:
        if num.form.rates is not None:
            return False
        sums = True if num.n <= BATCH_SUMS_MAX_N else None
        pre, body, _ = _stage_lines(num, u_exprs, f, "math", stab, sums=sums)
        if len(pre) + len(body) > BATCH_JIT_MAX_LINES:
            return False
        k = len(num.pvals) + (2 if stab else 0) + (len(f.symbols) if f is not None else 0)
        energy = num.core.once(num.core.sources, ("energy-lines",), lambda: _energy_lines(num))  # (a cse of K: once per model)
        # a long K pasted into the loop would lengthen its compile: then a function apart (a
        # six-link arm's 132 lines pasted in made the compile 2.6x longer)
        return loop_source(method, num.n, body, pre, k, energy, len(energy) > BATCH_ENERGY_MAX_LINES)

    return num.core.once(num.core.sources, _native_key(method, u_exprs, f, stab), build) or None


#: where a model without a service's cache keeps its compiled loops: in memory, no background
_IN_MEMORY = NativeCache(None)


def _native_cache(num: NumericModel) -> NativeCache:
    return num.native if num.native is not None else _IN_MEMORY


def _native_loop(num: NumericModel, method: str, u_exprs: list[sp.Expr], f: GeneralizedForce | None, stab: bool,
                 compile_now: bool, deadline: float = math.inf) -> _BatchLoop | None:
    """The numba loop of this key: from memory, else from the disk cache, else (``compile_now``,
    and the estimated compile fits twice before ``deadline``: it cannot be interrupted) compiled
    in this process; None when it is not there (or numba refuses the model)."""
    cache = num.core.compiled_batch
    key = _native_key(method, u_exprs, f, stab)
    hit = cache.get(key)
    if hit is not None:
        return hit or None
    src = _loop_source(num, method, u_exprs, f, stab)
    if src is None:
        cache[key] = False
        return None
    native = _native_cache(num)
    if compile_now and not native.ready(src) and time.perf_counter() + 2 * _compile_estimate(src) > deadline:
        return None

    def build() -> Any:
        module = native.build(src) if compile_now else native.load(src)
        if module is None:
            return False if compile_now else None  # (None: not ready yet, try again next time)
        kv = getattr(module, "_kv", None)
        if kv is not None:  # the model's K and V as a compiled function apart (a long K)
            cache.setdefault(("energy",), kv)
        return _BatchLoop(module._run_batch, src.energies)

    return num.core.once(cache, key, build) or None


#: a single run's Python loop costs about this much per step and line of stage code (two links:
#: 3.5 µs a step for 34 lines, six links 35 µs for 313; measured on the 2-core box)
PYTHON_STEP_S_PER_LINE = 1.1e-7
#: numba's compile of a loop module: a fixed part and a part per line of stage code (two links
#: 0.7 s, six links 3.0 s in a process that has used numba before), plus numba's first use in a
#: process (LLVM's set-up, about 0.5 s), which a load from the disk cache pays too
COMPILE_S = 0.6
COMPILE_S_PER_LINE = 7.5e-3
NUMBA_FIRST_USE_S = 0.5
#: single runs (and batches smaller than BATCH_JIT_MIN) may run the numba loop (False: always the
#: generated Python loop; the benchmark compares the two)
SINGLE_RUN_JIT = True
#: a run whose Python loop would take less than this uses a numba loop only when it is in memory
#: already; longer ones may load one from the disk cache, compile one, or start a background
#: compile (when the service allows it) that the next such run loads
BACKGROUND_MIN_S = 0.02
#: the estimated seconds this process spent in Python loops that a numba loop could have run
_python_spent = [0.0]


def _compile_estimate(src: LoopSource) -> float:
    """Seconds numba is expected to take compiling ``src`` here (with its first use)."""
    return COMPILE_S + COMPILE_S_PER_LINE * src.lines + (0.0 if numba_loaded() else NUMBA_FIRST_USE_S)


def _single_run_loop(num: NumericModel, method: str, steps: int, u_exprs: list[sp.Expr], f: GeneralizedForce | None,
                     stab: bool, deadline: float) -> _BatchLoop | None:
    """The numba loop for a run too small for the batch rule, when it pays; else None (the
    Python loop).

    * Compiled already, in memory: always. On disk: loaded (tens of ms) unless numba has not
      been used in this process yet and its set-up would cost more than this run's Python loop,
      and earlier runs have not yet spent that much in Python loops (rent until it pays to buy).
    * Otherwise compiled now when the Python loop would take longer than the compile and the
      compile fits the time limit (it cannot be interrupted).
    * Otherwise the Python loop, while a background process compiles the loop for the next
      runs, when the service allows it.

    A run whose Python loop would take less than BACKGROUND_MIN_S only takes a loop that is in
    memory already (printing the module would cost it more than it gains).
    """
    hit = num.core.compiled_batch.get(_native_key(method, u_exprs, f, stab))
    if hit is not None:
        return hit or None
    if num.form.rates is not None:  # (a state in speeds: no numba loop)
        return None
    kernel = num.kernel("math", extra=f is not None, stabilized=stab)  # the Python loop's, built now or before
    python_s = steps * (len(kernel.pre) + len(kernel.lines)) * PYTHON_STEP_S_PER_LINE
    if python_s < BACKGROUND_MIN_S:  # a short run: not worth printing the numba module for
        return None
    src = _loop_source(num, method, u_exprs, f, stab)
    if src is None:
        return None
    native = _native_cache(num)
    first_use = 0.0 if numba_loaded() else NUMBA_FIRST_USE_S
    if native.ready(src) and (python_s >= first_use or _python_spent[0] >= first_use):
        loop = _native_loop(num, method, u_exprs, f, stab, compile_now=False)
        if loop is not None:
            return loop
    if python_s > _compile_estimate(src):
        return _native_loop(num, method, u_exprs, f, stab, compile_now=True, deadline=deadline)
    native.start_background(src)
    _python_spent[0] += python_s
    return None


@dataclass(frozen=True)
class _BatchLoop:
    """A numba-compiled :func:`.integrators.batch_source` loop; ``energies``: it also stores
    K and V at each kept sample."""

    run: Any
    energies: bool


def _energy_lines(num: NumericModel) -> list[str]:
    """``_Ek = K``, ``_Ep = V`` of the state ``_yq{i}``, ``_yv{i}`` (the batch loop's names) and the
    parameters ``_pp{k}``, for :func:`.integrators.batch_source`."""
    form = num.form
    sub = num.core.code_symbols("_yq", "_yv")
    exprs = [sp.sympify(form.kinetic_energy).xreplace(sub), sp.sympify(form.potential_energy).xreplace(sub)]
    return code_lines(["_Ek", "_Ep"], exprs, "math", "_en")


def _rates_function(num: NumericModel) -> Any:
    """q̇ = P(q) v on arrays for a state in speeds; None when v = q̇."""
    rates = num.form.rates
    return None if rates is None else _vector_function(num, list(rates))


def _timed(rhs: Any, deadline: float) -> Any:
    def wrapped(t: float, y: Any) -> Any:
        if time.perf_counter() > deadline:
            raise IntegrationFailure("timeout", t)
        return rhs(t, y)

    return wrapped



#: batches at least this large run as one numba-compiled loop over the states (smaller ones,
#: and everything when numba cannot compile the model, use the numpy-vectorized loop)
BATCH_JIT_MIN = 32
#: the numba stage uses the angle-sum recurrences for models of at most this many coordinates.
#: They are a second kernel, with its own cse, and a single run prints the numba module when it
#: first falls back to the Python loop: that cse made a cold three-link request up to twice as
#: long on the busy box. So none: the module is printed from the Python loop's kernel, cached
#: already. Measured in one process, 1000 states x 200 RK4 steps: two links 0.056 s with or
#: without them, three links 0.100 s with, 0.122 s without (at six links they compiled 40 %
#: slower and ran no faster).
BATCH_SUMS_MAX_N = 0
#: the numba batch loop computes K and V at each kept sample: their code pasted into the loop
#: when it is at most this long (two links: 9 lines, three: 26, four: 54), else as a function of
#: its own that the loop calls (a six-link arm's 132 lines pasted in made the loop's compile 2.6x
#: longer, 3 s to 7.8 s; apart they add 1.5 s once per model)
BATCH_ENERGY_MAX_LINES = 60
#: the longest stage code (:func:`stage_source`) handed to numba: planar arms up to ten links
#: fit (703 lines; its one-time compile, the stage and the loop, about 4.4 s; 1.5 s at six links)
BATCH_JIT_MAX_LINES = 800


def _integrate_batch_jit(
    num: NumericModel, method: str, Q0: np.ndarray, V0: np.ndarray, dt: float, steps: int,
    idx: np.ndarray, u_exprs: list[sp.Expr], f: GeneralizedForce | None, stab: float = 0.0,
    compiled: _BatchLoop | None = None, deadline: float = math.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The fixed-step loop of :func:`fused_source`, compiled by numba and run state by state;
    the kept states and, per sample, (K, V). ``compiled``: the loop, when the caller has it
    (else it is loaded, or compiled now if that fits before ``deadline``).

    Returns None when numba is unavailable or refuses the generated code (the caller then uses
    the numpy path). The work is bounded by the request limits (batch × steps), so the compiled
    loop needs no clock.
    """
    loop = _native_loop(num, method, u_exprs, f, bool(stab), True, deadline) if compiled is None else compiled
    if not loop:
        return None
    B, n = Q0.shape
    Y0 = np.ascontiguousarray(np.concatenate([Q0, V0], axis=1), dtype=np.float64)
    keepk = np.asarray(idx, dtype=np.int64)
    out = np.empty((B, keepk.size, 2 * n + 2))  # the states, then K and V (if the loop has them)
    status = np.zeros(B, dtype=np.int64)
    tfail = np.zeros(B)
    try:
        loop.run(Y0, float(dt), int(steps), keepk, out, status, tfail, np.array(_runtime(num, stab, f), dtype=np.float64))
    except Exception:  # noqa: BLE001 - a typing failure shows at the first call: fall back
        batch_loops = num.core.compiled_batch
        for k in [k for k, v in batch_loops.items() if v is loop]:
            batch_loops[k] = False
        return None
    bad = np.flatnonzero(status)
    if bad.size:
        b = bad[np.argmin(tfail[bad])]
        raise IntegrationFailure("singular" if status[b] == 2 else "diverged", tfail[b], 0.0)
    return out[:, :, :n], out[:, :, n:2 * n], out[:, :, 2 * n:] if loop.energies else None


def _integrate(
    num: NumericModel,
    method: str,
    Q0: np.ndarray,
    V0: np.ndarray,
    dt: float,
    steps: int,
    idx: np.ndarray,
    u_exprs: list[sp.Expr],
    f: GeneralizedForce | None,
    rtol: float,
    atol: float,
    fast: bool,
    deadline: float,
    stab: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Kept states (B, S, n) twice, coordinates and rates, and (B, S, 2) = (K, V) when the
    loop computed the energies itself (the numba batch loop; otherwise None)."""
    B, n = Q0.shape
    keep = np.zeros(steps + 1, dtype=bool)
    keep[idx] = True
    use_fast = fast
    rates = _rates_function(num)
    if method in FIXED_STEP and not use_fast:
        accel = _generic_accel(num, u_exprs, f, stab)
        with np.errstate(all="ignore"):
            Qs, Vs = integrate_fixed(method, accel, Q0, V0, dt, steps, keep.tolist(), deadline, rates)
        return np.swapaxes(Qs, 0, 1), np.swapaxes(Vs, 0, 1), None
    if method in FIXED_STEP and B >= BATCH_JIT_MIN:
        out = _integrate_batch_jit(num, method, Q0, V0, dt, steps, idx, u_exprs, f, stab, deadline=deadline)
        if out is not None:
            return out
    elif method in FIXED_STEP and SINGLE_RUN_JIT:  # a single run (or a small batch): the numba loop when it pays
        loop = _single_run_loop(num, method, steps, u_exprs, f, bool(stab), deadline)
        out = None if loop is None else _integrate_batch_jit(num, method, Q0, V0, dt, steps, idx, u_exprs, f, stab, loop)
        if out is not None:
            return out
    if method in FIXED_STEP:
        backend = "math" if B == 1 else "numpy"
        run = _compiled(num, "loop", method, backend, u_exprs, f, bool(stab))
        y0 = [float(x) for x in np.concatenate([Q0[0], V0[0]])] if B == 1 else list(np.concatenate([Q0, V0], axis=1).T)
        rec: list[tuple] = [tuple(y0)]
        with np.errstate(all="ignore"):
            run(y0, dt, steps, keep.tolist(), rec, deadline, time.perf_counter, _runtime(num, stab, f))
        Y = np.array(rec, dtype=float)  # (S, 2n) or (S, 2n, B)
        Y = Y[None] if B == 1 else np.moveaxis(Y, 2, 0)
        return Y[:, :, :n], Y[:, :, n:], None
    # dop853: one adaptive run per initial state (each with its own step-size control)
    if use_fast:
        rhs_p = _compiled(num, "rhs", method, "math", u_exprs, f, bool(stab))
        pvals = _runtime(num, stab, f)

        def rhs(t: float, y: Any) -> Any:
            return rhs_p(t, y, pvals)
    else:
        accel = _generic_accel(num, u_exprs, f, stab)

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            a = accel(t, y[None, :n], y[None, n:])[0]
            qd = y[n:] if rates is None else rates(t, y[None, :n], y[None, n:])[0]
            return np.concatenate([qd, a])

    t_eval = idx * dt
    out = [integrate_dop853(_timed(rhs, deadline), np.concatenate([Q0[b], V0[b]]), t_eval, rtol, atol) for b in range(B)]
    Y = np.stack(out)
    return Y[:, :, :n], Y[:, :, n:], None


def _failure(exc: IntegrationFailure, limits: SimulationLimits) -> ModelError:
    t = f"t = {exc.t:.6g} s"
    if exc.kind == "timeout":
        return ModelError("timeout", f"The simulation took longer than {limits.max_seconds:g} s of computing time (stopped at {t}); use fewer steps or a smaller batch.", "")
    if exc.kind == "singular" and np.all(np.isfinite(np.asarray(exc.detail, dtype=float))):
        return ModelError("singular_mass_matrix", f"The mass matrix is singular or not positive definite at {t} (or the constraints are dependent there); check the masses and inertias or the configuration.", "")
    return ModelError("diverged", f"The simulation diverged at {t}: the state became infinite or undefined; try a smaller dt or another integrator.", "")


# ---- public entry points ----------------------------------------------------------------------

#: the largest Baumgarte ω accepted (1/s); an explicit integrator needs ω·dt well below 1
MAX_STABILIZATION = 1e4


#: how far an initial state may be from the constraints (|h(q0)|, and |A q̇0| relative to |A||q̇0|)
CONSTRAINT_TOLERANCE = 1e-6


def _check_initial_constraints(num: NumericModel, Q0: np.ndarray, V0: np.ndarray, batch: bool) -> None:
    """A constrained motion must start on the constraints: the solver keeps ḧ = 0, so a start
    with h(q0) ≠ 0 (or A q̇0 ≠ 0) would keep that error for ever and follow another system."""
    with np.errstate(all="ignore"):
        residual, rate = num.constraint_residuals(Q0, V0)
        scale = 1.0 + np.linalg.norm(num.constraint_matrices(Q0), axis=(1, 2)) * np.linalg.norm(V0, axis=1)
    B = Q0.shape[0]
    names = [c.name or f"constraint {k + 1}" for k, c in enumerate(num.derivation.model.constraints)]
    holonomic = [c.kind == "holonomic" for c in num.derivation.model.constraints]
    for b in range(B):
        for k in range(num.n_constraints):
            at = f"[{b}]" if batch else ""
            if holonomic[k] and not abs(residual[b, k]) <= CONSTRAINT_TOLERANCE:
                raise ModelError("bad_shape", f"The initial state{at} is off the constraint {names[k]}: h(q0) = {residual[b, k]:.3g}, "
                                              f"not 0. Start on it, or set 'stabilization' to pull the motion onto it.", "q0")
            if not abs(rate[b, k]) <= CONSTRAINT_TOLERANCE * scale[b]:
                raise ModelError("bad_shape", f"The initial rates{at} violate the constraint {names[k]}: A(q0)·q̇0 = {rate[b, k]:.3g}, "
                                              f"not 0. Choose q̇0 along the constraint, or set 'stabilization'.",
                                 "qdot0" if num.form.rates is None else "nu0")


def _check_constant_mass_matrix(num: NumericModel) -> None:
    """A mass matrix that depends on no coordinate (the mobile robot's M_RB) and is singular at
    these parameters is the parameters' fault (a zero inertia where the speeds need one): say so
    before integrating. A configuration-dependent M is checked by the solver, step by step."""
    form = num.form
    # (whether M depends on q is a fact of the model: looked up once, not per request)
    if num.core.once(num.core.sources, ("mass-matrix-varies",), lambda: bool(form.mass_matrix.free_symbols & set(form.q))):
        return
    M = np.array(form.mass_matrix.xreplace({p: sp.Float(v) for p, v in zip(num.core.params, num.pvals)}).tolist(), dtype=float)
    scale = max(1.0, float(np.abs(np.diag(M)).max())) if M.size else 1.0
    if not (np.all(np.isfinite(M)) and np.linalg.eigvalsh(M).min() > 1e-12 * scale):
        raise ModelError("singular_mass_matrix", "The mass matrix is constant and singular (or not positive definite) for these "
                         "parameters: check the masses and inertias (is an inertia zero?).", "params")


def _stabilization(num: NumericModel, value: Any) -> float:
    if value is None or value == 0:
        return 0.0
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= MAX_STABILIZATION:
        raise ModelError("bad_shape", f"'stabilization' must be a number from 0 to {MAX_STABILIZATION:g} (Baumgarte's ω in 1/s).", "stabilization")
    if not num.n_constraints:
        raise ModelError("bad_shape", "'stabilization' applies to models with constraints; this one has none.", "stabilization")
    return float(value)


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
) -> dict[str, np.ndarray]:
    """Integrate :math:`M(q)\\ddot q = \\tau(u) + f - h(q, \\dot q, t, u)` from (q0, q̇0).

    ``inputs``: expression strings u_j(t, q, q̇) (zeros by default), one per model input.
    ``generalized_force``: sympy expressions f(t, q, q̇) added to τ, or a :class:`GeneralizedForce`
    (the round trip's feed-forward and feedback).
    ``stabilization``: Baumgarte's ω (1/s) for a constrained model, 0 for none (see
    :meth:`.numeric.NumericModel.accelerations`). A constrained model's answer also holds
    ``constraint_residual`` (S, c), each constraint as stated (h(q), or a(q)·q̇ for a Pfaffian
    row), and ``constraint_rate_residual`` (S, c) = A(q) q̇: how far the motion has drifted.
    Returns numpy arrays ``t`` (S,), ``q`` and ``qdot`` (S, n), ``inputs`` (S, m), ``energy``
    (S,) = K + V, and ``multipliers`` (S, c) for a constrained model; with a batch of initial
    states every array gains a leading batch axis (``t`` included). Units are the model's
    (seconds for t, dt and t_final).
    """
    if integrator not in INTEGRATORS:
        raise ModelError("bad_shape", f"Unknown integrator '{integrator}'; use one of {', '.join(INTEGRATORS)}.", "integrator")
    stab = _stabilization(num, stabilization)
    steps = time_steps(t_final, dt, limits)
    dt = float(dt)
    idx = sample_indices(steps, samples)
    Q0, V0, batch = _initial_states(num, q0, qdot0, limits)
    B, n = Q0.shape
    if B * steps > limits.max_state_steps:
        raise ModelError("too_large", f"{B} initial states × {steps} steps exceeds {limits.max_state_steps} state-steps; use fewer states or steps.", "q0")
    width = 2 * n + 2 + num.n_inputs + 3 * num.n_constraints
    if B * len(idx) * width > limits.max_values:
        raise ModelError("too_large", f"The answer would hold {B * len(idx) * width} numbers (limit {limits.max_values}); ask for fewer 'samples'.", "samples")
    if num.n_constraints and not stab:
        _check_initial_constraints(num, Q0, V0, batch)
    _check_constant_mass_matrix(num)
    u_exprs = parse_inputs(num, inputs)
    force = _as_force(generalized_force)
    rtol = DOP853_RTOL if rtol is None else float(rtol)
    atol = DOP853_ATOL if atol is None else float(atol)
    deadline = time.perf_counter() + limits.max_seconds
    try:
        Qs, Vs, KV = _integrate(num, integrator, Q0, V0, dt, steps, idx, u_exprs, force, rtol, atol, fast, deadline, stab)
    except IntegrationFailure as exc:
        raise _failure(exc, limits) from None
    S = len(idx)
    T = idx * dt
    Qf, Vf = Qs.reshape(B * S, n), Vs.reshape(B * S, -1)
    Tf = np.tile(T, B)
    with np.errstate(all="ignore"):
        U = _vector_function(num, u_exprs)(Tf, Qf, Vf)
        K, P = num.energies(Qf, Vf) if KV is None else (KV[:, :, 0].reshape(-1), KV[:, :, 1].reshape(-1))
    energy = K + P
    if not (np.all(np.isfinite(U)) and np.all(np.isfinite(energy))):
        bad = int(np.argmax(~(np.all(np.isfinite(U), axis=1) & np.isfinite(energy))))
        raise ModelError("diverged", f"The inputs or the energy are not finite at t = {Tf[bad]:.6g} s (the state is too large or an input is undefined there).", "")
    out: dict[str, np.ndarray] = {
        "t": np.tile(T, (B, 1)),
        "q": Qs,
        "qdot": Vs,
        "inputs": U.reshape(B, S, -1),
        "energy": energy.reshape(B, S),
    }
    if num.n_constraints:
        F = _vector_function(num, force.bound())(Tf, Qf, Vf) if force is not None else None
        lam = num.accelerations(Tf, Qf, Vf, U, F, stab)[1]
        out["multipliers"] = lam.reshape(B, S, -1)
        residual, rate = num.constraint_residuals(Qf, Vf)
        out["constraint_residual"] = residual.reshape(B, S, -1)
        out["constraint_rate_residual"] = rate.reshape(B, S, -1)
    form = num.form
    if form.rates is not None:  # a state in speeds: q̇ = P(q) v
        with np.errstate(all="ignore"):
            out["qdot"] = num.coordinate_rates(Qf, Vf).reshape(B, S, n)
            out["nu"] = num.all_speeds(Qf, Vf).reshape(B, S, -1)
    if form.multipliers is not None:  # constraints removed by the choice of speeds: λ(q, v, v̇)
        with np.errstate(all="ignore"):
            Vdot = num.accelerations(Tf, Qf, Vf, U)[0]
            out["multipliers"] = num.removed_multipliers(Tf, Qf, Vf, Vdot, U).reshape(B, S, -1)
    if not batch:
        out = {k: v[0] for k, v in out.items()}
    return out


def inverse_dynamics(
    num: NumericModel,
    trajectory: Sequence[Any],
    *,
    t_final: float,
    dt: float,
    round_trip: bool = False,
    integrator: str = "rk4",
    samples: int | None = None,
    limits: SimulationLimits = DEFAULT_LIMITS,
    plant: NumericModel | None = None,
    feedback: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """τ(t) = M(q*) q̈* + C(q*, q̇*) q̇* + g(q*) + ∂D/∂q̇ − Q along q*(t), sampled at t_k = k·dt.

    ``trajectory`` holds one expression of t (and the parameters) per coordinate; q̇* and q̈* are
    its symbolic time derivatives. For a model whose inputs act through forces, ``tau`` is the
    generalized force the trajectory needs.

    ``round_trip`` replays τ(t) open loop: it integrates the forward dynamics with the exact
    τ*(t) from q*(0), q̇*(0) and reports the largest |q − q*| over the samples. The replay
    drifts, and that is expected: τ* is a feedforward signal with no feedback, so every
    deviation — the integrator's truncation error (O(dt⁴) per unit time for rk4, the tolerance
    for dop853) and floating-point rounding — stays in the state, and the forward dynamics
    propagate it. Where the unforced motion is unstable (a link held above its pivot, the
    chaotic double pendulum) nearby trajectories separate exponentially, so the error grows
    with t_final even when each step is accurate. Only feedback (a controller acting on q − q*)
    would pull the state back.

    Two options make the round trip the classroom experiment on feed-forward control:

    * ``plant``: the robot the torques are sent to, the same model at other parameter values
      (a heavier payload, a longer link). τ* stays computed with ``num``'s values, so the
      replay shows what a model error does to open-loop control.
    * ``feedback`` = (k_p, k_d): a PD law on the tracking error added to the feed-forward,

      .. math:: \\tau = \\tau^*(t) + k_p\\,(q^*(t) - q) + k_d\\,(\\dot q^*(t) - \\dot q),

      the same gains on every coordinate. ``round_trip.tau`` is then the torque actually applied.
    """
    m = num.derivation.model
    if num.n_constraints:
        raise ModelError("bad_shape", "Inverse dynamics of a constrained model is not defined by τ alone (the multipliers are unknown).", "model.constraints")
    if not isinstance(trajectory, (list, tuple)) or len(trajectory) != num.n:
        raise ModelError("bad_shape", f"'trajectory' must have {num.n} expressions of t, one per coordinate ({', '.join(m.coordinate_names)}).", "trajectory")
    steps = time_steps(t_final, dt, limits)
    dt = float(dt)
    idx = sample_indices(steps, samples)
    t = m.t
    symbols = {str(s): s for s in m.parameters} | {"t": t}
    sub = _param_floats(num)
    qs = [parse_expression(text, symbols, f"trajectory[{i}]").xreplace(sub) for i, text in enumerate(trajectory)]
    vs = [sp.diff(e, t) for e in qs]
    accs = [sp.diff(e, t) for e in vs]
    T = idx * dt
    f = sp.lambdify([t], qs + vs + accs, modules="numpy", cse=True)
    with np.errstate(all="ignore"):
        cols = [np.broadcast_to(np.asarray(c, dtype=float), T.shape) for c in f(T)]
    n = num.n
    Y = np.stack(cols, axis=-1)
    if not np.all(np.isfinite(Y)):
        row, col = np.argwhere(~np.isfinite(Y))[0]
        raise ModelError("bad_shape", f"The trajectory or its derivatives are not finite at t = {T[row]:.6g} s.", f"trajectory[{col % n}]")
    Q, V, A = Y[:, :n], Y[:, n:2 * n], Y[:, 2 * n:]
    U0 = np.zeros((len(T), num.n_inputs))
    with np.errstate(all="ignore"):
        tau = np.einsum("bij,bj->bi", num.mass_matrices(Q), A) + num.biases(T, Q, V, U0)
    if not np.all(np.isfinite(tau)):
        raise ModelError("diverged", "The required torques are not finite along this trajectory.", "trajectory")
    out: dict[str, Any] = {"t": T, "q": Q, "qdot": V, "qddot": A, "tau": tau}
    if (plant is not None or feedback is not None) and not round_trip:
        raise ModelError("bad_shape", "'plant_params' and 'feedback' change the round trip; set 'round_trip': true.",
                         "plant_params" if plant is not None else "feedback")
    if round_trip:
        if integrator not in ROUND_TRIP:
            raise ModelError("bad_shape", "The round trip replays τ with 'rk4' or 'dop853'.", "integrator")
        if plant is not None and plant.core is not num.core:
            raise ModelError("bad_shape", "The plant must be the same model (other parameter values only).", "plant_params")
        # τ*(t) as an expression of t, built once per trajectory and model values (the
        # trajectory's expressions already hold those values); the gains are run-time values
        # of the generated code, so neither a new plant nor new gains recompile anything
        wanted = ("round_trip", tuple(map(sp.srepr, qs)), num.pvals)

        def feed_forward() -> tuple[sp.Expr, ...]:
            traj = {qi: e for qi, e in zip(m.q, qs)} | {vi: e for vi, e in zip(m.qd, vs)} | {ui: sp.Integer(0) for ui in m.inputs}
            traj |= sub
            tau_sym = num.derivation.mass_matrix.xreplace(traj) * sp.Matrix(accs) + num.derivation.bias_vector.xreplace(traj)
            return tuple(tau_sym)

        tau_t = num.core.once(num.core.feed_forward, wanted, feed_forward, limit=16)
        if feedback is None:
            force = GeneralizedForce(tau_t, key=wanted)
        else:
            kp, kd = _gains(feedback)
            exprs = tuple(f + _KP * (qs[i] - m.q[i]) + _KD * (vs[i] - m.qd[i]) for i, f in enumerate(tau_t))
            force = GeneralizedForce(exprs, key=(wanted, "pd"), symbols=(_KP, _KD), values=(kp, kd))
        sim = simulate(
            plant or num, Q[0].tolist(), V[0].tolist(), None, t_final=t_final, dt=dt, integrator=integrator,
            samples=samples, limits=limits, generalized_force=force,
        )
        applied = tau if feedback is None else tau + kp * (Q - sim["q"]) + kd * (V - sim["qdot"])
        out["round_trip"] = {"q": sim["q"], "qdot": sim["qdot"], "tau": applied,
                             "max_error": float(np.max(np.abs(sim["q"] - Q)))}
    if num.derivation.speeds is not None and not num.n_constraints:
        out |= speed_view(num, Q, V, tau)
        if round_trip:
            out["round_trip"] |= speed_view(num, out["round_trip"]["q"], out["round_trip"]["qdot"], out["round_trip"]["tau"])
    return out


#: the round trip's feedback gains inside the generated code (run-time values, like parameters)
_KP, _KD = sp.Symbol("_kp", real=True), sp.Symbol("_kd", real=True)


def _gains(feedback: Any) -> tuple[float, float]:
    """(k_p, k_d) of the round trip's PD feedback: two finite numbers ≥ 0."""
    if not isinstance(feedback, (list, tuple)) or len(feedback) != 2 or not all(
            isinstance(k, (int, float)) and not isinstance(k, bool) and math.isfinite(k) and 0 <= k <= 1e6 for k in feedback):
        raise ModelError("bad_shape", "'feedback' must be two gains [k_p, k_d], finite numbers from 0 to 1e6.", "feedback")
    return float(feedback[0]), float(feedback[1])


# ---- output forms --------------------------------------------------------------------------------

def to_json(result: dict[str, Any]) -> dict[str, Any]:
    """Arrays as nested lists (the API's JSON form)."""
    out: dict[str, Any] = {}
    for k, v in result.items():
        out[k] = to_json(v) if isinstance(v, dict) else v.tolist() if isinstance(v, np.ndarray) else v
    return out


def inverse_dynamics_csv(result: dict[str, Any], num: NumericModel) -> str:
    """CSV text of :func:`inverse_dynamics`: t, the wanted motion (``<q>``, ``<q>_dot``,
    ``<q>_ddot``), the torque ``tau_<q>``, the mobile robot's ``u, v, r, F_x, F_y, M_z``, and with
    a round trip the replay (``<q>_replay``, ``<q>_dot_replay``) and the torque it applied
    (``tau_<q>_applied``)."""
    names = num.derivation.model.coordinate_names
    header = ["t", *names, *(f"{c}_dot" for c in names), *(f"{c}_ddot" for c in names), *(f"tau_{c}" for c in names)]
    cols = [result["t"][:, None], result["q"], result["qdot"], result["qddot"], result["tau"]]
    if "wrench" in result:  # a model with speeds: ν and the forces dual to them (speed_view)
        speeds = num.derivation.speeds
        header += [str(s) for s in speeds.nu] + [str(s) for s in speeds.inputs]
        cols += [result["nu"], result["wrench"]]
    rt = result.get("round_trip")
    if rt is not None:
        header += [*(f"{c}_replay" for c in names), *(f"{c}_dot_replay" for c in names), *(f"tau_{c}_applied" for c in names)]
        cols += [rt["q"], rt["qdot"], rt["tau"]]
    table = np.concatenate(cols, axis=1)
    return csv_text(header, [table])


def to_csv(result: dict[str, np.ndarray], num: NumericModel) -> str:
    """CSV text: columns t, the coordinates, the rates (``<q>_dot``), energy, the inputs and,
    for a constrained model, the multipliers and the residuals of each constraint
    (``residual_k``, ``rate_residual_k``); a batch adds a leading ``batch`` column."""
    m = num.derivation.model
    speeds = ["nu"] if "nu" in result else []
    header = ["t", *m.coordinate_names, *(str(s) for s in m.qd), *(num.form.velocity_names if speeds else []),
              "energy", *map(str, num.form.inputs)]
    parts = ["t", "q", "qdot", *speeds, "energy", "inputs"]
    if "multipliers" in result:
        c = num.n_constraints
        header += [str(s) for s in num.derivation.multipliers]
        header += [f"residual_{k + 1}" for k in range(c)] + [f"rate_residual_{k + 1}" for k in range(c)]
        parts += ["multipliers", "constraint_residual", "constraint_rate_residual"]
    batch = result["t"].ndim == 2

    def rows(res: dict[str, np.ndarray]) -> np.ndarray:
        cols = [res[p][:, None] if res[p].ndim == 1 else res[p] for p in parts]
        return np.concatenate(cols, axis=1)

    blocks = [rows({p: result[p][b] for p in parts}) for b in range(len(result["t"]))] if batch else [rows(result)]
    return csv_text(header, blocks, batch)


def csv_text(header: list[str], blocks: list[np.ndarray], batch: bool = False) -> str:
    """The one CSV writer of the numeric answers: a header line, then every row of each block
    (numbers as Python's shortest round-tripping repr); with ``batch`` a leading ``batch``
    column holds the block's index."""
    buf = io.StringIO()
    buf.write(",".join((["batch"] if batch else []) + header) + "\n")
    for b, block in enumerate(blocks):
        lead = f"{b}," if batch else ""
        for row in block:
            buf.write(lead + ",".join(repr(float(x)) for x in row) + "\n")
    return buf.getvalue()
