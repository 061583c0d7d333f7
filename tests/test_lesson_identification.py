"""Lesson 19 (identification): every number the page quotes, computed by the engine.

The two ``identify`` blocks are read from the lesson by the app's loader and run as the page
runs them (``POST /api/identify/excite`` then ``POST /api/identify``, here through the core
functions those routes call): the condition numbers of the page's excitations, the standard
errors and estimates the prose quotes, the residuals with friction left out and modelled,
and the recovery of Θ_b to the noise level, also on a model this test builds itself.
"""

from __future__ import annotations

import json
import math
import re
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy as sp

from lagrangelab.core.errors import ModelError
from lagrangelab.core.numeric.excitation import excite
from lagrangelab.core.numeric.identification import Friction, identify
from lagrangelab.lessons.loader import load_lessons
from shared import shared_service

LESSONS = Path(__file__).resolve().parents[1] / "lessons"
INERTIAL = ["I1 + l1**2*m2 + lc1**2*m1", "I2 + lc2**2*m2", "l1*lc2*m2"]
GRAVITY = ["g*(l1*m2 + lc1*m1)", "g*lc2*m2"]


@cache
def _blocks() -> list[dict[str, Any]]:
    lesson = load_lessons(LESSONS).get("identification")
    assert not lesson.errors, lesson.errors
    return [b for b in lesson.blocks if b["kind"] == "identify"]


def _text() -> str:
    return next(LESSONS.glob("*-identification.md")).read_text(encoding="utf-8")


def _trajectory(block: dict[str, Any], values: dict[str, float]) -> list[str]:
    """As the page substitutes: each slider name replaced by its value in parentheses."""
    pattern = re.compile(r"\b(" + "|".join(values) + r")\b")
    return [pattern.sub(lambda m: f"({values[m.group(1)]})", text) for text in block["trajectory"]]


def run(index: int, arm: tuple[str, ...] | None = None, fit: tuple[str, ...] | None = None,
        sigma: float | None = None, t_final: float | None = None, **sliders: float) -> tuple[dict[str, Any], dict[str, Any]]:
    """(excitation, identification) of the page's block ``index`` at its start values, changed by
    the arguments: what the page shows after the student moves those sliders and switches."""
    block = _blocks()[index]
    values = {s["name"]: s["value"] for s in block["sliders"]} | sliders
    arm = tuple(block["arm"]) if arm is None else arm
    fit = tuple(block["fit"]) if fit is None else fit
    coeffs = {e["name"]: e["values"] for e in block["effects"]}
    num = shared_service().numeric(block["model"], None)
    data = excite(num, _trajectory(block, values), t_final=t_final or block["t_final"], dt=block["dt"],
                  noise=block["noise"]["value"] if sigma is None else sigma, seed=block["seed"],
                  viscous=coeffs["viscous"] if "viscous" in arm else None,
                  coulomb=coeffs["coulomb"] if "coulomb" in arm else None,
                  rotor=coeffs["rotor"] if "rotor" in arm else None)
    out = identify(num.derivation, num.derivation.model.defaults(None), data["samples"],
                   Friction(viscous="viscous" in fit, coulomb="coulomb" in fit, rotor="rotor" in fit))
    return data, out


def _z(data: dict[str, Any], out: dict[str, Any]) -> dict[str, float]:
    """|estimate − truth| / standard error of every parameter the fit and the truth share."""
    return {k: abs(out["theta"][k] - data["theta"][k]) / out["std"][k] for k in out["columns"] if k in data["theta"]}


# ---- section 1: the base parameters ---------------------------------------------------------

def test_nine_products_merge_into_five_base_parameters() -> None:
    d = shared_service().derive("two_link_arm")
    step = next(s for s in shared_service().derive_json("two_link_arm")["steps"] if s["id"] == "regressor")
    assert "9 products" in step["text"] and "5 grouped" in step["text"]
    assert [str(t) for t in d.base_theta] == ["I1 + l1**2*m2 + lc1**2*m1", "I2 + lc2**2*m2", "g*(l1*m2 + lc1*m1)",
                                              "g*lc2*m2", "l1*lc2*m2"]
    # I1, l1²m2 and lc1²m1 multiply the same column (q1_ddot, 0): only their sum is seen
    q1dd = sp.Symbol("q1_ddot", real=True)
    assert list(d.base_Y[:, 0]) == [q1dd, 0]
    # the coupling l1 lc2 m2 is a base parameter by itself (concept l19-alone), I1 and m2 are not
    base = [str(t) for t in d.base_theta]
    assert "l1*lc2*m2" in base and "I1" not in base and "m2" not in base and "m1 + m2" not in base
    # its column alone holds cos q2 and sin q2
    q2 = sp.Symbol("q2", real=True)
    holds = [any(e.has(sp.cos(q2)) or e.has(sp.sin(q2)) for e in d.base_Y[:, j]) for j in range(5)]
    assert holds == [False, False, False, False, True]


