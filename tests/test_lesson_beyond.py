"""Lesson 16, beyond two planar links: the RP arm, the four-bar and the elbow arm, every claimed
term, sign, count and number of the page computed with the engine.

The model files are the lesson's own (lessons/models/rp-arm.json, four-bar.json); the lesson file
is read directly, whitespace-insensitively.
"""

from __future__ import annotations

import copy
import json
from functools import cache

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq

from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.numeric.simulation import simulate
from lagrangelab.core.symbolic.check import check_answer
from lesson_text import LESSONS, blocks, says
from shared import shared_service

ROOT = LESSONS
SLUG = "beyond-two-links"


def _says(*phrases: str) -> None:
    says(SLUG, *phrases)


def _blocks(directive: str) -> list[dict]:
    return blocks(SLUG, directive)


def _right(concept_id: str) -> str:
    (body,) = [b for b in _blocks("concept") if b["id"] == concept_id]
    (right,) = [c for c in body["choices"] if c.get("correct")]
    return right["text"]


def _model(name: str) -> dict:
    return json.loads((ROOT / "models" / name).read_text(encoding="utf-8"))


@cache
def _derived(name: str):
    return shared_service().derive(_model(name))


def _sym(d, name: str) -> sp.Symbol:
    everything = list(d.model.q) + list(d.model.qd) + list(d.model.qdd) + list(d.model.parameters)
    everything += [s for e in d.equations for s in e.free_symbols]
    (found,) = {s for s in everything if str(s) == name}
    return found


def _zero(e: sp.Expr | sp.Matrix) -> bool:
    if isinstance(e, sp.MatrixBase):
        return all(_zero(x) for x in e)
    return sp.simplify(e) == 0


# ---- the RP arm --------------------------------------------------------------------------------


def test_rp_arm_mass_matrix_christoffel_and_its_two_velocity_products() -> None:
    d = _derived("rp-arm.json")
    rho, thd, rhd = (_sym(d, n) for n in ("rho", "theta_dot", "rho_dot"))
    m1, lc1, I1, m2, I2 = (_sym(d, n) for n in ("m1", "lc1", "I1", "m2", "I2"))
    assert _zero(d.mass_matrix - sp.diag(I1 + I2 + m1 * lc1**2 + m2 * rho**2, m2))
    c = d.christoffel  # c[i][j][k], 0-based
    nonzero = {(i + 1, j + 1, k + 1): c[i][j][k] for i in range(2) for j in range(2) for k in range(2) if not _zero(c[i][j][k])}
    assert set(nonzero) == {(1, 2, 1), (2, 1, 1), (1, 1, 2)}
    assert _zero(nonzero[1, 2, 1] - m2 * rho) and _zero(nonzero[1, 1, 2] + m2 * rho)
    cq = d.coriolis_matrix * sp.Matrix([thd, rhd])
    assert _zero(cq[0] - 2 * m2 * rho * rhd * thd) and _zero(cq[1] + m2 * rho * thd**2)
    _says(r"c_{121} = c_{211} = m_2\rho", r"c_{112} = -m_2\rho", r"$2m_2\rho\dot\rho\dot\theta$", r"$-m_2\rho\dot\theta^2$")


def test_rp_arm_exercises_are_the_engines_equations() -> None:
    d = _derived("rp-arm.json")
    answers = {b["id"]: b for b in _blocks("exercise")}
    for ex_id in ("l16-rp-tau", "l16-rp-force"):
        body = answers[ex_id]
        assert check_answer(d, body["target"], body["answer"]).correct, ex_id
    # without the Coriolis or the centrifugal term the answer is refused
    assert not check_answer(d, "equation:1", answers["l16-rp-tau"]["answer"].replace(" + 2*m2*rho*rho_dot*theta_dot", "")).correct
    assert not check_answer(d, "equation:2", "m2*rho_ddot + m2*g*sin(theta)").correct


def test_rp_arm_concepts_the_push_torque_and_the_free_slider(service: ModelService) -> None:
    d = _derived("rp-arm.json")
    subs = {_sym(d, "g"): 0, _sym(d, "theta_ddot"): 0, _sym(d, "rho"): 0.5, _sym(d, "rho_dot"): 0.3,
            _sym(d, "theta_dot"): 2.0, _sym(d, "rho_ddot"): 0}
    tau = float(d.equations[0].subs(subs).subs(d.model.defaults(None)))
    assert tau > 0 and abs(tau - 2 * 0.5 * 0.5 * 0.3 * 2.0) < 1e-12  # 2 m2 ρ ρ̇ θ̇ with m2 = 0.5
    assert "positive torque" in _right("l16-rp-push")
    num = service.numeric(_model("rp-arm.json"), {"g": 0.0})
    run = simulate(num, [0.0, 0.5], [3.0, 0.0], ["0", "0"], t_final=0.5, dt=0.001, integrator="rk4")
    rho, thd = run["q"][:, 1], run["qdot"][:, 0]
    assert np.all(np.diff(rho) > 0) and np.all(np.diff(thd) < 0)  # out it goes, and the spin slows
    p = _model("rp-arm.json")["parameters"]
    inertia = p["I1"] + p["I2"] + p["m1"] * p["lc1"] ** 2 + p["m2"] * rho**2
    np.testing.assert_allclose(inertia * thd, inertia[0] * thd[0], rtol=1e-8)  # angular momentum kept
    assert "sleeve slows down" in _right("l16-rp-free")


