"""Simulation of the mobile robot in body-frame velocities (the contract's ``nu0``/``pose0`` form).

The free robot (``mobile_robot``) integrates the state (X, Y, ψ, u, v, r):

.. math::

    M_{RB}\\,\\dot\\nu = \\tau(t, \\cdot) - C_{RB}(\\nu)\\,\\nu, \\qquad
    \\dot X = u\\cos\\psi - v\\sin\\psi,\\quad \\dot Y = u\\sin\\psi + v\\cos\\psi,\\quad \\dot\\psi = r

with τ = (F_x, F_y, M_z) given as expressions of t (and, if wanted, of the state). The
differential drive (``differential_drive``) integrates (X, Y, ψ, u, r) with v ≡ 0 and the reduced
equations M_red (u̇, ṙ) = τ_red(τ_R, τ_L) − h_red(u, r); its multiplier λ(t) (the lateral tyre
force, body +y at B) is evaluated from the derived λ = m(u r + x_bc ṙ − y_bc r²) at each sample.
Both use the matrices derived in :mod:`.mobile`, never typed-in equations.

Integrators: ``euler``, ``semi_implicit_euler`` (velocities ν first, then the pose with the new
ν), ``rk4`` (one step per dt) and ``dop853`` (scipy, rtol 1e-10 and atol 1e-12 unless given),
sampled at t_k = k·dt.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from .derivation import Derivation
from .errors import ModelError
from .expressions import parse_expression
from .mobile import BodyFrameResult, ReducedResult, derive_body_frame, derive_reduced
from .model import model_key
from .simulation import sample_indices, time_steps

__all__ = ["MobileSystem", "compile_mobile", "simulate_mobile", "to_csv", "INTEGRATORS", "MAX_STEPS"]

INTEGRATORS = ("euler", "semi_implicit_euler", "rk4", "dop853")
#: the most integration steps (times the batch size) one request may ask for
MAX_STEPS = 400_000
MAX_BATCH = 64
TIME_LIMIT_S = 20.0
REQUEST_KEYS = frozenset({
    "model", "params", "nu0", "pose0", "q0", "qdot0", "inputs", "t_final", "dt", "integrator",
    "rtol", "atol", "samples", "format",
})


@dataclass
class MobileSystem:
    """Compiled first-order dynamics y' = f(t, y) of one mobile robot at fixed parameters.

    ``y`` is (X, Y, ψ, u, v, r) for the free robot and (X, Y, ψ, u, r) with the constraint.
    """

    constrained: bool
    n_pose: int
    rhs: Callable[..., tuple]  # (t, *y) -> y'
    inputs: Callable[..., tuple]  # (t, *y) -> input values
    energy: Callable[..., float]  # (*nu_state) -> K
    multiplier: Callable[..., float] | None  # (u, r, u_dot, r_dot) -> λ
    input_names: list[str]

    def nu(self, y: np.ndarray) -> np.ndarray:
        """(u, v, r) rows from states (v = 0 with the constraint)."""
        y = np.atleast_2d(y)
        if self.constrained:
            return np.stack([y[:, 3], np.zeros(len(y)), y[:, 4]], axis=1)
        return y[:, 3:6]


def _fail(message: str, where: str, code: str = "bad_shape") -> ModelError:
    return ModelError(code, message, where)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise _fail("Expected a finite number.", where)
    return float(value)


def _vector(value: Any, sizes: tuple[int, ...], where: str) -> list[list[float]] | None:
    """A vector of ``sizes`` numbers, or a batch (list of such vectors); None when absent."""
    if value is None:
        return None
    if not isinstance(value, list) or not value:
        raise _fail(f"Expected a list of {' or '.join(map(str, sizes))} numbers.", where)
    if all(isinstance(v, list) for v in value):
        if len(value) > MAX_BATCH:
            raise _fail(f"A batch may hold at most {MAX_BATCH} initial states.", where, "too_large")
        return [_vector(v, sizes, f"{where}[{i}]")[0] for i, v in enumerate(value)]  # type: ignore[index]
    if len(value) not in sizes:
        raise _fail(f"Expected {' or '.join(map(str, sizes))} numbers, got {len(value)}.", where)
    return [[_number(v, f"{where}[{i}]") for i, v in enumerate(value)]]


#: compiled systems by (model content, parameter values, input texts): a class running the same
#: lesson plot compiles each once, like the general simulator's per-model code cache
_COMPILED: dict[tuple, MobileSystem] = {}
_COMPILED_MAX = 128


def compiled_mobile(d: Derivation, params: dict[sp.Symbol, float], inputs: list[Any] | None) -> MobileSystem:
    """:func:`compile_mobile`, cached when the inputs are plain expression strings."""
    texts = None if inputs is None else tuple(inputs) if isinstance(inputs, list) and all(isinstance(x, str) for x in inputs) else False
    if texts is False:
        return compile_mobile(d, params, inputs)
    key = (model_key(d.model.data), tuple(sorted((str(k), float(v)) for k, v in params.items())), texts)
    hit = _COMPILED.get(key)
    if hit is None:
        hit = compile_mobile(d, params, inputs)
        if len(_COMPILED) >= _COMPILED_MAX:
            _COMPILED.clear()
        _COMPILED[key] = hit
    return hit


def compile_mobile(
    d: Derivation,
    params: dict[sp.Symbol, float],
    inputs: list[Any] | None,
) -> MobileSystem:
    """Compile the derived body-frame dynamics with ``params`` and the input expressions.

    ``inputs`` are expression strings of t, the pose (X, Y, psi), the velocities (u, v, r) and the
    parameters: (F_x, F_y, M_z) for the free robot, (tau_R, tau_L) for the differential drive.
    """
    bf: BodyFrameResult = d.extras.get("mobile_body_frame") or derive_body_frame(d)
    constrained = d.constraint_matrix is not None
    red: ReducedResult | None = None
    if constrained:
        red = d.extras.get("mobile_reduced") or derive_reduced(d, bf)
    s = bf.symbols
    m = d.model
    sub = {k: sp.Float(v) for k, v in params.items()}
    pose = list(m.q)
    input_syms = list(m.inputs) if constrained else list(s.wrench)
    names = [str(x) for x in input_syms]
    allowed = {str(x): x for x in pose + s.nu} | {"t": m.t} | {str(p): p for p in m.parameters}
    if inputs is None:
        inputs = ["0"] * len(input_syms)
    if not isinstance(inputs, list) or len(inputs) != len(input_syms):
        raise _fail(f"'inputs' must be {len(input_syms)} expressions of t ({', '.join(names)}).", "inputs")
    exprs = [parse_expression(text, allowed, f"inputs[{i}]").xreplace(sub) for i, text in enumerate(inputs)]
    if constrained:
        exprs = [e.xreplace({s.v: 0}) for e in exprs]
    tau = dict(zip(input_syms, exprs))

    if constrained:
        assert red is not None
        M = red.mass_matrix.xreplace(sub)
        vel = [s.u, s.r]
        force = sp.Matrix(red.driving).xreplace(sub).xreplace(tau) - red.bias.xreplace(sub)
        rates = bf.pose_rates.xreplace({s.v: 0})
    else:
        M = bf.mass_matrix.xreplace(sub)
        vel = list(s.nu)
        force = sp.Matrix(exprs) - (bf.coriolis_matrix * sp.Matrix(s.nu)).xreplace(sub)
        rates = bf.pose_rates
    Mn = np.array(M.tolist(), dtype=float)
    if not np.all(np.isfinite(Mn)) or np.linalg.cond(Mn) > 1e12 or np.linalg.eigvalsh(Mn).min() <= 0:
        raise _fail(
            "The body-frame mass matrix is singular for these parameters (is I_z zero?).", "params",
            "singular_mass_matrix",
        )
    Minv = sp.Matrix(np.linalg.inv(Mn).tolist())
    accel = Minv * force
    state = pose + vel
    args = [m.t] + state
    rhs = sp.lambdify(args, list(rates) + list(accel), modules="math", cse=True)
    inputs_fn = sp.lambdify(args, exprs, modules="math", cse=True)
    energy_expr = bf.lagrangian.xreplace(sub)
    if constrained:
        energy_expr = energy_expr.xreplace({s.v: 0})
    energy = sp.lambdify(vel, energy_expr, modules="math")
    mult = None
    if red is not None:
        mult = sp.lambdify([s.u, s.r, s.u_dot, s.r_dot], red.lateral_force.xreplace(sub), modules="math")
    return MobileSystem(constrained, 3, rhs, inputs_fn, energy, mult, names)


# ---- integration ------------------------------------------------------------------------------


class _Stop(Exception):
    def __init__(self, code: str, t: float) -> None:
        super().__init__(code)
        self.code, self.t = code, t


def _call(f: Callable[..., tuple], t: float, y: list[float]) -> list[float]:
    try:
        out = f(t, *y)
    except (ArithmeticError, ValueError):
        raise _Stop("diverged", t) from None
    return [float(v) for v in out]


def _fixed(method: str, sys_: MobileSystem, y0: list[float], dt: float, steps: int, deadline: float) -> np.ndarray:
    f, n, npose = sys_.rhs, len(y0), sys_.n_pose
    y = list(y0)
    out = np.empty((steps + 1, n))
    out[0] = y
    h2, h6 = dt / 2, dt / 6
    for k in range(steps):
        t = k * dt
        if not k & 1023 and time.perf_counter() > deadline:
            raise _Stop("timeout", t)
        if method == "euler":
            a = _call(f, t, y)
            y = [y[i] + dt * a[i] for i in range(n)]
        elif method == "semi_implicit_euler":
            a = _call(f, t, y)
            vel = [y[i] + dt * a[i] for i in range(npose, n)]
            rates = _call(f, t, y[:npose] + vel)[:npose]
            y = [y[i] + dt * rates[i] for i in range(npose)] + vel
        else:  # rk4
            k1 = _call(f, t, y)
            k2 = _call(f, t + h2, [y[i] + h2 * k1[i] for i in range(n)])
            k3 = _call(f, t + h2, [y[i] + h2 * k2[i] for i in range(n)])
            k4 = _call(f, t + dt, [y[i] + dt * k3[i] for i in range(n)])
            y = [y[i] + h6 * (k1[i] + 2 * (k2[i] + k3[i]) + k4[i]) for i in range(n)]
        if not all(math.isfinite(v) for v in y):
            raise _Stop("diverged", (k + 1) * dt)
        out[k + 1] = y
    return out


def _dop853(sys_: MobileSystem, y0: list[float], t_eval: np.ndarray, rtol: float, atol: float, deadline: float) -> np.ndarray:
    def fun(t: float, y: np.ndarray) -> list[float]:
        if time.perf_counter() > deadline:
            raise _Stop("timeout", t)
        try:
            return _call(sys_.rhs, t, list(y))
        except _Stop:
            return [math.nan] * len(y)

    with np.errstate(all="ignore"):
        sol = solve_ivp(fun, (0.0, float(t_eval[-1])), np.array(y0, dtype=float), method="DOP853",
                        t_eval=t_eval, rtol=rtol, atol=atol)
    if sol.status != 0 or sol.y.shape[1] != len(t_eval) or not np.all(np.isfinite(sol.y)):
        raise _Stop("diverged", float(sol.t[-1]) if len(sol.t) else 0.0)
    return sol.y.T


def _initial_states(request: dict[str, Any], d: Derivation, constrained: bool) -> list[list[float]]:
    """(pose, velocities) rows from ``pose0``/``nu0`` (or ``q0``/``qdot0``)."""
    nu_sizes = (2, 3) if constrained else (3,)
    pose0 = _vector(request.get("pose0"), (3,), "pose0")
    nu0 = _vector(request.get("nu0"), nu_sizes, "nu0")
    nu_where = "nu0"
    if pose0 is None and nu0 is None and (request.get("q0") is not None or request.get("qdot0") is not None):
        pose0 = _vector(request.get("q0"), (3,), "q0")
        qdot0 = _vector(request.get("qdot0"), (3,), "qdot0")
        if qdot0 is not None:
            base = pose0 or [[0.0, 0.0, 0.0]]
            if len(base) not in (1, len(qdot0)):
                raise _fail("q0 and qdot0 hold different numbers of states.", "qdot0")
            nu0 = []
            for i, qd in enumerate(qdot0):
                psi = base[i if len(base) > 1 else 0][2]
                c, s_ = math.cos(psi), math.sin(psi)
                nu0.append([c * qd[0] + s_ * qd[1], -s_ * qd[0] + c * qd[1], qd[2]])
            nu_where = "qdot0"
    pose0 = pose0 or [[0.0, 0.0, 0.0]]
    nu0 = nu0 or [[0.0] * nu_sizes[-1]]
    count = max(len(pose0), len(nu0))
    if len(pose0) not in (1, count) or len(nu0) not in (1, count):
        raise _fail("pose0 and nu0 hold different numbers of initial states.", "nu0")
    rows = []
    for i in range(count):
        p = pose0[i if len(pose0) > 1 else 0]
        v = nu0[i if len(nu0) > 1 else 0]
        if constrained:  # noqa: SIM102 - left nested while this file is being rewritten
            if len(v) == 3:
                if abs(v[1]) > 1e-12:
                    raise _fail(
                        "The differential drive cannot slide sideways: the sway velocity v must be 0.", nu_where
                    )
                v = [v[0], v[2]]
        rows.append(list(p) + list(v))
    return rows


def simulate_mobile(d: Derivation, request: dict[str, Any]) -> dict[str, Any]:
    """Simulate a mobile robot; ``request`` holds the contract's simulate fields.

    Returns ``t``, ``pose`` ([X, Y, psi] rows), ``nu`` ([u, v, r] rows), ``q`` (= pose), ``qdot``
    (pose rates), ``inputs`` (their values at the samples), ``energy`` (K = ½ νᵀ M_RB ν; there is
    no potential energy on flat ground) and, with the constraint, ``multipliers`` ([λ] rows). With a
    batch of initial states every array but ``t`` gains a leading batch axis.
    """
    if not isinstance(request, dict):
        raise _fail("The request must be a JSON object.", "")
    for key in request:
        if key not in REQUEST_KEYS:
            raise _fail(f"Unknown field '{key}' (the mobile robot takes nu0, pose0, inputs, t_final, dt, ...).", str(key))
    if request.get("format", "json") not in ("json", "csv"):
        raise _fail("'format' must be 'json' or 'csv'.", "format")
    params = d.model.defaults(request.get("params"))
    constrained = d.constraint_matrix is not None
    t_final = _number(request.get("t_final"), "t_final")
    dt = _number(request.get("dt"), "dt")
    steps = time_steps(t_final, dt)
    method = request.get("integrator", "rk4")
    if method not in INTEGRATORS:
        raise _fail(f"Unknown integrator {method!r}; use one of {', '.join(INTEGRATORS)}.", "integrator")
    rtol = _number(request.get("rtol", 1e-10), "rtol")
    atol = _number(request.get("atol", 1e-12), "atol")
    if rtol <= 0 or atol <= 0:
        raise _fail("rtol and atol must be positive.", "rtol" if rtol <= 0 else "atol")
    states = _initial_states(request, d, constrained)
    batch = any(
        isinstance(request.get(k), list) and any(isinstance(v, list) for v in request[k])
        for k in ("pose0", "nu0", "q0", "qdot0")
    )
    if len(states) * steps > MAX_STEPS:
        raise _fail(
            f"The request asks for {len(states) * steps} integration steps; the limit is {MAX_STEPS}.", "t_final", "too_large"
        )
    keep = sample_indices(steps, request.get("samples"))
    sys_ = compiled_mobile(d, params, request.get("inputs"))
    t_all = np.arange(steps + 1) * dt
    t_keep = t_all[keep]
    deadline = time.perf_counter() + TIME_LIMIT_S
    runs = []
    for y0 in states:
        try:
            if method == "dop853":
                Y = _dop853(sys_, y0, t_keep, rtol, atol, deadline)
            else:
                Y = _fixed(method, sys_, y0, dt, steps, deadline)[keep]
        except _Stop as stop:
            if stop.code == "timeout":
                raise _fail(f"The simulation took longer than {TIME_LIMIT_S:g} s (stopped at t = {stop.t:g}).", "", "timeout") from None
            raise _fail(f"The simulation diverged at t = {stop.t:g} (the state became infinite or undefined).", "", "diverged") from None
        runs.append(_outputs(sys_, t_keep, Y))
    out: dict[str, Any] = {"t": t_keep.tolist(), "integrator": method, "input_names": sys_.input_names}
    for key in runs[0]:
        out[key] = [r[key] for r in runs] if batch else runs[0][key]
    return out


def _outputs(sys_: MobileSystem, t: np.ndarray, Y: np.ndarray) -> dict[str, Any]:
    rates = np.array([_call(sys_.rhs, float(tk), list(y)) for tk, y in zip(t, Y)])
    try:
        inputs = [[float(v) for v in sys_.inputs(float(tk), *y)] for tk, y in zip(t, Y)]
    except (ArithmeticError, ValueError):
        raise _fail("An input expression cannot be evaluated along the motion.", "inputs", "diverged") from None
    nu = sys_.nu(Y)
    vel = Y[:, 3:]
    res: dict[str, Any] = {
        "pose": Y[:, :3].tolist(),
        "nu": nu.tolist(),
        "q": Y[:, :3].tolist(),
        "qdot": rates[:, :3].tolist(),
        "inputs": inputs,
        "energy": [float(sys_.energy(*v)) for v in vel],
    }
    if sys_.multiplier is not None:
        res["multipliers"] = [[float(sys_.multiplier(y[3], y[4], a[3], a[4]))] for y, a in zip(Y, rates)]
    return res


def to_csv(result: dict[str, Any], d: Derivation) -> str:
    """CSV text of a :func:`simulate_mobile` result: t, the pose, the pose rates, u, v, r, the
    energy, the inputs and (with the constraint) the multiplier; a batch adds a ``batch`` column."""
    m = d.model
    header = ["t", *m.coordinate_names, *(str(s) for s in m.qd), "u", "v", "r", "energy", *result["input_names"]]
    parts = ["pose", "qdot", "nu", "energy", "inputs"]
    if "multipliers" in result:
        header += [str(s) for s in d.multipliers]
        parts.append("multipliers")
    batch = bool(result["pose"]) and isinstance(result["pose"][0][0], list)
    t = np.asarray(result["t"], dtype=float)[:, None]

    def block(get: Callable[[str], Any]) -> np.ndarray:
        cols = [np.asarray(get(p), dtype=float) for p in parts]
        return np.concatenate([t] + [c[:, None] if c.ndim == 1 else c for c in cols], axis=1)

    lines = [",".join((["batch"] if batch else []) + header)]
    count = len(result["pose"]) if batch else 1
    for b in range(count):
        rows = block(lambda p: result[p][b]) if batch else block(lambda p: result[p])  # noqa: B023 - called at once
        lead = f"{b}," if batch else ""
        lines += [lead + ",".join(repr(float(x)) for x in row) for row in rows]
    return "\n".join(lines) + "\n"


# ---- inverse dynamics in the body frame ---------------------------------------------------------

def _body_frame_maps(d: Derivation, bf: BodyFrameResult) -> list[sp.Expr]:
    """The entries of P(ψ) (q̇ = P ν) and A(ψ) (τ = A · wrench), parameters kept as symbols;
    built once per derivation and kept on it (pickles leave ``_`` attributes out)."""
    hit = d.__dict__.get("_body_frame_maps")
    if hit is None:
        P = bf.pose_rates.jacobian(sp.Matrix(bf.symbols.nu))
        hit = d.__dict__["_body_frame_maps"] = list(P) + list(bf.wrench_map)
    return hit


def body_frame_view(num: Any, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray) -> dict[str, np.ndarray] | None:
    """The mobile robot's inverse dynamics seen from the body: ν = (u, v, r) and the wrench
    (F_x, F_y, M_z) at B, from samples of the pose q = (X, Y, ψ), its rates and the
    generalized forces τ = (F_X, F_Y, M_z) that :func:`.simulation.inverse_dynamics` computed
    for the numeric model ``num``.

    Both come from the derivation's own maps: q̇ = P(ψ) ν (``pose_rates``) and
    τ = A(ψ) (F_x, F_y, M_z) (``wrench_map``, from the virtual work of a body-frame wrench),
    lambdified once per model (``NumericCore.vector_function``) and solved sample by sample.
    None when the model has no body frame (not a free mobile robot).
    """
    d = num.derivation
    bf: BodyFrameResult | None = d.extras.get("mobile_body_frame")
    if bf is None or d.constraint_matrix is not None:
        return None
    entries = num.core.vector_function(_body_frame_maps(d, bf))
    Q, V = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
    S = len(Q)
    with np.errstate(all="ignore"):
        flat = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (S,))
                         for v in entries(*Q.T, *V.T, np.zeros(S), *num.pvals)], axis=1)
    Ps, As = flat[:, :9].reshape(S, 3, 3), flat[:, 9:].reshape(S, 3, 3)
    nu = np.linalg.solve(Ps, V[..., None])[..., 0]
    wrench = np.linalg.solve(As, np.asarray(tau, dtype=float)[..., None])[..., 0]
    return {"nu": nu, "wrench": wrench}