def test_the_grouped_columns_are_the_same_column() -> None:
    """The prose: the columns of I1, l1²m2, lc1²m1 are one column; g l1 m2 and g lc1 m1 share cos q1."""
    d = shared_service().derive("two_link_arm")
    step = next(s for s in shared_service().derive_json("two_link_arm")["steps"] if s["id"] == "regressor")
    theta = next(e for e in step["equations"] if e["lhs"] == "theta")["latex"]
    for piece in ("I_{1}", "l_{1}^{2} m_{2}", "l_{c1}^{2} m_{1}", "g l_{1} m_{2}", "g l_{c1} m_{1}"):
        assert piece in theta
    assert sp.simplify(d.base_Y[0, 2] - sp.cos(sp.Symbol("q1", real=True))) == 0


# ---- section 2: least squares and noise -----------------------------------------------------

def test_the_page_block_recovers_theta_to_the_noise_level() -> None:
    data, out = run(0)
    assert out["samples"] == 501 and len(out["columns"]) == 5  # "501 samples, 1002 equations"
    z = _z(data, out)
    assert set(z) == set(out["columns"])
    assert max(z.values()) < 3 and round(max(z.values())) == 2  # "within three … the largest is about 2"
    assert round(out["sigma"], 3) == 0.049 and _blocks()[0]["noise"]["value"] == 0.05
    assert all(1e-3 < out["std"][k] < 1e-2 for k in out["columns"])  # "a few thousandths"


def test_without_noise_the_estimate_is_exact_and_the_errors_scale_with_sigma() -> None:
    data, exact = run(0, sigma=0.0)
    for k in exact["columns"]:
        assert exact["theta"][k] == pytest.approx(data["theta"][k], rel=1e-9)
    _, one = run(0, sigma=0.05)
    _, two = run(0, sigma=0.1)
    for k in one["columns"]:
        assert two["std"][k] == pytest.approx(2 * one["std"][k], rel=1e-9)


def test_the_samples_needed() -> None:
    """Concept l19-samples: 5 parameters of a 2-joint arm need 3 samples (6 equations); 2 are refused."""
    data, _ = run(0)
    d = shared_service().derive("two_link_arm")
    values = d.model.defaults(None)
    cut = lambda k: {f: rows[:k] for f, rows in data["samples"].items() if f != "t"}  # noqa: E731
    with pytest.raises(ModelError) as err:
        identify(d, values, cut(2))
    assert err.value.code == "not_identifiable" and "at least 3 samples" in err.value.message
    out = identify(d, values, cut(3))
    assert out["rank"] == 5
    with pytest.raises(ModelError) as err:  # all columns on: 10 parameters need 6 samples
        identify(d, values, cut(5), Friction(True, True, True))
    assert "at least 6 samples" in err.value.message


# ---- section 3: the condition number ----------------------------------------------------------

def test_the_condition_numbers_of_the_page_excitations() -> None:
    _, rich = run(0)
    _, small = run(0, A=0.05)
    _, slow = run(0, A=0.05, w=0.2)
    assert round(rich["condition_number"], 1) == 4.6
    assert round(small["condition_number"]) == 74
    assert round(slow["condition_number"]) == 665
    ratios = [small["std"][k] / rich["std"][k] for k in INERTIAL]
    assert round(min(ratios)) == 25 and round(max(ratios)) == 32  # "grow by a factor of 25 to 32"
    first = INERTIAL[0]
    assert round(rich["std"][first], 3) == 0.004 and round(small["std"][first], 2) == 0.09
    for k in GRAVITY:  # "stay near 0.003"
        for out in (rich, small, slow):
            assert 0.002 <= out["std"][k] <= 0.0035
    assert round(slow["theta"][first], 1) == 2.2 and round(slow["std"][first], 2) == 0.85


