"""``POST /api/check``: typed answers against the derivation, with hand-derived answers.

The correct answers come from the textbook (Spong's two-link arm in ``mechanics_reference``),
never from the engine, and are sent in several forms (as written, expanded, factored). Wrong
answers of each kind (a sign, a missing term, a factor 2, an expression that agrees at a few
points only) must be refused with feedback that names the kind of difference and never contains
the right answer.
"""

from __future__ import annotations

import pytest
import sympy as sp
from fastapi.testclient import TestClient

from mechanics_reference import R, plain_symbols, spong_two_link

S = spong_two_link()


def _hand_targets() -> dict[str, sp.Expr]:
    out: dict[str, sp.Expr] = {"kinetic_energy": S["K"], "potential_energy": S["V"], "lagrangian": S["L"]}
    for k in range(2):
        out[f"partial_qdot:{k + 1}"] = S["partial_qdot"][k]
        out[f"time_derivative:{k + 1}"] = S["time_derivative"][k]
        out[f"partial_q:{k + 1}"] = S["partial_q"][k]
        out[f"equation:{k + 1}"] = S["equations"][k]
        out[f"gravity:{k + 1}"] = S["g"][k]
        for j in range(2):
            out[f"mass_matrix:{k + 1},{j + 1}"] = S["M"][k, j]
            out[f"coriolis_matrix:{k + 1},{j + 1}"] = S["C"][k, j]
            for i in range(2):
                out[f"christoffel:{i + 1},{j + 1},{k + 1}"] = S["christoffel"][i][j][k]
    return out


TARGETS = _hand_targets()
NONZERO = [t for t, e in TARGETS.items() if e != 0]


def check(client: TestClient, target: str, answer: str, model="two_link_arm") -> dict:
    r = client.post("/api/check", json={"model": model, "target": target, "answer": answer})
    assert r.status_code == 200, r.text
    body = r.json()
    assert isinstance(body["correct"], bool) and isinstance(body["feedback"], str) and body["feedback"]
    return body


def _forms(expr: sp.Expr) -> list[str]:
    forms = {sp.sstr(expr), sp.sstr(sp.expand(expr)), sp.sstr(sp.factor(expr)), sp.sstr(sp.expand(sp.expand_trig(expr)))}
    return sorted(forms)


@pytest.mark.parametrize("target", list(TARGETS))
def test_correct_answers_in_every_form_are_accepted(client: TestClient, target: str) -> None:
    for answer in _forms(TARGETS[target]):
        body = check(client, target, answer)
        assert body["correct"] is True, f"{target}: {answer!r} refused: {body['feedback']}"


def _leaks(feedback: str, expected: sp.Expr) -> bool:
    texts = set(_forms(expected))
    return any(len(t) > 3 and t in feedback for t in texts)


@pytest.mark.parametrize("target", NONZERO)
def test_wrong_sign(client: TestClient, target: str) -> None:
    expected = TARGETS[target]
    body = check(client, target, sp.sstr(-expected))
    assert body["correct"] is False
    assert "sign" in body["feedback"].lower(), body["feedback"]
    assert not _leaks(body["feedback"], expected)


@pytest.mark.parametrize("target", NONZERO)
def test_factor_two(client: TestClient, target: str) -> None:
    expected = TARGETS[target]
    body = check(client, target, sp.sstr(2 * expected))
    assert body["correct"] is False
    assert "factor" in body["feedback"].lower(), body["feedback"]
    assert not _leaks(body["feedback"], expected)


MULTI_TERM = [t for t in NONZERO if len(sp.Add.make_args(sp.expand(TARGETS[t]))) >= 3]


@pytest.mark.parametrize("target", MULTI_TERM)
def test_missing_term(client: TestClient, target: str) -> None:
    expected = TARGETS[target]
    terms = sp.Add.make_args(sp.expand(expected))
    # drop the term with a trig function (or the last one) — a typical slip
    drop = next((t for t in terms if t.has(sp.sin, sp.cos)), terms[-1])
    body = check(client, target, sp.sstr(sp.Add(*[t for t in terms if t != drop])))
    assert body["correct"] is False
    assert "missing" in body["feedback"].lower(), body["feedback"]
    assert not _leaks(body["feedback"], expected)
    assert sp.sstr(drop) not in body["feedback"]


