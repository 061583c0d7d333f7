"""Simulation with a controller: PD plus gravity compensation, computed torque, an expression
law and LQR, evaluated on a controller model that may differ from the plant (core and HTTP)."""

from __future__ import annotations

import numpy as np
import pytest

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.controller import plan_controller, simulate_controlled

SINE = {"q": ["0.8*sin(2*t)", "0.4 + 0.5*cos(3*t)"]}
ARM = {"model": "two_link_arm", "q0": [0.0, 0.9], "qdot0": [1.6, 0.0], "t_final": 3.0, "dt": 0.001, "samples": 31}


def _error(r, status: int = 422) -> dict:
    assert r.status_code == status, r.text
    detail = r.json()["detail"]
    assert detail["message"]
    return detail


@pytest.fixture(scope="module")
def arm(service):
    return service.numeric("two_link_arm")


@pytest.mark.parametrize("kp,kd", [(5.0, 3.0), (40.0, 10.0), ([150.0, 60.0], [25.0, 12.0])])
def test_pd_gravity_converges_from_random_starts(arm, kp, kd):
    """Ṁ − 2C skew makes V = ½ q̇ᵀMq̇ + ½ eᵀK_p e a Lyapunov function: every start settles at q_d."""
    rng = np.random.default_rng(7)
    q_d = [0.7, -0.4]
    q0, v0 = rng.uniform(-np.pi, np.pi, (4, 2)), rng.uniform(-2, 2, (4, 2))
    spec = {"kind": "pd_gravity", "kp": kp, "kd": kd, "reference": {"q": q_d}}
    r = simulate_controlled(arm, spec, q0.tolist(), v0.tolist(), t_final=40.0, dt=0.005, samples=9)
    assert r["error"].shape == (4, 9, 2)
    assert np.abs(r["error"][:, -1]).max() < 1e-3
    assert np.abs(r["qdot"][:, -1]).max() < 1e-3
    # at rest at q_d the torque is the gravity the controller's model predicts
    assert np.allclose(r["tau"][:, -1], arm.gravity(np.array(q_d)), atol=1e-2)


def _linear_rates(arm, kp, kd, q_d) -> tuple[float, float]:
    """The slowest decay rate and the largest |λ| of the closed loop linearised at q_d,
    ẍ = −M⁻¹(K_p e + K_d ė): they set how long a run must be and how small its step."""
    Mi = np.linalg.inv(arm.mass_matrix(np.asarray(q_d)))
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ np.diag(kp), -Mi @ np.diag(kd)]])
    lam = np.linalg.eigvals(A)
    return float(-lam.real.max()), float(np.abs(lam).max())


@pytest.mark.parametrize("seed", [31, 32, 33, 34])
def test_pd_gravity_converges_for_any_positive_gains(arm, seed):
    """Issue 21: for positive gains drawn over two decades (K_p in [1, 300], K_d in [1, 30], each joint
    its own) and random starts, V = ½ q̇ᵀMq̇ + ½ eᵀK_p e never grows and every start settles at q_d.
    The run lasts 14 time constants of the slowest linear mode, whatever the gains make it."""
    from lagrangelab.core.numeric.state_names import evaluate_quantities

    rng = np.random.default_rng(seed)
    kp, kd = np.exp(rng.uniform(0.0, np.log(300.0), 2)), np.exp(rng.uniform(0.0, np.log(30.0), 2))
    q_d = rng.uniform(-1.5, 1.5, 2)
    slow, fast = _linear_rates(arm, kp, kd, q_d)
    assert slow > 0  # M > 0, K_p > 0, K_d > 0: the linearisation is stable for every draw
    q0, v0 = rng.uniform(-np.pi, np.pi, (3, 2)), rng.uniform(-2, 2, (3, 2))
    spec = {"kind": "pd_gravity", "kp": kp.tolist(), "kd": kd.tolist(), "reference": {"q": q_d.tolist()}}
    r = simulate_controlled(arm, spec, q0.tolist(), v0.tolist(), t_final=float(np.ceil(14 / slow)),
                            dt=min(0.005, 1.5 / fast), samples=201)
    assert np.abs(r["error"][:, -1]).max() < 1e-3 and np.abs(r["qdot"][:, -1]).max() < 1e-3
    for k in range(3):
        run = {name: r[name][k] for name in ("t", "q", "qdot")}
        V = evaluate_quantities(arm, {"K": "kinetic_energy"}, run)["K"] + 0.5 * (kp * r["error"][k] ** 2).sum(axis=1)
        assert np.diff(V).max() < 1e-6 * V[0]