def test_small_motions_shrink_the_inertial_columns_only() -> None:
    """The inertial columns "about twenty times smaller at A = 0.05 than at A = 1"; the gravity columns "stay of order one"."""
    from lagrangelab.core.numeric.identification import identification_regressor
    reg = identification_regressor(shared_service().derive("two_link_arm"))
    rms = []
    for sliders in ({}, {"A": 0.05}):
        data, _ = run(0, **sliders)
        arrays = [np.asarray(data["samples"][f], dtype=float) for f in ("q", "qdot", "qddot")]
        rms.append(np.sqrt(np.mean(reg.evaluate(*arrays, []).reshape(-1, 5) ** 2, axis=0)))
    ratio = rms[0] / rms[1]
    assert all(18.5 < ratio[j] < 20.5 for j in (0, 1, 4))  # the inertial columns, "about twenty times"
    assert all(0.5 < r[j] <= 1.0 for r in rms for j in (2, 3))  # cos q1, cos(q1 + q2)


def test_more_samples_do_not_mend_a_poor_motion() -> None:
    """Concept l19-poor-excitation: 4 times the samples halve every error and leave cond(W) alone."""
    _, rich = run(0)
    _, short = run(0, A=0.05)
    _, long = run(0, A=0.05, t_final=80)
    assert long["condition_number"] == pytest.approx(short["condition_number"], rel=0.01)
    for k in short["columns"]:
        assert long["std"][k] / short["std"][k] == pytest.approx(0.5, abs=0.05)
    assert all(long["std"][k] > 10 * rich["std"][k] for k in INERTIAL)


def test_a_joint_that_never_moves_is_refused_with_friction_columns() -> None:
    d = shared_service().derive("two_link_arm")
    num = shared_service().numeric("two_link_arm", None)
    data = excite(num, ["sin(t) + 0.4*sin(2.3*t)", "0.3"], t_final=10, dt=0.05)
    with pytest.raises(ModelError) as err:
        identify(d, d.model.defaults(None), data["samples"], Friction(viscous=True))
    assert err.value.code == "not_identifiable" and "viscous_q2" in err.value.message


def test_the_residual_does_not_depend_on_the_excitation() -> None:
    """Concept l19-residual: a poor excitation inflates the errors, not the residual."""
    for sliders in ({}, {"A": 0.05}, {"A": 0.05, "w": 0.2}, {"A": 1.05, "w": 2.1}):
        _, out = run(0, **sliders)
        assert out["residual_rms"] == pytest.approx(0.05, rel=0.05)


def test_the_condition_number_depends_on_the_units() -> None:
    """The caution: scaling a column (other units) changes cond(W) and nothing physical."""
    data, out = run(0)
    d = shared_service().derive("two_link_arm")
    from lagrangelab.core.numeric.identification import identification_regressor
    reg = identification_regressor(d)
    arrays = [np.asarray(data["samples"][f], dtype=float) for f in ("q", "qdot", "qddot")]
    W = reg.evaluate(*arrays, []).reshape(-1, 5)
    assert np.linalg.cond(W) == pytest.approx(out["condition_number"], rel=1e-9)
    scaled = W * np.array([100, 100, 1, 1, 100])
    assert abs(np.linalg.cond(scaled) - np.linalg.cond(W)) > 10


# ---- section 4: friction and rotor inertia ----------------------------------------------------

def test_unmodelled_friction_shows_in_the_residual() -> None:
    block = _blocks()[1]
    assert block["arm"] == ["viscous", "coulomb", "rotor"] and block["fit"] == []
    coeffs = {e["name"]: e["values"] for e in block["effects"]}
    assert coeffs == {"viscous": [0.3, 0.15], "coulomb": [0.2, 0.1], "rotor": [0.04, 0.02]}
    data, without = run(1)
    assert round(data["theta"]["I1 + l1**2*m2 + lc1**2*m1 + rotor_q1"], 3) == 1.373  # "reads 1.373, not 1.333"
    assert round(without["residual_rms"], 2) == 0.31 and round(without["residual_rms"] / 0.05) == 6
    data, full = run(1, fit=("viscous", "coulomb", "rotor"))
    assert round(full["residual_rms"], 3) == 0.049
    assert len(full["columns"]) == 10 and full["columns"][0] == "I1 + l1**2*m2 + lc1**2*m1 + rotor_q1"
    assert "rotor_q1" not in full["columns"] and "rotor_q2" in full["columns"]
    assert max(_z(data, full).values()) < 2 and set(_z(data, full)) == set(full["columns"])
    assert round(full["condition_number"], 1) == 8.7
    # "the standard errors … are inflated by the same factor" (same motion, same W: by σ̂'s ratio, about 6)
    _, clean = run(0)
    factor = without["sigma"] / clean["sigma"]
    assert round(factor) == 6
    for k in clean["columns"]:
        assert without["std"][k] / clean["std"][k] == pytest.approx(factor, rel=1e-9)


