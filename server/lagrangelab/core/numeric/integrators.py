"""Time integrators for the second-order system q̈ = a(t, q, q̇).

Four methods, the fixed-step ones taking exactly one step per ``dt`` (so samples fall on
t_k = k·dt):

* ``euler`` (explicit): :math:`q_{k+1} = q_k + h\\dot q_k,\\; \\dot q_{k+1} = \\dot q_k + h a(t_k, q_k, \\dot q_k)`;
  first order, and its energy grows on an undamped oscillator.
* ``semi_implicit_euler`` (symplectic Euler): rates first, then coordinates with the NEW rates,
  :math:`\\dot q_{k+1} = \\dot q_k + h a(t_k, q_k, \\dot q_k),\\; q_{k+1} = q_k + h \\dot q_{k+1}`;
  first order, energy error bounded (it conserves a nearby "shadow" energy).
* ``rk4``: the classical Runge-Kutta method, :math:`y_{k+1} = y_k + \\tfrac h6(k_1 + 2k_2 + 2k_3 + k_4)`
  with y = (q, q̇); fourth order.
* ``dop853``: scipy's adaptive Dormand-Prince 8(5,3) (``solve_ivp(method="DOP853")``),
  evaluated at the sample times through ``t_eval`` (dense output).

Each fixed-step method exists three times, with the same formulas: as :func:`integrate_fixed`,
which calls an acceleration function on numpy arrays every stage (the reference path); as
generated source (:func:`fused_source`) with the model's acceleration code pasted in, so one
Python function runs the whole loop on local variables; and as a numba-compiled batch loop
(:func:`stage_source`, :func:`batch_source`; compiled and kept on disk by :mod:`.native`), which
also runs single runs once compiled. The state is (q, v): v = q̇, or a model's speeds ν
with q̇ = P(q) ν (then the coordinates move by the stage's ``_qd`` lines, :func:`_step_lines`).
The generated loop reads ``_keep[k]`` to decide which states to record.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

__all__ = [
    "INTEGRATORS",
    "FIXED_STEP",
    "IntegrationFailure",
    "integrate_fixed",
    "integrate_dop853",
    "fused_source",
    "energy_source",
    "rhs_source",
    "compile_source",
]

#: the one table of integrators: every list of them (the API's schemas, the lesson loader) reads these
INTEGRATORS = ("euler", "semi_implicit_euler", "rk4", "dop853")
FIXED_STEP = ("euler", "semi_implicit_euler", "rk4")
#: the integrators of the inverse-dynamics round trip (accurate enough to show drift, not error)
ROUND_TRIP = ("rk4", "dop853")

Accel = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


class IntegrationFailure(Exception):
    """The integration stopped: ``kind`` is ``diverged``, ``singular`` or ``timeout``, at time ``t``."""

    def __init__(self, kind: str, t: float, detail: Any = "") -> None:
        super().__init__(f"{kind} at t={t}")
        self.kind = kind
        self.t = float(t)
        self.detail = detail


class SingularPivot(Exception):
    """Raised by generated code when an LDLᵀ pivot of M is not positive."""

    def __init__(self, t: float, pivot: Any) -> None:
        super().__init__(t)
        self.t = t
        self.pivot = pivot


def _all_finite(*arrays: np.ndarray) -> bool:
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


def integrate_fixed(
    method: str,
    accel: Accel,
    q0: np.ndarray,
    v0: np.ndarray,
    dt: float,
    steps: int,
    keep: Sequence[bool],
    deadline: float = math.inf,
    rates: Accel | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Fixed-step integration on arrays; returns the kept (q, v), each (S, *q0.shape).

    ``accel(t, q, v)`` returns v̇ with the shape of ``q``; t_k = k·dt exactly. ``rates(t, q, v)``
    gives q̇ = P(q) v for a state in speeds (default q̇ = v).
    """
    if rates is None:
        def rates(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
            return v

    q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
    Qs, Vs = [q], [v]
    h2, h6 = dt / 2, dt / 6
    for k in range(steps):
        t = k * dt
        if not k & 1023 and time.perf_counter() > deadline:
            raise IntegrationFailure("timeout", t)
        if method == "euler":
            q, v = q + dt * rates(t, q, v), v + dt * accel(t, q, v)
        elif method == "semi_implicit_euler":
            v = v + dt * accel(t, q, v)
            q = q + dt * rates(t, q, v)
        elif method == "rk4":
            k1q, k1v = rates(t, q, v), accel(t, q, v)
            q2, v2 = q + h2 * k1q, v + h2 * k1v
            k2q, k2v = rates(t + h2, q2, v2), accel(t + h2, q2, v2)
            q3, v3 = q + h2 * k2q, v + h2 * k2v
            k3q, k3v = rates(t + h2, q3, v3), accel(t + h2, q3, v3)
            q4, v4 = q + dt * k3q, v + dt * k3v
            k4q, k4v = rates(t + dt, q4, v4), accel(t + dt, q4, v4)
            q = q + h6 * (k1q + 2 * (k2q + k3q) + k4q)
            v = v + h6 * (k1v + 2 * (k2v + k3v) + k4v)
        else:  # pragma: no cover - validated by the caller
            raise AssertionError(method)
        if not _all_finite(q, v):
            raise IntegrationFailure("diverged", (k + 1) * dt)
        if keep[k + 1]:
            Qs.append(q)
            Vs.append(v)
    return np.stack(Qs), np.stack(Vs)


def integrate_dop853(
    rhs: Callable[[float, np.ndarray], Any],
    y0: np.ndarray,
    t_eval: np.ndarray,
    rtol: float,
    atol: float,
) -> np.ndarray:
    """Adaptive DOP853 from t = 0, sampled at ``t_eval``; returns the states, (len(t_eval), 2n)."""
    with np.errstate(all="ignore"):
        sol = solve_ivp(rhs, (0.0, float(t_eval[-1])), y0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
    if sol.status != 0 or sol.y.shape[1] != len(t_eval):
        t_fail = float(sol.t[-1]) if len(sol.t) else 0.0
        raise IntegrationFailure("diverged", t_fail, sol.message)
    Y = sol.y.T
    if not np.all(np.isfinite(Y)):
        bad = int(np.argmax(~np.all(np.isfinite(Y), axis=1)))
        raise IntegrationFailure("diverged", float(t_eval[bad]))
    return Y


# ---- generated code ---------------------------------------------------------------------------

def _unpack_params(n_params: int) -> list[str]:
    """The parameters ``_pp{k}`` as locals, from the argument ``_P``."""
    return [f"_pp{k} = _P[{k}]" for k in range(n_params)]


def _stage(n: int, q: list[str], v: list[str]) -> list[str]:
    return [f"_sq{i} = {x}" for i, x in enumerate(q)] + [f"_sv{i} = {x}" for i, x in enumerate(v)]


def _step_lines(method: str, n: int, body: list[str], rates: Sequence[str] | None = None, nv: int | None = None) -> list[str]:
    """One step of ``method`` on locals ``_yq{i}``, ``_yv{i}`` at time ``_tk`` (body: v̇ code).

    ``rates``: lines computing the coordinate rates ``_qd{i}`` = (P(q) v)_i at a stage, for a
    state in speeds; None when v = q̇ (then the rates are the velocities themselves)."""
    if rates is not None:
        return _speed_step_lines(method, n, body, list(rates), n if nv is None else nv)
    yq = [f"_yq{i}" for i in range(n)]
    yv = [f"_yv{i}" for i in range(n)]
    out: list[str] = ["_t = _tk"] + _stage(n, yq, yv) + body
    if method == "euler":
        out += [f"_yq{i} = _yq{i} + _dt*_yv{i}" for i in range(n)]
        out += [f"_yv{i} = _yv{i} + _dt*_a{i}" for i in range(n)]
    elif method == "semi_implicit_euler":
        out += [f"_yv{i} = _yv{i} + _dt*_a{i}" for i in range(n)]
        out += [f"_yq{i} = _yq{i} + _dt*_yv{i}" for i in range(n)]
    elif method == "rk4":
        out += [f"_k1v{i} = _a{i}" for i in range(n)]
        # k1q = v; k2q = v + h/2 k1v, evaluated at q + h/2 k1q
        out += ["_t = _tk + _dt2"]
        out += [f"_k2q{i} = _yv{i} + _dt2*_k1v{i}" for i in range(n)]
        out += _stage(n, [f"_yq{i} + _dt2*_yv{i}" for i in range(n)], [f"_k2q{i}" for i in range(n)]) + body
        out += [f"_k2v{i} = _a{i}" for i in range(n)]
        out += [f"_k3q{i} = _yv{i} + _dt2*_k2v{i}" for i in range(n)]
        out += _stage(n, [f"_yq{i} + _dt2*_k2q{i}" for i in range(n)], [f"_k3q{i}" for i in range(n)]) + body
        out += [f"_k3v{i} = _a{i}" for i in range(n)]
        out += ["_t = _tk + _dt"]
        out += [f"_k4q{i} = _yv{i} + _dt*_k3v{i}" for i in range(n)]
        out += _stage(n, [f"_yq{i} + _dt*_k3q{i}" for i in range(n)], [f"_k4q{i}" for i in range(n)]) + body
        out += [f"_yq{i} = _yq{i} + _dt6*(_yv{i} + 2*(_k2q{i} + _k3q{i}) + _k4q{i})" for i in range(n)]
        out += [f"_yv{i} = _yv{i} + _dt6*(_k1v{i} + 2*(_k2v{i} + _k3v{i}) + _a{i})" for i in range(n)]
    else:  # pragma: no cover
        raise AssertionError(method)
    return out


def _speed_step_lines(method: str, n: int, body: list[str], rates: list[str], nv: int) -> list[str]:
    """:func:`_step_lines` for the state (q, ν) with q̇ = P(q) ν: the same formulas with the
    coordinates moved by the stage's ``_qd{i}`` instead of its velocities. Semi-implicit Euler
    updates ν first, then q with P(q_k) ν_{k+1}. ν may have fewer entries (``nv``) than q:
    Kane's independent speeds of a constrained model."""
    yq = [f"_yq{i}" for i in range(n)]
    yv = [f"_yv{i}" for i in range(nv)]
    R, Rv = range(n), range(nv)
    out: list[str] = ["_t = _tk"] + _stage(n, yq, yv) + body
    if method == "euler":
        out += rates
        out += [f"_yq{i} = _yq{i} + _dt*_qd{i}" for i in R] + [f"_yv{i} = _yv{i} + _dt*_a{i}" for i in Rv]
    elif method == "semi_implicit_euler":
        out += [f"_yv{i} = _yv{i} + _dt*_a{i}" for i in Rv]
        out += _stage(n, yq, yv) + rates + [f"_yq{i} = _yq{i} + _dt*_qd{i}" for i in R]
    elif method == "rk4":
        out += rates + [f"_k1q{i} = _qd{i}" for i in R] + [f"_k1v{i} = _a{i}" for i in Rv]
        for k, (h, prev) in enumerate((("_dt2", "_k1"), ("_dt2", "_k2"), ("_dt", "_k3")), start=2):
            out += [f"_t = _tk + {h}"]
            out += _stage(n, [f"_yq{i} + {h}*{prev}q{i}" for i in R], [f"_yv{i} + {h}*{prev}v{i}" for i in Rv]) + body + rates
            out += [f"_k{k}q{i} = _qd{i}" for i in R] + [f"_k{k}v{i} = _a{i}" for i in Rv]
        out += [f"_yq{i} = _yq{i} + _dt6*(_k1q{i} + 2*(_k2q{i} + _k3q{i}) + _k4q{i})" for i in R]
        out += [f"_yv{i} = _yv{i} + _dt6*(_k1v{i} + 2*(_k2v{i} + _k3v{i}) + _k4v{i})" for i in Rv]
    else:  # pragma: no cover
        raise AssertionError(method)
    return out


_LOOP_NAMES = {"_state0", "_dt", "_N", "_keep", "_rec", "_deadline", "_clock", "_dt2", "_dt6", "_append", "_k", "_t", "_tk", "_c", "_e", "_P"}


def _check_names(body: list[str], n: int) -> None:
    """The stage code must not assign a name the loop itself uses."""
    loop = _LOOP_NAMES | {f"{p}{i}" for p in ("_yq", "_yv", "_k1q", "_k1v", "_k2q", "_k2v", "_k3q", "_k3v", "_k4q", "_k4v")
                          for i in range(n)}
    assigned = {line.split("=", 1)[0].strip() for line in body if "=" in line and not line.startswith("if ")}
    clash = assigned & loop
    if clash:  # pragma: no cover - a code-generation bug, never user input
        raise AssertionError(f"generated names clash with the loop's: {sorted(clash)}")


def fused_source(method: str, n: int, body: list[str], backend: str, pre: Sequence[str] = (), n_params: int = 0,
                 rates: Sequence[str] | None = None, nv: int | None = None) -> str:
    """Source of ``_run(_state0, _dt, _N, _keep, _rec, _deadline, _clock, _P)``: the whole loop.

    ``body`` computes ``_a{i}`` from ``_sq{i}``, ``_sv{i}``, ``_t`` and the parameters
    ``_pp{k}`` (unpacked from ``_P``); ``pre`` (constants of the parameters) runs once, before
    the loop. Kept states are appended to ``_rec`` as tuples ``(q..., v...)``. Failures leave
    as ``_Fail(kind, t, detail)``. ``rates``: see :func:`_step_lines`.
    """
    nv = n if nv is None else nv
    _check_names(list(pre) + body + list(rates or ()), max(n, nv))
    state = ", ".join([f"_yq{i}" for i in range(n)] + [f"_yv{i}" for i in range(nv)])
    check_sum = " + ".join([f"_yq{i}" for i in range(n)] + [f"_yv{i}" for i in range(nv)])
    bad = "_c - _c != 0.0" if backend == "math" else "numpy.any(_c - _c != 0.0)"
    step = _step_lines(method, n, body, rates, nv)
    lines = [
        "def _run(_state0, _dt, _N, _keep, _rec, _deadline, _clock, _P):",
        f"    {state}, = _state0",
        *["    " + x for x in _unpack_params(n_params) + list(pre)],
        "    _dt2 = _dt/2",
        "    _dt6 = _dt/6",
        "    _append = _rec.append",
        "    _k = 0",
        "    _t = 0.0",
        "    try:",
        "        for _k in range(_N):",
        "            _tk = _k*_dt",
        "            if not _k & 1023 and _clock() > _deadline:",
        "                raise _Fail('timeout', _tk, '')",
    ]
    lines += ["            " + s for s in step]
    lines += [
        f"            _c = {check_sum}",
        f"            if {bad}:",
        "                raise _Fail('diverged', (_k + 1)*_dt, '')",
        "            if _keep[_k + 1]:",
        f"                _append(({state},))",
        "    except _Singular as _e:",
        "        raise _Fail('singular', _e.t, _e.pivot) from None",
        "    except (ArithmeticError, ValueError) as _e:",
        "        raise _Fail('diverged', _t, str(_e)) from None",
    ]
    return "\n".join(lines) + "\n"


def _constant_names(pre: Sequence[str], n_params: int) -> list[str]:
    """The parameters, then the constants ``pre`` assigns: the layout of the array ``_C``."""
    return [f"_pp{k}" for k in range(n_params)] + [line.split("=", 1)[0].strip() for line in pre]


def stage_source(n: int, body: list[str], pre: Sequence[str] = (), n_params: int = 0) -> str:
    """Source of ``_accel(_t, _sq0.., _sv0.., _C)`` → ``(_a0, …, _a{n-1}, bad)`` for numba.

    The acceleration code of one stage as its own function, so that a batch loop calls it once
    per stage instead of pasting it four times (RK4): numba's compile time grows faster than
    the code, and one copy compiles in about a quarter of the time (1.9 s instead of 6.4 s for
    a six-link arm) while running within 12 % as fast. A non-positive pivot of the LDLᵀ solve
    returns zeros with ``bad = 2`` instead of raising: compiled code reports, the caller raises.
    ``_C`` holds the parameters and the constants of ``pre`` (:func:`_constant_names`),
    computed once per batch by the loop of :func:`batch_source`.
    """
    args = ", ".join(["_t"] + [f"_sq{i}" for i in range(n)] + [f"_sv{i}" for i in range(n)] + ["_C"])
    failed = "return (" + ", ".join(["0.0"] * n) + ", 2)"
    lines = [f"def _accel({args}):"]
    lines += [f"    {name} = _C[{j}]" for j, name in enumerate(_constant_names(pre, n_params))]
    lines += ["    " + re.sub(r"raise _Singular\([^)]*\)", failed, line) for line in body]
    lines.append("    return (" + ", ".join(f"_a{i}" for i in range(n)) + ", 0)")
    return "\n".join(lines) + "\n"


def batch_source(method: str, n: int, pre: Sequence[str] = (), n_params: int = 0, energy: Sequence[str] = ()) -> str:
    """Source of ``_run_batch(_Y0, _dt, _N, _keepk, _out, _status, _tfail, _P)`` for numba.

    The step of :func:`fused_source`, its stages calling ``_accel`` (:func:`stage_source`,
    compiled separately and given as a global), looped over the rows of ``_Y0`` (B, 2n): kept
    states (at the sorted step indices ``_keepk``) go to ``_out`` (B, S, 2n). Instead of
    raising, a non-positive pivot sets ``_status[b] = 2`` and a non-finite state
    ``_status[b] = 1``, with the time in ``_tfail[b]``. ``energy``: lines computing ``_Ek``
    and ``_Ep`` (K and V) from ``_yq{i}``, ``_yv{i}`` and the parameters; with them each kept
    sample also stores K and V (``_out`` is then (B, S, 2n + 2)), so the energies of a large
    batch cost no second pass over its samples.
    """
    consts = _constant_names(pre, n_params)
    call = ", ".join(f"_a{i}" for i in range(n)) + ", _sb = _accel(" + ", ".join(
        ["_t"] + [f"_sq{i}" for i in range(n)] + [f"_sv{i}" for i in range(n)] + ["_C"]) + ")"
    body = [call, "_bad = _bad | _sb"]
    _check_names(body, n)
    names = [f"_yq{i}" for i in range(n)] + [f"_yv{i}" for i in range(n)]
    check_sum = " + ".join(names)
    step = _step_lines(method, n, body)
    store = [f"_out[_b, _s, {j}] = {name}" for j, name in enumerate(names)]
    if energy:
        store += list(energy) + [f"_out[_b, _s, {2 * n}] = _Ek", f"_out[_b, _s, {2 * n + 1}] = _Ep"]
    lines = [
        "def _run_batch(_Y0, _dt, _N, _keepk, _out, _status, _tfail, _P):",
        *["    " + x for x in _unpack_params(n_params) + list(pre)],
        f"    _C = numpy.empty({len(consts)})",
        *[f"    _C[{j}] = {name}" for j, name in enumerate(consts)],
        "    _S = _keepk.shape[0]",
        "    _dt2 = _dt/2",
        "    _dt6 = _dt/6",
        "    for _b in range(_Y0.shape[0]):",
    ]
    lines += [f"        {name} = _Y0[_b, {j}]" for j, name in enumerate(names)]
    lines += ["        _s = 0", "        if _S > 0 and _keepk[0] == 0:"]
    lines += ["            " + x for x in store] + ["            _s = 1"]
    lines += ["        for _k in range(_N):", "            _tk = _k*_dt", "            _bad = 0"]
    lines += ["            " + x for x in step]
    lines += [
        f"            _c = {check_sum}",
        "            if _bad != 0 or _c - _c != 0.0:",
        "                _status[_b] = 2 if _bad != 0 else 1",
        "                _tfail[_b] = _tk",
        "                break",
        "            if _s < _S and _keepk[_s] == _k + 1:",
    ]
    lines += ["                " + x for x in store] + ["                _s += 1"]
    return "\n".join(lines) + "\n"


def energy_source(n: int, energy: Sequence[str], n_params: int = 0) -> str:
    """Source of ``_kv(_yq0, …, _yv0, …, _P)`` → (K, V): the lines ``energy`` (computing ``_Ek``
    and ``_Ep`` from the state and the parameters) as a function of their own, which the batch
    loop calls at each kept sample when pasting a long K into the loop would lengthen its
    compile."""
    args = ", ".join([f"_yq{i}" for i in range(n)] + [f"_yv{i}" for i in range(n)] + ["_P"])
    lines = [f"def _kv({args}):", *["    " + x for x in _unpack_params(n_params)], *["    " + x for x in energy],
             "    return (_Ek, _Ep)"]
    return "\n".join(lines) + "\n"


def rhs_source(n: int, body: list[str], pre: Sequence[str] = (), n_params: int = 0,
               rates: Sequence[str] | None = None, nv: int | None = None) -> str:
    """Source of ``_rhs(_t, _y, _P)`` → [q̇..., v̇...] for scipy (math errors give NaN, so the
    adaptive step is rejected rather than the run aborted); q̇ = v, or the ``rates`` lines'
    ``_qd{i}`` for a state in speeds."""
    nv = n if nv is None else nv
    unpack = ", ".join([f"_sq{i}" for i in range(n)] + [f"_sv{i}" for i in range(nv)])
    qd = "_sv" if rates is None else "_qd"
    body = body + list(rates or ())
    out = ", ".join([f"{qd}{i}" for i in range(n)] + [f"_a{i}" for i in range(nv)])
    lines = [
        "def _rhs(_t, _y, _P):",
        f"    {unpack}, = _y",
        "    try:",
    ]
    lines += ["        " + x for x in _unpack_params(n_params) + list(pre)]
    lines += ["        " + s for s in body]
    lines += [
        "    except _Singular as _e:",
        "        raise _Fail('singular', _e.t, _e.pivot) from None",
        "    except (ArithmeticError, ValueError):",
        f"        return [math.nan]*{n + nv}",
        f"    return [{out}]",
    ]
    return "\n".join(lines) + "\n"


def compile_source(source: str, name: str, extra_globals: dict[str, Any] | None = None) -> Callable:
    """Compile generated source (built only from printed sympy expressions, never from request
    text) and return the function ``name``."""
    namespace: dict[str, Any] = {
        "math": math,
        "numpy": np,
        "_Fail": IntegrationFailure,
        "_Singular": SingularPivot,
        "_clock": time.perf_counter,
        "_deadline": math.inf,
    }
    namespace |= extra_globals or {}
    exec(compile(source, f"<lagrangelab-generated {name}>", "exec"), namespace)
    return namespace[name]