def test_extra_term(client: TestClient) -> None:
    body = check(client, "mass_matrix:2,2", "I2 + m2*lc2**2 + m2*l1*lc2*cos(q2)")
    assert body["correct"] is False
    assert "term" in body["feedback"].lower()
    assert "cos(q2)" not in body["feedback"] or "l1*lc2" not in body["feedback"]


def test_agreement_at_a_few_points_is_not_enough(client: TestClient) -> None:
    """M22 = I2 + m2 lc2²: ``... + 0*q2`` is right; ``... *cos(q2)**2`` agrees only where cos²q2 = 1."""
    assert check(client, "mass_matrix:2,2", "I2 + m2*lc2**2 + 0*q2")["correct"] is True
    for wrong in ("I2 + m2*lc2**2*cos(q2)**2", "I2 + m2*lc2**2*cos(2*pi*q2/(2*pi))**2", "I2 + m2*lc2**2 + sin(q2)**2*m2*l1"):
        body = check(client, "mass_matrix:2,2", wrong)
        assert body["correct"] is False, wrong
        assert "I2 + m2*lc2**2" not in body["feedback"] and "I2 + lc2**2*m2" not in body["feedback"]
    # M11 with cos(q2) replaced by cos(q2)**2: equal at q2 = 0 and q2 = π only
    m11 = sp.sstr(S["M"][0, 0]).replace("cos(q2)", "cos(q2)**2")
    assert check(client, "mass_matrix:1,1", m11)["correct"] is False
    # sin²q2 + cos²q2 = 1 is an identity, so this is right
    assert check(client, "mass_matrix:2,2", "(I2 + m2*lc2**2)*(sin(q2)**2 + cos(q2)**2)")["correct"] is True


def test_zero_targets(client: TestClient) -> None:
    assert check(client, "christoffel:1,1,1", "0")["correct"] is True
    assert check(client, "coriolis_matrix:2,2", "0")["correct"] is True
    body = check(client, "coriolis_matrix:2,2", "m2*l1*lc2*sin(q2)*q2_dot")
    assert body["correct"] is False
    body = check(client, "coriolis_matrix:1,1", "0")
    assert body["correct"] is False


def test_other_models(client: TestClient) -> None:
    m, l, g = R("m"), R("l"), R("g")
    assert check(client, "equation:1", "m*l**2*theta_ddot + m*g*l*sin(theta)", "pendulum")["correct"] is True
    assert check(client, "equation:1", "m*x_ddot + b*x_dot + k*x", "mass_spring_damper")["correct"] is True
    assert check(client, "equation:1", "m*x_ddot + k*x", "mass_spring_damper")["correct"] is False
    (_x, th), (_xd, thd), (xdd, thdd) = plain_symbols(["x", "theta"])
    mc, mp, lp, Ip = R("mc"), R("mp"), R("lp"), R("Ip")
    e1 = (mc + mp) * xdd - mp * lp * sp.cos(th) * thdd + mp * lp * sp.sin(th) * thd**2
    e2 = (Ip + mp * lp**2) * thdd - mp * lp * sp.cos(th) * xdd - mp * g * lp * sp.sin(th)
    assert check(client, "equation:1", sp.sstr(e1), "cart_pole")["correct"] is True
    assert check(client, "equation:2", sp.sstr(e2), "cart_pole")["correct"] is True
    assert check(client, "mass_matrix:1,2", "-mp*lp*cos(theta)", "cart_pole")["correct"] is True
    _ = (m, l)