def test_the_page_shows_the_predicted_torques() -> None:
    """POST /api/identify's tau_predicted is Y Θ̂: measured − predicted is the residual."""
    data, out = run(0)
    tau = np.asarray(data["samples"]["tau"])
    pred = np.asarray(out["tau_predicted"])
    assert pred.shape == tau.shape
    assert math.sqrt(np.mean((tau - pred) ** 2)) == pytest.approx(out["residual_rms"], rel=1e-9)


# ---- a model this test builds ---------------------------------------------------------------

RP_ARM = {
    "name": "rp_arm_identification",
    "title": "A planar arm with a revolute and a prismatic joint",
    "summary": "Link 1 turns by theta about the origin; a slider on it sits at distance rho.",
    "coordinates": ["theta", "rho"],
    "parameters": {"m1": 2.0, "lc1": 0.3, "I1": 0.05, "m2": 0.7, "I2": 0.02, "g": 9.81},
    "bodies": [
        {"name": "link1", "mass": "m1", "com": ["lc1*cos(theta)", "lc1*sin(theta)", "0"], "rotation_z": "theta", "inertia": "I1"},
        {"name": "slider", "mass": "m2", "com": ["rho*cos(theta)", "rho*sin(theta)", "0"], "rotation_z": "theta", "inertia": "I2"},
    ],
    "gravity": ["0", "-g", "0"],
}


def test_a_model_the_test_builds_is_recovered_to_the_noise_level(client) -> None:
    """Done when: the identification recovers Θ_b to the noise level on a model the test builds."""
    traj = ["0.8*sin(0.9*t) + 0.4*sin(2.3*t + 0.5)", "0.6 + 0.2*sin(1.3*t) + 0.1*sin(3.1*t + 1)"]
    excite_body = {"model": RP_ARM, "params": {"m2": 1.3, "I1": 0.08}, "trajectory": traj, "t_final": 30, "dt": 0.02,
                   "noise": 0.02, "seed": 7, "friction": {"viscous": [0.2, 0.5]}}
    r = client.post("/api/identify/excite", json=excite_body)
    assert r.status_code == 200, r.text
    data = r.json()
    r = client.post("/api/identify", json={"model": RP_ARM, "samples": data["samples"], "friction": {"viscous": True}})
    assert r.status_code == 200, r.text
    out = r.json()
    assert set(out["columns"]) == set(data["theta"])
    assert out["sigma"] == pytest.approx(0.02, rel=0.1)
    z = _z(data, out)
    assert max(z.values()) < 4, z
    # with the true parameters changed (m2 = 1.3, I1 = 0.08), the estimate is of those, not the defaults
    m2 = next(k for k in out["columns"] if k == "g*m2")
    assert out["theta"][m2] == pytest.approx(9.81 * 1.3, abs=4 * out["std"][m2])
    exact = client.post("/api/identify/excite", json=excite_body | {"noise": 0}).json()
    out0 = client.post("/api/identify", json={"model": RP_ARM, "samples": exact["samples"],
                                              "friction": {"viscous": True}}).json()
    for k, v in exact["theta"].items():
        assert out0["theta"][k] == pytest.approx(v, rel=1e-8, abs=1e-10)


# ---- the exercises' models --------------------------------------------------------------------

def _model(name: str) -> dict[str, Any]:
    return json.loads((LESSONS / "models" / name).read_text(encoding="utf-8"))


def test_the_exercises_claims() -> None:
    service = shared_service()
    payload = service.derive(_model("two-link-payload.json"))
    assert len(payload.base_theta) == 5 and "g*(l2*mL + lc2*m2)" in [str(t) for t in payload.base_theta]
    pendulum = service.derive(_model("damped-pendulum.json"))
    assert [str(t) for t in pendulum.base_theta] == ["b", "l**2*m", "g*l*m"]
    assert sp.Symbol("theta_dot", real=True) in set(pendulum.base_Y)
    rotor = _model("two-link-geared-rotor.json")["parameters"]
    assert rotor["kr"] ** 2 * rotor["Ir"] == pytest.approx(0.25)
    assert rotor["I2"] + rotor["lc2"] ** 2 * rotor["m2"] == pytest.approx(0.333)  # "as much as the link itself"


def test_the_prose_quotes_these_numbers() -> None:
    """The numbers checked above are the ones written in the lesson."""
    text = _text()
    for quoted in ("about 4.6", "about 74", "25 to 32", "about 665", "2.2 ± 0.85", "0.049", "about 0.31 N·m",
                   "six times", "about 8.7", "reads 1.373, not 1.333", "$5 + 2 + 2 + 1 = 10$", "501 samples, 1002", "0.25 kg·m²"):
        assert quoted in text, quoted