# ---- the four-bar -----------------------------------------------------------------------------


def _four_bar_start() -> list[float]:
    """θ1 = π/2, and θ2, θ3 solved from the loop (the rocker's elbow up)."""
    p = _model("four-bar.json")["parameters"]
    l1, l2, l3, d = p["l1"], p["l2"], p["l3"], p["d"]
    A = np.array([0.0, l1])

    def gap(th3: float) -> float:
        B = np.array([d + l3 * np.cos(th3), l3 * np.sin(th3)])
        return float(np.linalg.norm(B - A) - l2)

    th3 = brentq(gap, 0.5, 2.5)
    B = np.array([d + l3 * np.cos(th3), l3 * np.sin(th3)])
    th2 = float(np.arctan2(*(B - A)[::-1]))
    return [np.pi / 2, th2, th3]


def _four_bar_drift(service: ModelService, omega: float) -> float:
    run = simulate(service.numeric(_model("four-bar.json")), _four_bar_start(), [0.0, 0.0, 0.0], None,
                   t_final=10, dt=0.05, integrator="rk4", stabilization=omega)
    return float(np.max(np.abs(run["constraint_residual"][:, 0])))


def test_four_bar_one_degree_of_freedom_grashof_and_the_pin_force() -> None:
    d = _derived("four-bar.json")
    data = _model("four-bar.json")
    p = data["parameters"]
    q0 = _four_bar_start()
    h = sp.Matrix(_constraint_exprs(d))
    A = h.jacobian(d.model.q)
    values = {str(k): v for k, v in p.items()}
    at = {s: values[str(s)] for s in h.free_symbols | A.free_symbols if str(s) in values} | dict(zip(d.model.q, q0))
    assert np.max(np.abs(np.array(h.subs(at), dtype=float))) < 1e-9
    assert np.linalg.matrix_rank(np.array(A.subs(at), dtype=float)) == 2  # 3 − 2 = 1 degree of freedom
    assert "One." == _right("l16-fourbar-dof")
    lengths = sorted([p["l1"], p["l2"], p["l3"], p["d"]])
    assert lengths[0] == p["l1"] and lengths[0] + lengths[3] <= lengths[1] + lengths[2]  # Grashof: the crank turns
    # (Aᵀλ)_2 is the generalized force of (λ1, λ2) at the coupler's end B; (Aᵀλ)_3 that of −(λ1, λ2) at the rocker's
    lam = sp.Matrix([_sym(d, "lam1"), _sym(d, "lam2")])
    th1, th2, th3 = d.model.q
    l1, l2, l3, dd = (_sym(d, n) for n in ("l1", "l2", "l3", "d"))
    B_coupler = sp.Matrix([l1 * sp.cos(th1) + l2 * sp.cos(th2), l1 * sp.sin(th1) + l2 * sp.sin(th2)])
    B_rocker = sp.Matrix([dd + l3 * sp.cos(th3), l3 * sp.sin(th3)])
    Atl = A.T * lam
    assert _zero(Atl[1] - (B_coupler.diff(th2).T * lam)[0])
    assert _zero(Atl[2] - (B_rocker.diff(th3).T * (-lam))[0])
    _says("the force, in newtons, that the rocker exerts on the coupler through the pin",
          r"$l_1 = 0.3$, $l_2 = 1.0$, $l_3 = 0.8$, $d = 0.9$ m")


def _constraint_exprs(d) -> list[sp.Expr]:
    """The holonomic constraints h(q) of the four-bar, parsed from its model file like the engine's."""
    data = _model("four-bar.json")
    names = {str(s): s for s in list(d.model.q) + list(d.model.parameters)}
    return [sp.sympify(c["holonomic"], locals=names) for c in data["constraints"]]


def test_four_bar_rocker_exercise_and_the_multiplier_signs() -> None:
    d = _derived("four-bar.json")
    (body,) = [b for b in _blocks("exercise") if b["id"] == "l16-fourbar-rocker"]
    assert check_answer(d, body["target"], body["answer"]).correct
    flipped = body["answer"].replace("lam2*cos(th3) - lam1*sin(th3)", "lam1*sin(th3) - lam2*cos(th3)")
    assert not check_answer(d, body["target"], flipped).correct


