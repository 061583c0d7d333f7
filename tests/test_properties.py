"""Properties that hold for every built-in, every state and every positive parameter set.

Hypothesis draws the model, the state (q, q̇, q̈) and positive parameters; each property is
checked numerically:

* M(q) is symmetric positive definite (a Cholesky factorization exists);
* N = Ṁ − 2C is skew-symmetric and q̇ᵀ N q̇ = 0, with Ṁ = dM/dt by central differences along q̇;
* the regressor reproduces the equations, Y(q, q̇, q̈) Θ = τ;
* ``POST /api/evaluate`` returns the numbers the symbolic expressions give when sympy evaluates
  them (M, C, g, K, V and τ = M q̈ + C q̇ + g + ...).

Energy conservation of free motion belongs to the simulation tests.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
import sympy as sp
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data, builtin_ids
from shared import SLOW_BUILTINS, builtin_params, fast_builtin_ids, shared_service

#: hypothesis draws from the built-ins that derive in seconds; the slow ones (the 6-DOF arm,
#: shared.SLOW_BUILTINS) get the same checks at seeded random states in a test marked slow
MODELS = fast_builtin_ids()
SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)

angles = st.floats(-np.pi, np.pi, allow_nan=False)
rates = st.floats(-3.0, 3.0, allow_nan=False)
positive = st.floats(0.1, 3.0, allow_nan=False)


@cache
def compiled(model_id: str) -> dict:
    """Lambdified M, C, Y, Θ and the equations with the parameters as arguments."""
    d = shared_service().derive(model_id)
    m = d.model
    params = list(m.parameters)
    extra = sorted((set().union(*(e.free_symbols for e in d.equations)) - set(m.q) - set(m.qd) - set(m.qdd) - set(params)), key=str)
    state = list(m.q) + list(m.qd)
    full = state + list(m.qdd) + extra + params
    Y, theta = d.properties["regressor"]["Y"], d.properties["regressor"]["theta"]
    return {
        "d": d,
        "params": params,
        "extra": extra,
        "M": sp.lambdify(list(m.q) + params, d.mass_matrix, "numpy"),
        "C": sp.lambdify(state + params, d.coriolis_matrix, "numpy"),
        "Y": sp.lambdify(full, Y, "numpy"),
        "theta": sp.lambdify(params, theta, "numpy"),
        # The regressor covers the dynamics M q̈ + C q̇ + g + ∂D/∂q̇; with applied or constraint
        # forces those stay with τ on the right-hand side.
        "eq": sp.lambdify(
            full,
            sp.Matrix(d.equations) + d.external_forces + (d.constraint_matrix.T * sp.Matrix(d.multipliers) if d.multipliers else sp.zeros(m.n, 1))
            if (m.forces or m.torques or m.constraints)
            else sp.Matrix(d.equations),
            "numpy",
        ),
    }


@st.composite
def cases(draw, models=tuple(MODELS)):
    model_id = draw(st.sampled_from(models))
    c = compiled(model_id)
    n = c["d"].model.n
    q = np.array(draw(st.lists(angles, min_size=n, max_size=n)))
    qd = np.array(draw(st.lists(rates, min_size=n, max_size=n)))
    qdd = np.array(draw(st.lists(rates, min_size=n, max_size=n)))
    extra = np.array(draw(st.lists(rates, min_size=len(c["extra"]), max_size=len(c["extra"]))))
    p = np.array(draw(st.lists(positive, min_size=len(c["params"]), max_size=len(c["params"]))))
    return model_id, q, qd, qdd, extra, p


def _mat(value, n: int) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(n, n)


@SETTINGS
@given(cases())
def test_mass_matrix_symmetric_positive_definite(case) -> None:
    _check_mass_matrix(case)


@SETTINGS
@given(cases())
def test_mdot_minus_2c_is_skew_symmetric(case) -> None:
    _check_skew_symmetry(case)


@SETTINGS
@given(cases())
def test_regressor_reproduces_equations(case) -> None:
    _check_regressor(case)


@pytest.mark.slow
@pytest.mark.reference
@pytest.mark.parametrize("model_id", sorted(SLOW_BUILTINS))
def test_properties_of_the_slow_builtins(model_id: str) -> None:
    """The three properties above for the built-ins hypothesis leaves out, at seeded states."""
    c = compiled(model_id)
    n, rng = c["d"].model.n, np.random.default_rng(3)
    for _ in range(10):
        case = (model_id, rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n), rng.uniform(-3, 3, n),
                rng.uniform(-3, 3, len(c["extra"])), rng.uniform(0.1, 3.0, len(c["params"])))
        _check_mass_matrix(case)
        _check_skew_symmetry(case)
        _check_regressor(case)


def _check_mass_matrix(case) -> None:
    model_id, q, _, _, _, p = case
    c = compiled(model_id)
    n = len(q)
    M = _mat(c["M"](*q, *p), n)
    assert np.allclose(M, M.T, atol=1e-12), f"{model_id}: M not symmetric at q={q}"
    np.linalg.cholesky(M)  # raises LinAlgError unless positive definite


def _check_skew_symmetry(case) -> None:
    model_id, q, qd, _, _, p = case
    c = compiled(model_id)
    n, h = len(q), 1e-6
    Mdot = (_mat(c["M"](*(q + h * qd), *p), n) - _mat(c["M"](*(q - h * qd), *p), n)) / (2 * h)
    N = Mdot - 2 * _mat(c["C"](*q, *qd, *p), n)
    scale = 1.0 + np.abs(Mdot).max()
    assert np.allclose(N + N.T, 0, atol=1e-6 * scale), f"{model_id}: N + Nᵀ = {(N + N.T).tolist()}"
    assert abs(qd @ N @ qd) < 1e-6 * scale * (1 + qd @ qd)


def _check_regressor(case) -> None:
    model_id, q, qd, qdd, extra, p = case
    c = compiled(model_id)
    n = len(q)
    args = (*q, *qd, *qdd, *extra, *p)
    theta = np.asarray(c["theta"](*p), dtype=float).reshape(-1)
    Y = np.asarray(c["Y"](*args), dtype=float).reshape(n, len(theta))
    tau = np.asarray(c["eq"](*args), dtype=float).reshape(n)
    assert np.allclose(Y @ theta, tau, atol=1e-9 * (1 + np.abs(tau).max())), f"{model_id}: YΘ {Y @ theta} vs τ {tau}"


@pytest.mark.parametrize("model_id", builtin_params())
def test_regressor_shape_of_the_contract(model_id: str, service: ModelService) -> None:
    """Θ holds products of parameters only; Y is free of the masses and inertias."""
    d = service.derive(model_id)
    Y, theta = d.properties["regressor"]["Y"], d.properties["regressor"]["theta"]
    assert theta.free_symbols <= set(d.model.parameters)
    assert not (Y.free_symbols & d.model.mass_symbols), f"{model_id}: Y holds {Y.free_symbols & d.model.mass_symbols}"
    assert Y.shape == (d.model.n, theta.shape[0])


def _evaluate_symbolically(d, values: dict) -> dict:
    def num(e) -> float:
        return float(sp.sympify(e).xreplace(values).evalf(20))

    n = d.model.n
    qdd = sp.Matrix(d.model.qdd)
    tau = d.mass_matrix * qdd + d.bias_vector
    return {
        "M": [[num(d.mass_matrix[i, j]) for j in range(n)] for i in range(n)],
        "C": [[num(d.coriolis_matrix[i, j]) for j in range(n)] for i in range(n)],
        "g": [num(e) for e in d.gravity_vector],
        "kinetic_energy": num(d.kinetic_energy),
        "potential_energy": num(d.potential_energy),
        "tau": [num(e) for e in tau],
    }


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture], derandomize=True)
@given(cases(models=tuple(mid for mid in MODELS if not builtin_data(mid).get("constraints"))))  # no multipliers
def test_evaluate_endpoint_agrees_with_sympy(client: TestClient, case) -> None:
    model_id, q, qd, qdd, _, p = case
    d = compiled(model_id)["d"]
    names = [str(s) for s in d.model.parameters]
    params = dict(zip(names, p.tolist()))
    body = {"model": model_id, "params": params, "q": q.tolist(), "qdot": qd.tolist(), "qddot": qdd.tolist()}
    r = client.post("/api/evaluate", json=body)
    assert r.status_code == 200, r.text
    got = r.json()
    values = {s: sp.Float(v, 20) for s, v in zip(d.model.parameters, p)}
    values |= {s: sp.Float(v, 20) for s, v in zip(d.model.q, q)}
    values |= {s: sp.Float(v, 20) for s, v in zip(d.model.qd, qd)}
    values |= {s: sp.Float(v, 20) for s, v in zip(d.model.qdd, qdd)}
    values |= {s: 0 for s in d.model.inputs}  # no inputs sent: u = 0
    want = _evaluate_symbolically(d, values)
    for key, value in want.items():
        assert np.allclose(got[key], value, rtol=1e-9, atol=1e-9), f"{model_id} {key}: API {got[key]} vs sympy {value}"


#: the built-ins whose inputs are the generalized forces themselves: no constraints, and no
#: ``forces``/``torques`` for the inputs to enter through (read from the model files)
INPUTS_DIRECT = builtin_params(mid for mid in builtin_ids()
                               if not any(builtin_data(mid).get(k) for k in ("constraints", "forces", "torques")))


def test_some_builtins_take_their_inputs_directly() -> None:
    assert "two_link_arm" in INPUTS_DIRECT and "double_pendulum" in INPUTS_DIRECT, INPUTS_DIRECT  # and so the list is not empty


@pytest.mark.parametrize("model_id", INPUTS_DIRECT)
def test_evaluate_forward_and_inverse_dynamics_round_trip(client: TestClient, model_id: str, service: ModelService) -> None:
    """With ``tau`` the API solves M q̈ = τ − h; sending that q̈ back gives τ again, and sympy agrees."""
    d = service.derive(model_id)
    assert d.inputs_direct, f"{model_id}: the inputs should act directly on the coordinates"
    n = d.model.n
    rng = np.random.default_rng(7)
    q, qd, tau = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
    common = {"model": model_id, "q": q.tolist(), "qdot": qd.tolist()}
    fwd = client.post("/api/evaluate", json=common | {"tau": tau.tolist()})
    assert fwd.status_code == 200, fwd.text
    qdd = np.array(fwd.json()["qddot"])
    inv = client.post("/api/evaluate", json=common | {"qddot": qdd.tolist()}).json()
    assert np.allclose(inv["tau"], tau, atol=1e-9)
    values = {s: sp.Float(v, 20) for s, v in d.model.parameters.items()}
    values |= dict(zip(d.model.q, q)) | dict(zip(d.model.qd, qd)) | dict(zip(d.model.qdd, qdd))
    values |= {s: sp.Float(v, 20) for s, v in zip(d.model.inputs, tau)}
    residual = [float(e.xreplace(values)) for e in d.equations]
    assert np.allclose(residual, tau, atol=1e-8), f"{model_id}: equations at the API's q̈ give {residual}, τ = {tau}"