def test_pd_without_gravity_compensation_misses(arm):
    """The same PD gains with the wrong gravity model (g = 0 in the controller) settle off target."""
    spec = {"kind": "pd_gravity", "kp": 40.0, "kd": 10.0, "reference": {"q": [0.7, -0.4]}}
    zero_g = tuple(0.0 if str(p) == "g" else v for p, v in zip(arm.core.params, arm.pvals))
    r = simulate_controlled(arm, spec, [0.0, 0.0], [0.0, 0.0], controller_pvals=zero_g, t_final=40.0, dt=0.005, samples=5)
    assert np.abs(r["error"][-1]).max() > 0.05


@pytest.mark.parametrize("integrator", ["rk4", "dop853"])
def test_computed_torque_tracks_with_the_exact_model(arm, integrator):
    spec = {"kind": "computed_torque", "kp": 100.0, "kd": 20.0, "reference": SINE}
    q0, v0 = [0.0, 0.9], [1.6, 0.0]  # on the reference: q_d(0), q̇_d(0)
    r = simulate_controlled(arm, spec, q0, v0, t_final=5.0, dt=0.001, integrator=integrator, samples=51)
    assert np.abs(r["error"]).max() < 1e-6
    t = r["t"]
    assert np.allclose(r["reference"][:, 0], 0.8 * np.sin(2 * t))
    # τ is the inverse dynamics of the reference
    k = 20
    qdd = np.array([-3.2 * np.sin(2 * t[k]), -4.5 * np.cos(3 * t[k])])
    assert np.allclose(r["tau"][k], arm.inverse(r["reference"][k], r["qdot"][k], qdd), atol=1e-4)


def test_computed_torque_with_a_mass_error_tracks_worse(service, arm):
    """The controller believes m2 = 1.2 while the plant has 1.0: the error no longer vanishes."""
    spec = {"kind": "computed_torque", "kp": 100.0, "kd": 20.0, "reference": SINE}
    wrong = service.numeric("two_link_arm", {"m2": 1.2, "I2": 0.083 * 1.2}).pvals
    exact = simulate_controlled(arm, spec, [0.0, 0.9], [1.6, 0.0], t_final=5.0, dt=0.001, samples=51)
    off = simulate_controlled(arm, spec, [0.0, 0.9], [1.6, 0.0], controller_pvals=wrong, t_final=5.0, dt=0.001, samples=51)
    e_exact, e_off = np.abs(exact["error"]).max(), np.abs(off["error"]).max()
    assert e_off > 1e-3 > 1e3 * e_exact
    assert np.abs(off["error"][:10]).max() < np.abs(off["error"]).max()  # it grows from zero


def test_expression_controller_and_reference_symbols(arm):
    spec = {"kind": "expression", "tau": ["30*(q1_ref - q1) - 8*q1_dot + g*(m1*lc1 + m2*l1)*cos(q1)", "-5*q2 - q2_dot"],
            "reference": {"q": ["0.5"]*2}}
    r = simulate_controlled(arm, spec, [0.0, 0.0], [0.0, 0.0], t_final=0.5, dt=0.01, samples=3)
    q, v = r["q"][-1], r["qdot"][-1]
    g = 9.81 * (1.0 * 0.5 + 1.0 * 1.0) * np.cos(q[0])
    assert r["tau"][-1] == pytest.approx([30 * (0.5 - q[0]) - 8 * v[0] + g, -5 * q[1] - v[1]])
    assert r["error"][-1] == pytest.approx(0.5 - q)


def test_new_gains_recompile_nothing(arm):
    spec = {"kind": "computed_torque", "kp": 10.0, "kd": 5.0, "reference": SINE}
    a, b = plan_controller(arm, spec), plan_controller(arm, spec | {"kp": 99.0})
    assert a.force.cache_key() == b.force.cache_key() and a.force.values != b.force.values


