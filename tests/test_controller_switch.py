"""The switch controller (first, then, when), the dynamics' names of a state expression
(M_ij, h_i, g_i, energy, ...) and a simulation's ``quantities`` (core and HTTP)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.controller import simulate_controlled
from lagrangelab.core.numeric.lqr import lqr
from lagrangelab.core.numeric.state_names import dynamics_names, evaluate_quantities
from lagrangelab.core.numeric.switch import plan_switch, simulate_switched

UPRIGHT = [np.pi / 2, 0.0]
ARM = {"model": "two_link_arm", "q0": [0.3, 0.2], "qdot0": [0.0, 0.0], "t_final": 2.0, "dt": 0.01, "samples": 21}
PD = {"kind": "pd_gravity", "kp": 30, "kd": 8, "reference": {"q": ["0.5", "0"]}}
HOLD = {"kind": "pd_gravity", "kp": 30, "kd": 8, "reference": {"q": ["-0.5", "0"]}}


@pytest.fixture(scope="module")
def arm(service):
    return service.numeric("two_link_arm")


def _wrapped(e: float) -> float:
    return float(np.angle(np.exp(1j * e)))


def test_dynamics_names_are_the_models_terms(arm):
    """M_ij, h_i, g_i, C_ij, Mdot_ij and energy are the derivation's own expressions."""
    names, d = dynamics_names(arm), arm.derivation
    assert sp.simplify(names["M_12"] - d.mass_matrix[0, 1]) == 0
    assert sp.simplify(names["g_1"] - d.gravity_vector[0]) == 0
    q, v = arm.form.q, arm.form.v
    assert sp.simplify(names["h_1"] - (d.coriolis_matrix[0, :] * sp.Matrix(v))[0] - d.gravity_vector[0]) == 0
    mdot = sum(sp.diff(d.mass_matrix[1, 1], qk) * vk for qk, vk in zip(q, v))
    assert sp.simplify(names["Mdot_22"] - mdot) == 0
    assert sp.simplify(names["energy"] - d.kinetic_energy - d.potential_energy) == 0


def test_expression_with_the_dynamics_names_is_computed_torque(arm):
    """τ = M (K_p e − K_d q̇) + h written with the names is the engine's computed torque."""
    law = ["M_11*(40*(0.5 - q1) - 12*q1_dot) + M_12*(40*(0.2 - q2) - 12*q2_dot) + h_1",
           "M_21*(40*(0.5 - q1) - 12*q1_dot) + M_22*(40*(0.2 - q2) - 12*q2_dot) + h_2"]
    a = simulate_controlled(arm, {"kind": "expression", "tau": law}, [0.0, 0.0], [0.0, 0.0], t_final=1.0, dt=0.005, samples=11)
    ct = {"kind": "computed_torque", "kp": 40, "kd": 12, "reference": {"q": ["0.5", "0.2"]}}
    b = simulate_controlled(arm, ct, [0.0, 0.0], [0.0, 0.0], t_final=1.0, dt=0.005, samples=11)
    assert np.allclose(a["q"], b["q"], atol=1e-10) and np.allclose(a["tau"], b["tau"], atol=1e-8)


def test_the_names_are_the_controllers_model(service, arm):
    """With controller_params the names evaluate the model the controller believes: g_1 of a
    controller that thinks g = 0 is zero, so 'g_1' as the law gives no torque at all."""
    zero_g = tuple(0.0 if str(p) == "g" else v for p, v in zip(arm.core.params, arm.pvals))
    spec = {"kind": "expression", "tau": ["g_1", "g_2"]}
    r = simulate_controlled(arm, spec, [0.3, 0.2], [0.0, 0.0], controller_pvals=zero_g, t_final=0.1, dt=0.01, samples=2)
    assert np.allclose(r["tau"], 0)
    r = simulate_controlled(arm, spec, [0.3, 0.2], [0.0, 0.0], t_final=0.1, dt=0.01, samples=2)
    assert np.allclose(r["tau"][0], arm.gravity(np.array([0.3, 0.2])))
    assert np.allclose(r["q"][-1], [0.3, 0.2], atol=1e-9)  # gravity compensated exactly: it stays