def test_feedback_names_coordinates_and_multipliers_as_such(client: TestClient) -> None:
    """The x equation of the Cartesian pendulum is m ẍ − 2λx: flipping the rod term is a sign
    error on a term with the coordinate x and the multiplier λ (not "parameters")."""
    assert check(client, "equation:1", "m*x_ddot - 2*lam*x", "pendulum_xy")["correct"] is True
    out = check(client, "equation:1", "m*x_ddot + 2*lam*x", "pendulum_xy")
    assert out["kind"] == "sign" and "the coordinate x and the multiplier lam" in out["feedback"]
    assert "2*lam*x" not in out["feedback"]
    out = check(client, "equation:2", "m*y_ddot - 2*lam*y", "pendulum_xy")  # gravity m*g missing
    assert out["kind"] == "missing_terms" and "the parameters g, m" in out["feedback"]


def test_custom_model(client: TestClient) -> None:
    model = {"name": "spring_pendulum", "coordinates": ["theta"], "parameters": {"m": 1.0, "l": 1.0, "g": 9.81, "k": 2.0},
             "bodies": [{"name": "bob", "mass": "m", "com": ["l*sin(theta)", "-l*cos(theta)", "0"]}],
             "gravity": ["0", "-g", "0"], "potential": "k*theta**2/2", "inputs": ["tau"]}
    assert check(client, "gravity:1", "m*g*l*sin(theta) + k*theta", model)["correct"] is True
    assert check(client, "gravity:1", "m*g*l*sin(theta)", model)["correct"] is False


@pytest.mark.parametrize(
    "target",
    ["nonsense", "mass_matrix:1", "mass_matrix:3,1", "mass_matrix:0,1", "mass_matrix:1,2,3", "gravity", "gravity:3",
     "kinetic_energy:1", "christoffel:1,2", "equation:x", "equation:-1", "", "partial_q:1.5"],
)
def test_bad_targets_are_422(client: TestClient, target: str) -> None:
    r = client.post("/api/check", json={"model": "two_link_arm", "target": target, "answer": "0"})
    assert r.status_code == 422, (target, r.text)
    detail = r.json()["detail"]
    assert detail["error"] == "bad_shape" and detail["message"]


@pytest.mark.parametrize(
    ("answer", "code"),
    [("m2*(", "parse_error"), ("q1(t)", "parse_error"), ("Derivative(q1, t)", "parse_error"),
     ("__import__('os').system('true')", "parse_error"), ("zz*q1", "unknown_symbol"), ("", "parse_error")],
)
def test_bad_answers_are_422(client: TestClient, answer: str, code: str) -> None:
    r = client.post("/api/check", json={"model": "two_link_arm", "target": "mass_matrix:1,1", "answer": answer})
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert detail["error"] == code, detail
    assert detail["where"] == "answer"


def test_unknown_model_is_404(client: TestClient) -> None:
    r = client.post("/api/check", json={"model": "nope", "target": "mass_matrix:1,1", "answer": "0"})
    assert r.status_code == 404 and r.json()["detail"]["error"] == "unknown_model"


@pytest.mark.parametrize("answer", ["I2 + m2*lc2**2 + 10**-20", "I2 + m2*lc2**2 + q2/10**25", "I2 + m2*lc2**2*(1 + 10**-19)"])
def test_tiny_differences_are_not_identities(client: TestClient, answer: str) -> None:
    assert check(client, "mass_matrix:2,2", answer)["correct"] is False


def test_an_answer_is_compared_in_the_basis_its_model_was_derived_in(monkeypatch: pytest.MonkeyPatch) -> None:
    """A derivation made in the polynomial basis (a spatial arm's) is checked in that basis, not
    in the default one that applies outside a derivation."""
    import dataclasses

    from lagrangelab.core.model.builtin import load_builtin
    from lagrangelab.core.symbolic import check, simplify
    from lagrangelab.core.symbolic.derivation import derive_equations

    d = derive_equations(load_builtin("pendulum"))
    seen: list[str] = []
    real = check.is_zero
    monkeypatch.setattr(check, "is_zero", lambda e: seen.append(simplify._BASIS.get()) or real(e))
    for basis in ("fourier", "polynomial"):
        seen.clear()
        d_in = dataclasses.replace(d, trig_basis=basis)
        assert check.check_answer(d_in, "mass_matrix:1,1", "0").correct is False
        assert seen and set(seen) == {basis}
    assert simplify._BASIS.get() == "fourier"  # restored after the check
