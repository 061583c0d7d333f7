"""The engine's M, C, g and equations against finite differences of energies computed here.

K and V are built numerically in this file from each model's own kinematics (the model JSON's
``com``, ``rotation_z``/``rotation`` strings, parsed by sympy's own parser and lambdified; for a
kinematic tree, ``links``, the transforms composed here in numpy, ⁰T_c = ⁰T_p T(xyz, rpy)
T_joint(q), with Rodrigues' rotation about the joint axis): centre velocities v_i = dr_i/dt by the complex step Im r_i(q + iε q̇)/ε, K = Σ ½ m_i |v_i|² + ½ ω_iᵀ I_i ω_i,
V = −Σ m_i g·r_i + V_extra. Then, at the default parameters and random states,

    M_ij      = ∂²K/∂q̇_i∂q̇_j                      (central differences in q̇),
    g_k       = ∂V/∂q_k                            (central differences in q),
    (C q̇ + g)_k = d/dt ∂K/∂q̇_k |_(q̈=0) − ∂K/∂q_k + ∂V/∂q_k,
    τ_k       = d/dt ∂K/∂q̇_k − ∂K/∂q_k + ∂V/∂q_k + ∂D/∂q̇_k.

The default run checks each built-in at the first state of its seeded sequence; the reference
set (``pytest -m reference``, in ``make test``) at the next three, and the 6-DOF arm at all four.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
import sympy as sp

from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data, builtin_ids
from shared import builtin_params

RNG_SEED = 12345
STATES = 4
#: the states of a built-in that the default run checks; the rest are the reference set's
DEFAULT_STATES = 1


def _with_states(params: list) -> list:
    """Each of ``params`` (from :func:`shared.builtin_params`) as (model id, which states): a
    default case at the first state and a ``reference`` case at the others; a built-in marked
    ``reference`` already (the 6-DOF arm, shared.SLOW_BUILTINS) at all of them."""
    out = []
    for p in params:
        mid, marks = (p.values[0], list(p.marks)) if hasattr(p, "values") else (p, [])
        if any(m.name == "reference" for m in marks):
            out.append(pytest.param((mid, range(STATES)), marks=marks, id=mid))
            continue
        out.append(pytest.param((mid, range(DEFAULT_STATES)), marks=marks, id=mid))
        out.append(pytest.param((mid, range(DEFAULT_STATES, STATES)), marks=[*marks, pytest.mark.reference],
                                id=f"{mid}-more-states"))
    return out


#: every built-in, the 6-DOF arm (too big for the default run) marked slow and reference: see
#: shared.SLOW_BUILTINS
MODELS = _with_states(builtin_params())


@dataclass
class Energies:
    n: int
    K: Callable[[np.ndarray, np.ndarray], float]
    V: Callable[[np.ndarray], float]
    D: Callable[[np.ndarray, np.ndarray], float]
    has_applied_forces: bool


@functools.cache
def _energies(model_id: str) -> Energies:
    data = builtin_data(model_id)
    coords = data["coordinates"]
    params = {name: float(v) for name, v in data["parameters"].items()}
    syms = {name: sp.Symbol(name, real=True) for name in list(coords) + list(params)}
    syms |= {f"{c}_dot": sp.Symbol(f"{c}_dot", real=True) for c in coords}
    values = {syms[k]: v for k, v in params.items()}

    def parse(text) -> sp.Expr:
        return sp.parse_expr(str(text), local_dict=syms).xreplace(values)

    q = [syms[c] for c in coords]
    qd = [syms[f"{c}_dot"] for c in coords]
    n = len(q)
    grav = np.array([float(parse(e)) for e in data["gravity"]]) if data.get("gravity") else np.zeros(3)
    bodies = []
    for b in data.get("bodies", []):
        mass = float(parse(b["mass"]))
        r = sp.lambdify(q, sp.Matrix([parse(e) for e in b["com"]]), "numpy")
        if "rotation_z" in b:
            c, s = sp.cos(parse(b["rotation_z"])), sp.sin(parse(b["rotation_z"]))
            rot = sp.lambdify(q, sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]]), "numpy")
            inertia = np.diag([0.0, 0.0, float(parse(b.get("inertia", 0)))])
        elif "rotation" in b:
            rot = sp.lambdify(q, sp.Matrix([[parse(e) for e in row] for row in b["rotation"]]), "numpy")
            inertia = np.array([[float(parse(e)) for e in row] for row in b.get("inertia", [[0] * 3] * 3)])
        else:
            rot, inertia = None, None
        bodies.append((mass, r, rot, inertia))
    if data.get("links"):
        bodies += _tree_bodies(data["links"], coords, parse)
    extra_v = sp.lambdify(q, parse(data.get("potential", 0)), "numpy")
    diss = sp.lambdify(q + qd, parse(data.get("dissipation", 0)), "numpy")
    eps = 1e-30

    def K(qv: np.ndarray, qdv: np.ndarray) -> float:
        z = np.asarray(qv, dtype=complex) + 1j * eps * np.asarray(qdv, dtype=float)
        total = 0.0
        for mass, r, rot, inertia in bodies:
            v = np.imag(np.asarray(r(*z), dtype=complex).reshape(3)) / eps
            total += 0.5 * mass * float(v @ v)
            if rot is not None:
                Rz = np.asarray(rot(*z), dtype=complex).reshape(3, 3)
                Rdot = np.imag(Rz) / eps
                S = np.real(Rz).T @ Rdot  # S(ω_b) = Rᵀ Ṙ
                w = np.array([S[2, 1], S[0, 2], S[1, 0]])
                total += 0.5 * float(w @ inertia @ w)
        return total

    def V(qv: np.ndarray) -> float:
        total = float(extra_v(*qv))
        for mass, r, _, _ in bodies:
            total -= mass * float(grav @ np.asarray(r(*qv), dtype=float).reshape(3))
        return total

    def D(qv: np.ndarray, qdv: np.ndarray) -> float:
        return float(diss(*qv, *qdv))

    return Energies(n, K, V, D, bool(data.get("forces") or data.get("torques") or data.get("constraints")))


def _rpy(r, p, y) -> np.ndarray:
    """R_z(y) R_y(p) R_x(r), URDF's fixed-axis roll, pitch, yaw."""
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _tree_bodies(links: list, coords: list[str], parse) -> list:
    """(mass, r(q), R(q), I) of every link with an inertial, from the tree's links in numpy
    (complex q allowed, for the complex step): parents first, ⁰T_c = ⁰T_p T(xyz, rpy) T_joint."""
    def floats(values) -> np.ndarray:
        return np.array([float(parse(v)) for v in values])

    last: dict[str, Any] = {}

    def frames_at(*q):
        """:func:`frames` at ``q``, kept for the last ``q``: every link's r and R at one state
        (K and V ask for each link in turn) come from one pass down the tree."""
        if last.get("q") != q:
            last["q"], last["frames"] = q, frames(*q)
        return last["frames"]

    def frames(*q):
        out = {}
        for lk in links:
            if "parent" not in lk:
                kind = np.result_type(*q, float)  # complex along the complex step, else float
                out[lk["name"]] = (np.eye(3, dtype=kind), np.zeros(3, dtype=kind))
                continue
            Rp, pp = out[lk["parent"]]
            j = lk["joint"]
            origin = j.get("origin", {})
            R0 = Rp @ _rpy(*floats(origin.get("rpy", [0, 0, 0])))
            p = pp + Rp @ floats(origin.get("xyz", [0, 0, 0]))
            if j["type"] == "fixed":
                out[lk["name"]] = (R0, p)
                continue
            a = floats(j.get("axis", [1, 0, 0]))
            a = a / np.linalg.norm(a)
            x = q[coords.index(j["coordinate"])]
            if j["type"] == "revolute":
                K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
                out[lk["name"]] = (R0 @ (np.eye(3) + np.sin(x) * K + (1 - np.cos(x)) * K @ K), p)
            else:
                out[lk["name"]] = (R0, p + R0 @ a * x)
        return out

    bodies = []
    for lk in links:
        ine = lk.get("inertial")
        if not ine:
            continue
        origin = ine.get("origin", {})
        c, Rc = floats(origin.get("xyz", [0, 0, 0])), _rpy(*floats(origin.get("rpy", [0, 0, 0])))
        inertia = np.array([[float(parse(e)) for e in row] for row in ine.get("inertia", [[0] * 3] * 3)])
        name = lk["name"]
        bodies.append((float(parse(ine["mass"])),
                       lambda *q, name=name, c=c: (lambda R, p: p + R @ c)(*frames_at(*q)[name]),
                       lambda *q, name=name, Rc=Rc: frames_at(*q)[name][0] @ Rc,
                       inertia))
    return bodies


