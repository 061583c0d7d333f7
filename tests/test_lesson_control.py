"""Lesson 18 (control) and lesson 11's q̇ᵀCq̇ plot: every claimed number, sign and limit of the
prose computed by the engine, from the lessons' own blocks run as the page runs them."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lagrangelab.core.numeric.lqr import lqr
from lesson_text import blocks, says

ROOT = Path(__file__).resolve().parents[1]
SLUG = "control"
UPRIGHT = [np.pi / 2, 0.0]


def _plot(title_start: str, slug: str = SLUG) -> dict:
    found = [b for b in blocks(slug, "plot") if str(b.get("title", "")).startswith(title_start)]
    assert len(found) == 1, title_start
    return found[0]


def _says(*phrases: str, slug: str = SLUG) -> None:
    says(slug, *phrases)


def _fill(value, gains: dict):
    """The controller with its {name} places filled, as web/js/control_plot.js fills them."""
    if isinstance(value, str):
        whole = re.fullmatch(r"\{([A-Za-z_]\w*)\}", value)
        if whole:
            return gains[whole.group(1)]
        return re.sub(r"\{([A-Za-z_]\w*)\}", lambda m: f"({gains[m.group(1)]})", value)
    if isinstance(value, list):
        return [_fill(v, gains) for v in value]
    if isinstance(value, dict):
        return {k: _fill(v, gains) for k, v in value.items()}
    return value


def _run(client, block: dict, gains: dict | None = None, believed: dict | None = None, samples: int = 401, **extra) -> dict:
    """POST /api/simulate as the page sends a control plot (defaults: the sliders' values)."""
    values = {k: v[2] for k, v in block["gains"].items()} | (gains or {})
    body = {"model": block["model"], "q0": block["q0"], "qdot0": block["qdot0"], "t_final": block["t_final"],
            "dt": block["dt"], "samples": samples, "controller": _fill(block["controller"], values)} | extra
    if believed:
        body["controller_params"] = believed
    r = client.post("/api/simulate", json=body)
    assert r.status_code == 200, r.text
    return {k: (np.array(v, dtype=float) if isinstance(v, list) else v) for k, v in r.json().items()}


def _wrapped(x):
    return np.angle(np.exp(1j * np.asarray(x)))


# ---- lesson 11: q̇ᵀCq̇ = ½ q̇ᵀṀq̇ along a motion ---------------------------------------------------

def test_lesson11_the_two_powers_coincide_and_change_sign(client):
    block = _plot("The power of the velocity terms", "canonical-form")
    body = {k: block[k] for k in ("model", "q0", "qdot0", "t_final", "dt", "integrator", "quantities")} | {"samples": 600}
    r = client.post("/api/simulate", json=body)
    assert r.status_code == 200, r.text
    qc, qm = (np.array(r.json()["quantities"][k]) for k in block["series"])
    assert np.abs(qc - qm).max() < 1e-9
    assert qc.max() > 0.5 and qc.min() < -0.5  # not zero: it changes sign along the motion
    # and it is the arm's own −m2 l1 lc2 sin q2 · q̇1 q̇2 (q̇1 + q̇2) (lesson 11's note)
    q, v = np.array(r.json()["q"]), np.array(r.json()["qdot"])
    assert np.allclose(qc, -1.0 * 1.0 * 0.5 * np.sin(q[:, 1]) * v[:, 0] * v[:, 1] * (v[:, 0] + v[:, 1]), atol=1e-9)
    _says("two curves lie on top of each other", "they change sign", slug="canonical-form")


# ---- 1. PD plus gravity compensation --------------------------------------------------------------

def test_the_lyapunov_derivative_is_minus_qdot_kd_qdot(service):
    """V̇ for the two-link arm with the engine's M and C: −q̇ᵀK_d q̇, by Ṁ − 2C skew."""
    d = service.derive("two_link_arm")
    q, v = sp.Matrix(d.model.q), sp.Matrix(d.model.qd)
    M, C = d.mass_matrix, d.coriolis_matrix
    kp, kd, qd = sp.symbols("kp1 kp2", positive=True), sp.symbols("kd1 kd2", positive=True), sp.symbols("qd1 qd2")
    Kp, Kd = sp.diag(*kp), sp.diag(*kd)
    e = sp.Matrix(qd) - q
    qdd = M.inv() * (Kp * e - Kd * v - C * v)  # the closed loop with ĝ = g
    Mdot = sp.Matrix(2, 2, lambda i, j: sum(sp.diff(M[i, j], q[k]) * v[k] for k in range(2)))
    Vdot = (v.T * M * qdd)[0] + (v.T * Mdot * v)[0] / 2 - (e.T * Kp * v)[0]
    assert sp.simplify(Vdot + (v.T * Kd * v)[0]) == 0
    skew = Mdot - 2 * C
    assert sp.simplify(skew + skew.T) == sp.zeros(2, 2)


def test_pd_plot_settles_and_a_wrong_gravity_model_leaves_an_offset(client, service):
    block = _plot("PD plus gravity compensation")
    r = _run(client, block)
    assert np.abs(r["error"][-1]).max() < 1e-4  # "below 10^-4 rad on both joints"
    off = _run(client, block, believed={"m2": 2.0}, t_final=40)
    e = np.abs(off["error"][-1])
    assert e[0] == pytest.approx(0.24, abs=0.005) and e[1] == pytest.approx(0.10, abs=0.005)
    assert np.abs(off["error"][-1] - _run(client, block, believed={"m2": 2.0})["error"][-1]).max() < 0.005  # settled by 8 s
    # the offset is the spring making up the gravity the controller gets wrong: K_p e = g − ĝ
    q = off["q"][-1]
    g = service.numeric("two_link_arm").gravity(q)
    g_hat = service.numeric("two_link_arm", {"m2": 2.0}).gravity(q)
    assert np.allclose(40 * off["error"][-1], g - g_hat, atol=1e-3)
    _says("below $10^{-4}$ rad on both joints", "about $0.24$ rad away from $q_d$ on the first joint",
          "and $0.10$ rad on the second")


@pytest.mark.parametrize("seed", [11, 12])
def test_pd_plot_any_gains_of_the_sliders_never_let_v_grow(client, seed):
    """Concept l18-pd-any-gains: for gains anywhere on the sliders V never increases."""
    block = _plot("PD plus gravity compensation")
    rng = np.random.default_rng(seed)
    kp, kd = (float(rng.uniform(*block["gains"][k][:2])) for k in ("kp", "kd"))
    r = _run(client, block, {"kp": kp, "kd": kd}, samples=1601,
             quantities={"K": "kinetic_energy"})
    V = r["quantities"]["K"] + 0.5 * kp * (r["error"] ** 2).sum(axis=1)
    assert np.diff(V).max() < 1e-6 * V[0] and V[-1] < V[0]


# ---- 2. computed torque -----------------------------------------------------------------------------

def test_computed_torque_plot_exact_and_with_a_wrong_mass(client):
    block = _plot("Computed torque tracking")
    exact = _run(client, block)
    assert np.abs(exact["error"]).max() < 1e-6
    wrong = _run(client, block, believed={"m2": 1.2})  # concept l18-ct-wrong-model: "grows"
    err = np.abs(wrong["error"]).max(axis=1)
    assert err.max() > 1e-3 and err[0] < 1e-9 and err[:20].max() < err.max()
    assert err.max() < 0.1  # small and bounded: not "unstable"
    _says("the error stays below $10^{-6}$ rad over the five seconds", "the error grows past $10^{-3}$ rad")


# ---- 3. the Acrobot ------------------------------------------------------------------------------

def _lqr_numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"(-?\d+\.\d+)\*", text)]