def test_switch_latches_at_the_first_step_where_when_is_positive(arm):
    """PD to q1 = 0.5, switching to a PD that holds q1 = −0.5 once q1 > 0.4: it never switches
    back although q1 falls below 0.4 again."""
    spec = {"kind": "switch", "first": PD, "then": HOLD, "when": "q1 - 0.4"}
    r = simulate_switched(arm, spec, [0.0, 0.0], [0.0, 0.0], t_final=6.0, dt=0.001)
    ts = r["switch_time"]
    assert ts is not None and 0 < ts < 6
    k = round(ts / 0.001)
    assert r["q"][k, 0] > 0.4 >= r["q"][k - 1, 0]  # the first step past the threshold
    assert np.allclose(r["q"][-1], [-0.5, 0.0], atol=1e-3)  # 'then' for good
    alone = simulate_controlled(arm, PD, [0.0, 0.0], [0.0, 0.0], t_final=6.0, dt=0.001)
    assert np.allclose(r["q"][:k + 1], alone["q"][:k + 1], atol=1e-12)  # 'first' up to the switch


def test_then_keeps_the_clock(arm):
    """A 'then' with a reference in t sees the run's t, not the time since the switch."""
    moving = {"kind": "computed_torque", "kp": 100, "kd": 20, "reference": {"q": ["0.3*sin(t)", "0"]}}
    spec = {"kind": "switch", "first": {"kind": "computed_torque", "kp": 100, "kd": 20, "reference": {"q": ["0.3*sin(t)", "0"]}},
            "then": moving, "when": "t - 1.0055"}
    r = simulate_switched(arm, spec, [0.0, 0.0], [0.3, 0.0], t_final=3.0, dt=0.001, samples=31)
    assert r["switch_time"] == pytest.approx(1.006)
    assert np.abs(r["error"]).max() < 1e-6
    assert np.allclose(r["reference"][:, 0], 0.3 * np.sin(r["t"]))


def test_never_switching_is_the_first_controller(arm):
    spec = {"kind": "switch", "first": PD, "then": HOLD, "when": "q1 - 5"}
    r = simulate_switched(arm, spec, [0.0, 0.0], [0.0, 0.0], t_final=2.0, dt=0.01, samples=5)
    alone = simulate_controlled(arm, PD, [0.0, 0.0], [0.0, 0.0], t_final=2.0, dt=0.01, samples=5)
    assert r["switch_time"] is None
    for key in ("t", "q", "qdot", "tau", "error", "energy"):
        assert np.allclose(r[key], alone[key], atol=1e-12)


def test_a_batch_switches_each_start_on_its_own(arm):
    spec = {"kind": "switch", "first": PD, "then": HOLD, "when": "q1 - 0.4"}
    r = simulate_switched(arm, spec, [[0.0, 0.0], [0.45, 0.0]], [0.0, 0.0], t_final=2.0, dt=0.01, samples=5)
    assert r["q"].shape == (2, 5, 2)
    assert r["switch_time"][1] == 0.0 and r["switch_time"][0] > 0


WRAP = ["atan2(-cos(q1), sin(q1))", "atan2(sin(q2), cos(q2))", "q1_dot", "q2_dot"]  # x̃, angles wrapped