def _states(n: int, which: range = range(STATES)):
    """The states ``which`` of the seeded sequence of (q, q̇, q̈) for ``n`` coordinates."""
    rng = np.random.default_rng(RNG_SEED + n)
    for k in range(max(which) + 1):
        state = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
        if k in which:
            yield state


def _grad(f: Callable[[np.ndarray], float], x: np.ndarray, h: float) -> np.ndarray:
    out = np.zeros(len(x))
    for k in range(len(x)):
        e = np.zeros(len(x))
        e[k] = h
        out[k] = (f(x + e) - f(x - e)) / (2 * h)
    return out


def _momenta(E: Energies, qv: np.ndarray, qdv: np.ndarray) -> np.ndarray:
    """∂K/∂q̇: K is quadratic in q̇, so a central difference with a unit step is exact."""
    return _grad(lambda v: E.K(qv, v), qdv, 1.0)


def _hessian_qdot(E: Energies, qv: np.ndarray, qdv: np.ndarray) -> np.ndarray:
    n, h = E.n, 0.5
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            ei, ej = np.eye(n)[i] * h, np.eye(n)[j] * h
            out[i, j] = (
                E.K(qv, qdv + ei + ej) - E.K(qv, qdv + ei - ej) - E.K(qv, qdv - ei + ej) + E.K(qv, qdv - ei - ej)
            ) / (4 * h * h)
    return out