def test_acrobot_gains_are_the_engines_lqr(service):
    block = _plot("The Acrobot, pumped up")
    out = lqr(service.numeric("two_link_arm"), UPRIGHT, [10, 10, 1, 1], 1, actuated=["tau2"])
    K, S = out["K"][0], out["S"]
    law = _lqr_numbers(block["controller"]["then"]["tau"][1])
    assert np.allclose(law, -K, rtol=1e-5)
    upper = [S[i, j] * (1 if i == j else 2) for i in range(4) for j in range(i, 4)]
    assert np.allclose(_lqr_numbers(block["controller"]["when"]), upper, rtol=1e-5)
    _says("u = 309.762\\,\\tilde q_1 + 78.6769\\,\\tilde q_2 + 113.731\\,\\dot q_1 + 33.6038\\,\\dot q_2")


def test_acrobot_upright_energy(service):
    num = service.numeric("two_link_arm")
    E = sum(num.energies(np.array([UPRIGHT]), np.zeros((1, 2))))[0]
    assert E == pytest.approx(19.62, abs=1e-9)
    _says("= 19.62$ J")


def test_acrobot_plot_swings_up_and_lqr_holds_it(client):
    block = _plot("The Acrobot, pumped up")
    r = _run(client, block, samples=4001)
    ts = r["switch_time"]
    assert ts == pytest.approx(4.9, abs=0.1)
    t, q = r["t"], r["q"]
    k = int(np.searchsorted(t, ts))
    # once over the top (past q1 = −3π/2), caught on the next arrival (q1 near −7π/2)
    assert q[:k, 0].min() < -3 * np.pi / 2 and abs(q[k, 0] + 7 * np.pi / 2) < 0.5
    assert np.abs(_wrapped(q[-1] - UPRIGHT)).max() < 1e-3 and np.abs(r["qdot"][-1]).max() < 1e-3
    assert np.allclose(r["tau"][:, 0], 0) and np.abs(r["tau"][:k, 1]).max() <= 10.0 + 1e-9
    E = r["energy"]
    assert E[0] < -19 and E[:k].max() > 0.9 * 19.62
    _says("once over the top", "after about 4.9 s", "upright to within $10^{-3}$")


def test_lqr_alone_from_hanging_does_not_get_there(client):
    """Concept l18-lqr-alone: the LQR law switched on at the start does not reach upright."""
    block = _plot("The Acrobot, pumped up")
    body = {"model": "two_link_arm", "q0": block["q0"], "qdot0": block["qdot0"], "t_final": block["t_final"],
            "dt": block["dt"], "samples": 201, "controller": block["controller"]["then"]}
    r = client.post("/api/simulate", json=body)
    if r.status_code == 422:  # it diverges: certainly not held upright
        assert r.json()["detail"]["error"] == "diverged"
        return
    q = np.array(r.json()["q"])
    assert np.abs(_wrapped(q[-1] - UPRIGHT)).max() > 0.5


# ---- the exercises ---------------------------------------------------------------------------------

def _exercises() -> list[dict]:
    return blocks(SLUG, "exercise")


@pytest.mark.parametrize("ex", _exercises(), ids=lambda e: e["id"])
def test_exercise_answers_check_with_the_engine(client, ex):
    model = ex.get("model") or json.loads((ROOT / "lessons" / "models" / ex["model_file"]).read_text())
    r = client.post("/api/check", json={"model": model, "target": ex["target"], "answer": ex["answer"]})
    assert r.status_code == 200, r.text
    assert r.json()["correct"], r.json()