def acrobot_swing_up(K: np.ndarray, S: np.ndarray, kp: float = 20, kd: float = 10, ke: float = 5,
                     tau_max: float = 10, rho: float = 5) -> dict:
    """Energy pumping with collocated partial feedback linearisation, caught by LQR.

    With the shoulder free, M_11 q̈1 + M_12 q̈2 + h_1 = 0 fixes q̈1, and
    τ2 = (M_22 − M_21 M_12/M_11) v + h_2 − M_21 h_1/M_11 makes q̈2 = v exactly. The wanted
    v = −k_p q2 − k_d q̇2 + k_e (E − E_top) q̇1 keeps the arm straight and pumps its energy towards
    the upright value E_top (τ2 saturated smoothly at τ_max). Once the LQR cost-to-go x̃ᵀSx̃ is
    below ρ the switch hands over to u = −K x̃ for good."""
    e_top = 9.81 * (1.0 * 0.5 + 1.0 * (1.0 + 0.5))  # g (m1 lc1 + m2 (l1 + lc2)) at the defaults
    v = f"-{kp}*q2 - {kd}*q2_dot + {ke}*(energy - {e_top})*q1_dot"
    pfl = f"(M_22 - M_21*M_12/M_11)*({v}) + h_2 - M_21*h_1/M_11"
    cost = " + ".join(f"{S[i, j]:.6g}*{WRAP[i]}*{WRAP[j]}" for i in range(4) for j in range(4))
    lqr_law = " + ".join(f"({-K[i]:.6g})*{WRAP[i]}" for i in range(4))
    return {"kind": "switch", "first": {"kind": "expression", "tau": ["0", f"{tau_max}*tanh(({pfl})/{tau_max})"]},
            "then": {"kind": "expression", "tau": ["0", lqr_law]}, "when": f"{rho} - ({cost})"}


def test_acrobot_swung_up_and_caught(arm):
    """The two-link arm with the shoulder unactuated (τ1 = 0: the Acrobot), hanging at rest with
    a small push, reaches the upright basin by energy pumping + PFL and LQR holds it there."""
    out = lqr(arm, UPRIGHT, [10, 10, 1, 1], 1, actuated=["tau2"])
    spec = acrobot_swing_up(out["K"][0], out["S"])
    r = simulate_switched(arm, spec, [-np.pi / 2, 0.0], [0.5, 0.0], t_final=20.0, dt=0.005, samples=401)
    ts = r["switch_time"]
    assert ts is not None and ts < 15
    assert np.allclose(r["tau"][:, 0], 0)  # the shoulder is never driven
    q, v = r["q"][-1], r["qdot"][-1]
    assert abs(_wrapped(q[0] - np.pi / 2)) < 1e-3 and abs(_wrapped(q[1])) < 1e-3 and np.abs(v).max() < 1e-3
    before = r["energy"][r["t"] < ts]
    assert before[0] < -19 and before.max() > 0.9 * 19.62  # pumped from hanging up to the upright energy
    pumped_only = simulate_controlled(arm, spec["first"], [-np.pi / 2, 0.0], [0.5, 0.0], t_final=20.0, dt=0.005, samples=401)
    qe = pumped_only["q"][-1]
    assert max(abs(_wrapped(qe[0] - np.pi / 2)), abs(_wrapped(qe[1]))) > 0.1  # without the catch it is not held


@pytest.mark.parametrize("spec,where", [
    ({"first": PD, "then": HOLD}, "controller.when"),
    ({"then": HOLD, "when": "q1"}, "controller.first"),
    ({"first": PD | {"kp": -1}, "then": HOLD, "when": "q1"}, "controller.first.kp"),
    ({"first": PD, "then": {"kind": "switch"}, "when": "q1"}, "controller.then.kind"),
    ({"first": PD, "then": HOLD, "when": "q1 + M_33"}, "controller.when"),
    ({"first": PD, "then": HOLD, "when": "q1", "after": 3}, "controller.after"),
    ({"first": PD, "then": {"kind": "expression", "tau": ["M_12 + bogus", "0"]}, "when": "q1"}, "controller.then.tau[0]"),
])
def test_bad_switches_name_the_field(arm, spec, where):
    with pytest.raises(ModelError) as exc:
        plan_switch(arm, {"kind": "switch"} | spec)
    assert exc.value.where == where and exc.value.message


# ---- over HTTP --------------------------------------------------------------------------------