def _euler_lagrange(E: Energies, qv, qdv, qddv, h: float = 1e-5) -> np.ndarray:
    """d/dt ∂K/∂q̇ − ∂K/∂q + ∂V/∂q + ∂D/∂q̇ along q(t) with the given q̇, q̈."""
    along_q = (_momenta(E, qv + h * qdv, qdv) - _momenta(E, qv - h * qdv, qdv)) / (2 * h)
    along_qd = (_momenta(E, qv, qdv + qddv) - _momenta(E, qv, qdv - qddv)) / 2.0  # linear in q̇
    dKdq = _grad(lambda x: E.K(x, qdv), qv, h)
    dVdq = _grad(E.V, qv, h)
    dDdqd = _grad(lambda v: E.D(qv, v), qdv, 1.0)  # D quadratic in the rates
    return along_q + along_qd - dKdq + dVdq + dDdqd


def _close(a, b, what: str, rel: float = 1e-6) -> None:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = 1.0 + float(np.max(np.abs(b)))
    assert np.allclose(a, b, rtol=0, atol=rel * scale), f"{what}: engine {a.tolist()} vs finite differences {b.tolist()}"


@pytest.fixture(scope="module", params=MODELS)
def case(request, service: ModelService):
    """(model id, its energies here, the engine's numeric model, the states to check at)."""
    model_id, which = request.param
    return model_id, _energies(model_id), service.numeric(model_id), which


def test_kinetic_and_potential_energy(case) -> None:
    model_id, E, num, which = case
    for qv, qdv, _ in _states(E.n, which):
        _close(num.kinetic_energy(qv, qdv), E.K(qv, qdv), f"{model_id} K")
        # V is defined with no added constant, so it can be compared directly
        _close(num.potential_energy(qv), E.V(qv), f"{model_id} V")


def test_mass_matrix_is_hessian_of_kinetic_energy(case) -> None:
    model_id, E, num, which = case
    for qv, qdv, _ in _states(E.n, which):
        _close(num.mass_matrix(qv), _hessian_qdot(E, qv, qdv), f"{model_id} M at q={qv.tolist()}")


def test_gravity_is_gradient_of_potential(case) -> None:
    model_id, E, num, which = case
    for qv, _, _ in _states(E.n, which):
        _close(num.gravity(qv), _grad(E.V, qv, 1e-6), f"{model_id} g at q={qv.tolist()}")


def test_coriolis_plus_gravity_is_euler_lagrange_at_zero_acceleration(case) -> None:
    model_id, E, num, which = case
    for qv, qdv, _ in _states(E.n, which):
        zero = np.zeros(E.n)
        el = _euler_lagrange(E, qv, qdv, zero)
        el -= _grad(lambda v: E.D(qv, v), qdv, 1.0)  # noqa: B023 - called at once; C q̇ + g holds no damping
        engine = num.coriolis_matrix(qv, qdv) @ qdv + num.gravity(qv)
        _close(engine, el, f"{model_id} C q̇ + g at q={qv.tolist()}, q̇={qdv.tolist()}")


#: the built-ins without applied or constraint forces, whose equations are the Euler-Lagrange
#: expression alone (the others: the bias test above covers their energy part)
UNFORCED = _with_states(builtin_params(
    mid for mid in builtin_ids() if not any(builtin_data(mid).get(key) for key in ("forces", "torques", "constraints"))))


def test_most_builtins_are_unforced() -> None:
    ids = {p.values[0][0] for p in UNFORCED}
    assert "two_link_arm" in ids and "elbow_arm" in ids, ids  # and so the list is not empty


@pytest.mark.parametrize("case", UNFORCED, indirect=True)
def test_equations_are_euler_lagrange(case) -> None:
    model_id, E, num, which = case
    d = num.derivation
    m = d.model
    args = list(m.q) + list(m.qd) + list(m.qdd)
    sub = {k: sp.Float(v) for k, v in m.parameters.items()}
    f = sp.lambdify(args, sp.Matrix(d.equations).xreplace(sub), "numpy")
    for qv, qdv, qddv in _states(E.n, which):
        engine = np.asarray(f(*qv, *qdv, *qddv), dtype=float).reshape(E.n)
        _close(engine, _euler_lagrange(E, qv, qdv, qddv), f"{model_id} τ at q={qv.tolist()}")
        # the API's inverse dynamics gives the same τ
        _close(num.inverse(qv, qdv, qddv), engine, f"{model_id} inverse dynamics")


def test_finite_differences_catch_a_wrong_mass_matrix(service: ModelService) -> None:
    """A perturbed M (M22 of the two-link arm with cos²q2 in it) is caught by the same check."""
    E = _energies("two_link_arm")
    num = service.numeric("two_link_arm")
    qv, qdv = np.array([0.3, 1.1]), np.array([0.5, -0.7])
    wrong = num.mass_matrix(qv).copy()
    wrong[1, 1] *= np.cos(qv[1]) ** 2
    with pytest.raises(AssertionError):
        _close(wrong, _hessian_qdot(E, qv, qdv), "perturbed M")
