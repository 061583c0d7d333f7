"""The recursive Newton-Euler route (core/symbolic/newton_euler*.py, POST /api/derive/newton-euler)."""

from __future__ import annotations

import copy
import itertools

import pytest
import sympy as sp

from lagrangelab.app.service import ModelService
from lagrangelab.app.workers import WorkerPool
from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data, load_builtin
from lagrangelab.core.model.model import load_model
from lagrangelab.core.symbolic.newton_euler import (
    agreement,
    euler_lagrange_tau,
    newton_euler,
    refusal,
)
from lagrangelab.core.symbolic.newton_euler_cost import lagrange_ops, planar_chain, recursion_ops


def rp_arm() -> dict:
    """A revolute-prismatic arm in the plane as a tree: θ about z, then ρ sliding along the link."""
    return {
        "name": "rp_tree", "coordinates": ["theta", "rho"],
        "parameters": {"m1": 2.0, "I1": 0.1, "m2": 1.0, "I2": 0.05, "g": 9.81},
        "links": [
            {"name": "base"},
            {"name": "turn", "parent": "base",
             "joint": {"type": "revolute", "coordinate": "theta", "axis": ["0", "0", "1"]},
             "inertial": {"mass": "m1", "inertia": [["0", "0", "0"], ["0", "0", "0"], ["0", "0", "I1"]]}},
            {"name": "slide", "parent": "turn",
             "joint": {"type": "prismatic", "coordinate": "rho", "axis": ["1", "0", "0"]},
             "inertial": {"mass": "m2", "inertia": [["0", "0", "0"], ["0", "0", "0"], ["0", "0", "I2"]]}},
        ],
        "gravity": ["0", "-g", "0"],
    }


def test_elbow_arm_torques_equal_euler_lagrange(service: ModelService) -> None:
    d = service.derive("elbow_arm")
    ne = newton_euler(d.model)
    agrees, checked, worst = agreement(ne, d, d.model.parameters)
    assert agrees and checked == "symbolic" and worst < 1e-12
    ids = [s.id for s in ne.steps]
    assert ids[0] == "ne_base" and ids[-1] == "ne_torques"
    assert ids.index("ne_out_turret") < ids.index("ne_out_forearm") < ids.index("ne_in_forearm") < ids.index("ne_in_turret")


def test_prismatic_joint_carries_the_coriolis_term() -> None:
    from lagrangelab.core.symbolic.derivation import derive_equations

    model = load_model(rp_arm())
    ne = newton_euler(model)
    theta, rho = model.q
    thd, rhd = model.qd
    thdd, rhdd = model.qdd
    I1, m2, I2, g = (model.symbols[n] for n in ("I1", "m2", "I2", "g"))
    # by hand: τ_θ = (I1 + I2 + m2 ρ²) θ̈ + 2 m2 ρ ρ̇ θ̇ + m2 g ρ cos θ; f_ρ = m2 (ρ̈ − ρ θ̇²) + m2 g sin θ
    assert sp.expand(ne.tau[0] - ((I1 + I2 + m2 * rho**2) * thdd + 2 * m2 * rho * rhd * thd + m2 * g * rho * sp.cos(theta))) == 0
    assert sp.expand(ne.tau[1] - (m2 * (rhdd - rho * thd**2) + m2 * g * sp.sin(theta))) == 0
    assert agreement(ne, derive_equations(model), model.parameters)[:2] == (True, "symbolic")


def test_a_wrong_torque_is_caught(service: ModelService) -> None:
    d = service.derive("double_pendulum")
    ne = newton_euler(d.model)
    ne.tau[1] = ne.tau[1] + d.model.qd[0] ** 2 * 1e-3  # a small missing centripetal term
    agrees, checked, worst = agreement(ne, d, d.model.parameters)
    assert not agrees and checked.startswith("numeric at") and worst > 1e-6
    assert len(euler_lagrange_tau(d)) == 2


def test_models_that_are_not_trees_are_refused() -> None:
    err = refusal(load_builtin("two_link_arm"))
    assert err is not None and err.code == "bad_shape" and "kinematic tree" in err.message and err.where == "model.links"
    data = copy.deepcopy(builtin_data("double_pendulum"))
    data["dissipation"] = "b*(" + data["coordinates"][0] + "_dot)**2/2"
    data["parameters"]["b"] = 0.1
    err = refusal(load_model(data))
    assert err is not None and "dissipation" in err.message and err.where == "model.dissipation"
    with pytest.raises(ModelError):
        newton_euler(load_builtin("mobile_robot"))


def test_recursion_cost_grows_linearly_and_lagrange_faster() -> None:
    ops = [recursion_ops(load_model(planar_chain(n))) for n in range(2, 7)]
    steps = {b - a for a, b in itertools.pairwise(ops)}
    assert len(steps) == 1 and steps.pop() > 0  # the same work per link
    from lagrangelab.core.symbolic.derivation import derive_equations

    two, three = (lagrange_ops(derive_equations(load_model(planar_chain(n)))) for n in (2, 3))
    assert three / two > ops[1] / ops[0]


def test_endpoint_answers_the_contract_shape(client) -> None:
    r = client.post("/api/derive/newton-euler", json={"model": "double_pendulum"})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["model"] == "double_pendulum" and body["agrees"] is True and body["checked"] == "symbolic"
    assert [e["lhs"] for e in body["tau"]] == ["tau_q1", "tau_q2"]
    step = body["steps"][1]
    assert set(step) >= {"id", "title", "text", "equations"} and step["equations"][0]["latex"].startswith(r"\omega_{1}")
    assert body["cost"]["newton_euler_ops"] > 0 and body["cost"]["lagrange_ops"] > 0


def test_endpoint_refuses_with_a_reason(client) -> None:
    r = client.post("/api/derive/newton-euler", json={"model": "pendulum"})
    assert r.status_code == 422 and r.json()["detail"]["error"] == "bad_shape"
    assert "kinematic tree" in r.json()["detail"]["message"]
    r = client.post("/api/derive/newton-euler", json={"model": "double_pendulum", "params": {"nope": 1.0}})
    assert r.status_code == 422 and r.json()["detail"]["where"] == "params.nope"


def test_endpoint_work_runs_in_the_worker_pool() -> None:
    pool = WorkerPool(size=1, timeout_s=300.0, memory_mb=2048)
    svc = ModelService()
    svc.use_pool(pool)
    try:
        out = svc.newton_euler.answer("pan_tilt", {})
        assert pool.stats["jobs"] == 2  # the derivation, then the recursion
        assert out["agrees"] is True and len(out["tau"]) == 2
        assert svc.newton_euler.answer("pan_tilt", {}) is out and pool.stats["jobs"] == 2  # cached
    finally:
        pool.close()