def test_http_switch_and_quantities(client):
    body = ARM | {"controller": {"kind": "switch", "first": PD, "then": HOLD, "when": "q1 - 0.4"},
                  "quantities": {"power": "q1_dot*(C_11*q1_dot + C_12*q2_dot) + q2_dot*(C_21*q1_dot + C_22*q2_dot)",
                                 "half_mdot": "(q1_dot*(Mdot_11*q1_dot + Mdot_12*q2_dot) + q2_dot*(Mdot_21*q1_dot + Mdot_22*q2_dot))/2"}}
    r = client.post("/api/simulate", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["switch_time"] is not None and {"tau", "error"} <= set(out)
    a, b = np.array(out["quantities"]["power"]), np.array(out["quantities"]["half_mdot"])
    assert a.shape == (21,) and np.abs(a).max() > 1e-3 and np.allclose(a, b, atol=1e-9)


@pytest.mark.parametrize("extra,where", [
    ({"quantities": {"x": "q9"}}, "quantities.x"),
    ({"quantities": {}}, "quantities"),
    ({"quantities": {"not a name": "q1"}}, "quantities"),
    ({"controller": {"kind": "switch", "first": PD, "then": HOLD, "when": "q1"}, "controller_params": {"m9": 1}}, "controller_params.m9"),
])
def test_http_bad_quantities_and_switches(client, extra, where):
    r = client.post("/api/simulate", json=ARM | extra)
    assert r.status_code == 422, r.text
    assert r.json()["detail"]["where"] == where


# ---- the payoffs the lesson claims, for random gains --------------------------------------------

@pytest.mark.parametrize("seed", [1, 2, 3])
def test_pd_gravity_lyapunov_function_never_grows(arm, seed):
    """For random positive gains and random starts, V = ½ q̇ᵀMq̇ + ½ eᵀK_p e never increases along
    the motion (V̇ = −q̇ᵀK_d q̇ ≤ 0, by Ṁ − 2C skew) and the arm settles at q_d."""
    rng = np.random.default_rng(seed)
    kp, kd = rng.uniform(20, 150, 2), rng.uniform(4, 20, 2)
    q_d = rng.uniform(-1.5, 1.5, 2)
    q0, v0 = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-2, 2, 2)
    spec = {"kind": "pd_gravity", "kp": kp.tolist(), "kd": kd.tolist(), "reference": {"q": q_d.tolist()}}
    r = simulate_controlled(arm, spec, q0.tolist(), v0.tolist(), t_final=40.0, dt=0.002, samples=2001)
    K = evaluate_quantities(arm, {"K": "kinetic_energy"}, r)["K"]
    V = K + 0.5 * (kp * r["error"] ** 2).sum(axis=1)
    assert np.diff(V).max() < 1e-6 * V[0]
    assert V[-1] < 1e-6 * V[0] and np.abs(r["error"][-1]).max() < 1e-3


@pytest.mark.parametrize("seed", [4, 5])
def test_computed_torque_tracks_for_random_gains(arm, seed):
    rng = np.random.default_rng(seed)
    kp, kd = float(rng.uniform(10, 200)), float(rng.uniform(5, 30))
    spec = {"kind": "computed_torque", "kp": kp, "kd": kd, "reference": {"q": ["0.8*sin(2*t)", "0.4 + 0.5*cos(3*t)"]}}
    r = simulate_controlled(arm, spec, [0.0, 0.9], [1.6, 0.0], t_final=5.0, dt=0.001, samples=51)
    assert np.abs(r["error"]).max() < 1e-6


def test_http_unknown_kind_lists_every_kind(client):
    """The refusal of an unknown kind names all five kinds a request may use, switch included."""
    r = client.post("/api/simulate", json=ARM | {"controller": {"kind": "pid"}})
    assert r.status_code == 422 and r.json()["detail"]["where"] == "controller.kind"
    message = r.json()["detail"]["message"]
    assert all(k in message for k in ("pd_gravity", "computed_torque", "expression", "lqr", "switch")), message