def test_four_bar_drifts_open_and_baumgarte_holds_it(service: ModelService) -> None:
    free, held, stiff = (_four_bar_drift(service, w) for w in (0.0, 10.0, 20.0))
    assert round(free, 1) == 0.5
    assert held < 0.002 and stiff > held
    _says("reaches about 0.5 m", r"With $\omega = 10$/s the same run keeps $|h_1|$ below 0.002 m",
          "with fixed steps of 0.05 s of the rk4 integrator")


def test_the_pendulum_drift_plots_and_omega_too_large(service: ModelService) -> None:
    plots = {b["title"]: b for b in _blocks("plot")}
    free = plots["The rod's constraint drifts (no stabilization)"]
    held = plots["The same run with Baumgarte's terms, ω = 5/s"]
    num = service.numeric("pendulum_xy")

    def run(block: dict, omega: float) -> dict:
        return simulate(num, block["q0"], block["qdot0"], None, t_final=block["t_final"], dt=block["dt"],
                        integrator=block["integrator"], stabilization=omega)

    drift = {w: float(np.max(np.abs(run(free, w)["constraint_residual"][:, 0]))) for w in (0.0, 5.0, 20.0)}
    assert drift[0.0] > 5e-2 and drift[5.0] < 5e-3 and drift[20.0] > drift[5.0]
    assert round(drift[0.0], 1) == 0.2 and drift[0.0] < 0.2  # "almost 0.2 m after 10 s"
    _says("the bob has left its circle by almost 0.2 m after 10 s")
    assert held["stabilization"] == 5 and free.get("stabilization", 0) == 0
    # the rod's tension −2λl is largest at the bottom of the swing
    r = run(held, 5.0)
    lam, y = r["multipliers"][:, 0], r["q"][:, 1]
    assert np.all(lam < 0) and abs(y[np.argmin(lam)] - y.min()) < 0.02
    assert "a larger $\\omega$ makes the drift worse" in _right("l16-baumgarte-omega")


# ---- the elbow arm ----------------------------------------------------------------------------


def test_elbow_arm_positive_shoulder_lowers_the_arm_and_the_gravity_exercise(service: ModelService) -> None:
    d = service.derive("elbow_arm")
    yaw, shoulder, elbow = d.model.q
    z = d.model.bodies[2].com[2]
    dz = sp.diff(z, shoulder).subs({yaw: 0, shoulder: 0, elbow: 0})
    x_e, c_f = _sym(d, "elbow_x"), _sym(d, "cx_forearm")
    assert _zero(dz + (x_e + c_f))
    assert float(dz.subs(d.model.defaults(None))) < 0
    assert _right("l16-elbow-sign") == "Down."
    (body,) = [b for b in _blocks("exercise") if b["id"] == "l16-elbow-g2"]
    assert check_answer(d, body["target"], body["answer"]).correct
    g2 = d.gravity_vector[1].subs({shoulder: 0, elbow: 0}).subs(d.model.defaults(None))
    assert float(g2) < 0
    _says(r"$z_s - x_e\sin q_s - c_f\sin(q_s + q_e)$", "a positive shoulder angle **lowers** the arm")


def test_elbow_arm_yaw_decouples_only_while_the_masses_stay_in_the_pitch_plane(service: ModelService) -> None:
    d = service.derive("elbow_arm")
    M = d.mass_matrix
    assert M[0, 1] == 0 and M[0, 2] == 0 and not _zero(M[1, 2])
    assert M[1, 2].has(sp.cos(d.model.q[2]))
    assert M[0, 0].has(d.model.q[1]) and M[0, 0].has(d.model.q[2])  # the yaw inertia changes with the reach
    data = copy.deepcopy(builtin_data("elbow_arm"))
    forearm = next(link for link in data["links"] if link["name"] == "forearm")
    forearm["inertial"]["origin"]["xyz"][1] = "0.05"  # the forearm's centre off the pitch plane
    off = service.derive(data).mass_matrix
    assert not _zero(off[0, 1])
    _says("$M_{12} = M_{13} = 0$", "every centre of mass lies in the vertical plane that the pitch joints move in")


@pytest.mark.parametrize("name", ["rp-arm.json", "four-bar.json"])
def test_the_model_files_are_the_lessons(name: str) -> None:
    used = {b.get("model_file") for kind in ("derive", "exercise") for b in _blocks(kind)}
    assert name in used


def test_the_four_bar_derivation_prints_its_angles_as_theta() -> None:
    """The page's live step names the coordinates th1, th2, th3: the engine prints them θ₁, θ₂, θ₃
    (as the lesson's text and figure write them), not t_{h1}, the rule for names like lc2."""
    steps = {s["id"]: s for s in shared_service().derive_json(_model("four-bar.json"))["steps"]}
    latex = " ".join(e["latex"] for e in steps["euler_lagrange"]["equations"])
    assert r"\theta_{1}" in latex and r"\ddot{\theta}_{1}" in latex and r"\theta_{3}" in latex
    assert "t_{h" not in latex