@pytest.mark.parametrize("spec,where,code", [
    ({"kind": "pid"}, "controller.kind", "bad_shape"),
    ({"kind": "pd_gravity", "kp": -1, "kd": 1, "reference": {"q": [0, 0]}}, "controller.kp", "bad_shape"),
    ({"kind": "pd_gravity", "kp": [1, 2, 3], "kd": 1, "reference": {"q": [0, 0]}}, "controller.kp", "bad_shape"),
    ({"kind": "pd_gravity", "kp": 1, "kd": [1, "x"], "reference": {"q": [0, 0]}}, "controller.kd[1]", "bad_shape"),
    ({"kind": "pd_gravity", "kp": 1, "kd": 1}, "controller.reference", "bad_shape"),
    ({"kind": "computed_torque", "kp": 1, "kd": 1, "reference": {"q": ["sin(w*t)", "0"]}}, "controller.reference.q[0]", "unknown_symbol"),
    ({"kind": "expression", "tau": ["q1"]}, "controller.tau", "bad_shape"),
    ({"kind": "expression", "tau": ["q3", "0"]}, "controller.tau[0]", "unknown_symbol"),
    ({"kind": "expression", "tau": ["0", "0"], "kp": 3}, "controller.kp", "bad_shape"),
    ({"kind": "lqr", "K": [[1, 2, 3]], "x_eq": [0, 0, 0, 0]}, "controller.K", "bad_shape"),
    ({"kind": "lqr", "K": [[1, 2, 3, 4]], "x_eq": [0, 0, 0, 0], "actuated": ["tau9"]}, "controller.actuated[0]", "unknown_symbol"),
])
def test_bad_controllers_name_the_field(arm, spec, where, code):
    with pytest.raises(ModelError) as exc:
        plan_controller(arm, spec)
    assert (exc.value.code, exc.value.where) == (code, where)


# ---- over HTTP --------------------------------------------------------------------------------

def test_http_computed_torque_with_controller_params(client):
    body = ARM | {"controller": {"kind": "computed_torque", "kp": 100, "kd": 20, "reference": SINE}}
    r = client.post("/api/simulate", json=body)
    assert r.status_code == 200, r.text
    exact = r.json()
    assert {"tau", "reference", "error"} <= set(exact)
    assert np.array(exact["tau"]).shape == (31, 2)
    assert np.abs(exact["error"]).max() < 1e-6
    off = client.post("/api/simulate", json=body | {"controller_params": {"m2": 1.2}}).json()
    assert np.abs(off["error"]).max() > 1e-3


def test_http_bad_controller_inputs(client):
    pd = {"kind": "pd_gravity", "kp": 1, "kd": 1, "reference": {"q": [0, 0]}}
    d = _error(client.post("/api/simulate", json=ARM | {"controller": pd | {"kp": [1]}}))
    assert d["where"] == "controller.kp"
    d = _error(client.post("/api/simulate", json=ARM | {"controller": pd, "controller_params": {"mass": 2}}))
    assert (d["error"], d["where"]) == ("unknown_symbol", "controller_params.mass")
    d = _error(client.post("/api/simulate", json=ARM | {"controller_params": {"m2": 2}}))
    assert d["where"] == "controller_params"
    lqr = {"kind": "lqr", "K": [[0, 0, 0, 0]] * 2, "x_eq": [0, 0, 0, 0]}
    d = _error(client.post("/api/simulate", json=ARM | {"controller": lqr, "inputs": ["0", "0"]}))
    assert d["where"] == "inputs"
    d = _error(client.post("/api/simulate", json=ARM | {"controller": lqr, "controller_params": {"m2": 2}}))
    assert d["where"] == "controller_params"
    d = _error(client.post("/api/simulate", json={"model": "mobile_robot", "t_final": 1, "dt": 0.1, "controller": pd}))
    assert d["where"] == "controller"


def test_http_csv_has_the_controller_columns(client):
    body = ARM | {"samples": 3, "format": "csv",
                  "controller": {"kind": "pd_gravity", "kp": 10, "kd": 5, "reference": {"q": [0.5, 0]}}}
    r = client.post("/api/simulate", json=body)
    assert r.status_code == 200, r.text
    lines = r.text.strip().splitlines()
    header = lines[0].split(",")
    assert header[-6:] == ["tau_q1", "tau_q2", "q1_ref", "q2_ref", "q1_error", "q2_error"]
    first = dict(zip(header, map(float, lines[1].split(","))))
    assert first["q1_error"] == pytest.approx(0.5 - first["q1"]) and first["q1_ref"] == 0.5
