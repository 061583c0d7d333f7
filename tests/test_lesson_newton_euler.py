"""Lesson 17 (newton-euler): every number, sign and zero its prose and concept checks state,
computed by the engine; its exercise answers checked against both routes."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import pytest
import sympy as sp

from lagrangelab.app.service import ModelService
from lagrangelab.core.model.model import load_model
from lagrangelab.core.symbolic.check import check_answer
from lagrangelab.core.symbolic.derivation import basis_of, derive_equations
from lagrangelab.core.symbolic.newton_euler import agreement, newton_euler
from lagrangelab.core.symbolic.newton_euler_cost import lagrange_ops, planar_chain, recursion_ops

LESSONS = Path(__file__).resolve().parents[1] / "lessons"
TEXT = (LESSONS / "17-newton-euler.md").read_text(encoding="utf-8")


def _table() -> dict[int, tuple[int, str]]:
    """The cost table of the lesson: n → (recursion ops, closed-form ops or '—')."""
    rows = re.findall(r"^\| (\d) \| (\d+) \| (\d+|—) \|$", TEXT, re.M)
    return {int(n): (int(ne), el) for n, ne, el in rows}


@pytest.fixture(scope="module")
def elbow(service: ModelService):
    d = service.derive("elbow_arm")
    return d, newton_euler(d.model)


def test_the_elbow_arm_agrees_identically_and_at_20_states(elbow) -> None:
    d, ne = elbow
    agrees, checked, _ = agreement(ne, d, d.model.parameters)
    assert agrees and checked == "symbolic"
    assert "**identically**" in TEXT and "20 random states" in TEXT
    assert len(d.model.q) * 3 == 9 and "three functions of nine variables" in TEXT


def test_the_turret_and_shoulder_frames_accelerate_up_at_g(elbow) -> None:
    d, ne = elbow
    g = d.model.symbols["g"]
    turret, upper = ne.links[1], ne.links[2]
    assert list(turret.accel) == [0, 0, g]  # straight up, whatever the arm does
    assert sp.simplify(sum(e**2 for e in upper.accel) - g**2) == 0  # still g, in the tipped frame


def test_held_still_the_yaw_motor_carries_no_weight_and_the_elbow_needs_minus_1_47(elbow) -> None:
    d, ne = elbow
    m = d.model
    rest = {s: 0 for s in [*m.qd, *m.qdd]}
    assert sp.simplify(ne.tau[0].subs(rest)) == 0
    straight = {**rest, **dict.fromkeys(m.q, 0), **m.parameters}
    elbow_tau = float(ne.tau[2].subs(straight))
    expected = -m.parameters[m.symbols["m_forearm"]] * m.parameters[m.symbols["g"]] * m.parameters[m.symbols["cx_forearm"]]
    assert elbow_tau == pytest.approx(expected) and round(elbow_tau, 2) == -1.47 and "-1.47" in TEXT
    # a positive elbow turn about +y lowers the forearm's tip: the tip's height falls
    tip_z = (m.transforms["forearm"].p + m.transforms["forearm"].R * sp.Matrix([1, 0, 0]))[2]
    assert sp.diff(tip_z, m.q[2]).subs(straight) < 0


def test_the_recursion_column_of_the_cost_table_and_its_41_per_link() -> None:
    table = _table()
    assert sorted(table) == [2, 3, 4, 5, 6]
    ops = {n: recursion_ops(load_model(planar_chain(n))) for n in table}
    assert {n: table[n][0] for n in table} == ops
    assert {b - a for a, b in itertools.pairwise(ops.values())} == {41}
    assert "exactly 41 operations per link" in TEXT and "55, 96, 137, 178" in TEXT


@pytest.mark.parametrize("n", [2, 3])
def test_the_closed_form_column_small(n: int) -> None:
    d = derive_equations(load_model(planar_chain(n)))
    assert str(lagrange_ops(d)) == _table()[n][1]


@pytest.mark.slow
@pytest.mark.parametrize("n", [4, 5])
def test_the_closed_form_column_large(n: int) -> None:
    d = derive_equations(load_model(planar_chain(n)))
    assert str(lagrange_ops(d)) == _table()[n][1]


def test_from_five_links_the_engine_writes_products_of_sines_and_cosines() -> None:
    assert [basis_of(load_model(planar_chain(n))) for n in range(2, 6)] == ["fourier"] * 3 + ["polynomial"]
    assert _table()[6][1] == "—"


def _model_file(name: str):
    return load_model(json.loads((LESSONS / "models" / name).read_text(encoding="utf-8")))


@pytest.mark.parametrize("file,target,answer", [
    ("rp-tree.json", "equation:2", "m2*(rho_ddot - rho*theta_dot**2) + m2*g*sin(theta)"),
    ("rp-tree.json", "equation:1", "(I1 + I2 + m2*rho**2)*theta_ddot + 2*m2*rho*rho_dot*theta_dot + m2*g*rho*cos(theta)"),
])
def test_the_rp_exercises_are_the_recursions_torques(file: str, target: str, answer: str) -> None:
    model = _model_file(file)
    d = derive_equations(model)
    assert check_answer(d, target, answer).correct
    ne = newton_euler(model)
    k = int(target.split(":")[1]) - 1
    assert sp.expand(ne.tau[k] - sp.sympify(answer, locals=model.symbols)) == 0


def test_the_chain_exercise_is_the_recursion_at_rest() -> None:
    model = _model_file("planar-chain-2.json")
    answer = "g*(m1*lc1 + m2*l1)*cos(q1) + g*m2*lc2*cos(q1 + q2)"
    assert check_answer(derive_equations(model), "gravity:1", answer).correct
    rest = {s: 0 for s in [*model.qd, *model.qdd]}
    tau1 = newton_euler(model).tau[0].subs(rest)
    assert sp.simplify(sp.expand_trig(tau1 - sp.sympify(answer, locals=model.symbols))) == 0


def test_gravity_enters_only_through_the_base_acceleration(elbow) -> None:
    """Concept l17-gravity-base: with a_0 = 0 instead of −g, the torques at rest vanish."""
    d, _ = elbow
    data = json.loads(json.dumps(d.model.data))
    data["gravity"] = ["0", "0", "0"]
    ne = newton_euler(load_model(data))
    rest = {s: 0 for s in [*ne.model.qd, *ne.model.qdd]}
    assert all(sp.simplify(t.subs(rest)) == 0 for t in ne.tau)


def test_a_revolute_torque_is_the_axis_component_of_n(elbow) -> None:
    """Concept l17-torque-component: τ = aᵀ n, not |n| nor aᵀ f."""
    _, ne = elbow
    forearm = ne.links[3]
    axis = forearm.link.joint.axis
    assert sp.expand((axis.T * forearm.n)[0] - forearm.tau) == 0
    assert sp.expand((axis.T * forearm.f)[0] - forearm.tau) != 0


# ---- lesson 08: Euler's equations for the torque-free box ------------------------------------

L08 = (LESSONS / "08-rigid-body-kinetic-energy.md").read_text(encoding="utf-8")


def _torque_free(w0: list[float]):
    """ω_b(t) of the box of lessons/models/box-zyx.json by I ω̇ + ω × (I ω) = 0, with K and |L|."""
    import numpy as np
    from scipy.integrate import solve_ivp

    model = _model_file("box-zyx.json")
    inertia = np.array(model.bodies[0].inertia.subs(model.parameters).tolist(), dtype=float)
    run = solve_ivp(lambda t, w: np.linalg.solve(inertia, -np.cross(w, inertia @ w)), (0, 10), w0,
                    rtol=1e-11, atol=1e-12, max_step=0.01)
    W = run.y
    K = 0.5 * np.einsum("it,ij,jt->t", W, inertia, W)
    L = np.linalg.norm(inertia @ W, axis=0)
    return inertia, run.t, W, np.ptp(K) / K[0], np.ptp(L) / L[0]


def test_l08_the_box_flips_about_its_middle_axis_with_k_and_l_constant() -> None:
    inertia, t, W, dk, dl = _torque_free([0.05, 5, 0.05])
    assert [round(x, 3) for x in inertia.diagonal()] == [0.033, 0.067, 0.087] and r"\mathrm{diag}(0.033, 0.067, 0.087)" in L08
    assert inertia[0, 0] < inertia[1, 1] < inertia[2, 2]  # y is the middle axis
    first = t[W[1] < 0][0]
    assert 2.5 < first <= 3.0 + 0.05 and "within about 3 s" in L08
    assert W[1].min() < -4.9 and W[1].max() > 4.9 and round(W[0].max(), 1) == 4.3
    assert dk < 1e-10 and dl < 1e-10 and "one part in $10^{10}$" in L08


@pytest.mark.parametrize("w0", [[0.05, 0.05, 5], [5, 0.05, 0.05]])
def test_l08_about_the_largest_or_smallest_axis_the_spin_stays(w0: list[float]) -> None:
    import numpy as np

    _, _, W, dk, dl = _torque_free(w0)
    axis = int(np.argmax(w0))
    others = [k for k in range(3) if k != axis]
    assert np.abs(W[others]).max() < 0.1 and dk < 1e-10 and dl < 1e-10
    assert not np.allclose(W[others], W[others][:, :1])  # ω_b is not constant, even here
