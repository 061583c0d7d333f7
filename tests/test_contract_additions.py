"""The contract's own examples of issue 21's additions, posted to a real app.

``docs/contract.md`` ("Additions made by this project") writes each example as a line
"Example (`POST /api/…`; answers 200 with `a`, `b.c`)" followed by a JSON request, and after it
optionally a table "the example above with | code | where" of requests that change the
example's top-level fields (``null``: left out) and the error each answers. This module reads
them from the file, so the contract and the server cannot drift apart: every example must answer
as written, every documented field must be in the answer and every error row must answer its
code and ``where``. The outcomes are then checked against references worked out by hand (the
mobile robot's momentum, the two-link arm's gravity vector, q̇ᵀC q̇ = ½ q̇ᵀṀ q̇, the
identification's true parameters), never against the server itself.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lagrangelab.core.errors import ERROR_CODES

CONTRACT = Path(__file__).resolve().parents[1] / "docs" / "contract.md"
HEADER = re.compile(r"Example \(`(POST|GET) ([^`]+)`; answers (\d{3}) with (.*?)\):", re.S)
FENCE = re.compile(r"```json\n(.*?)\n```", re.S)
ROW = re.compile(r"^\| `(.+)` \| `([a-z_]+)` \| `([^`]*)` \|$")
NOT_FOUND = {"unknown_model", "unknown_lesson"}


@dataclass
class Example:
    method: str
    path: str
    status: int
    fields: list[str]
    body: dict[str, Any]
    line: int
    errors: list[tuple[dict[str, Any], str, str]] = field(default_factory=list)

    @property
    def id(self) -> str:
        return f"{self.path}@{self.line}"


def read_examples(text: str) -> list[Example]:
    """Every example of the contract, with the error rows of the table that follows it."""
    out = []
    for m in HEADER.finditer(text):
        fence = FENCE.search(text, m.end())
        assert fence is not None, f"no JSON block after the example at line {text.count(chr(10), 0, m.start()) + 1}"
        between = text[m.end():fence.start()]
        assert "Example (" not in between, f"the example at {m.group(2)} has no JSON block of its own"
        ex = Example(m.group(1), m.group(2), int(m.group(3)), re.findall(r"`([^`]+)`", m.group(4)),
                     json.loads(fence.group(1)), text.count("\n", 0, m.start()) + 1)
        rest = text[fence.end():].lstrip("\n").split("\n")
        if rest and rest[0].startswith("| the example above with |"):
            for line in rest[2:]:
                if not line.startswith("|"):
                    break
                row = ROW.match(line)
                assert row is not None, f"an error row the test cannot read: {line}"
                ex.errors.append((json.loads(row.group(1)), row.group(2), row.group(3)))
        out.append(ex)
    return out


EXAMPLES = read_examples(CONTRACT.read_text(encoding="utf-8"))
ERROR_ROWS = [(ex, patch, code, where) for ex in EXAMPLES for patch, code, where in ex.errors]


def changed(body: dict[str, Any], patch: dict[str, Any]) -> dict[str, Any]:
    """The example with the row's top-level fields replaced; ``None`` leaves a field out."""
    return {k: v for k, v in (body | patch).items() if v is not None}


def lookup(answer: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        assert isinstance(answer, dict) and part in answer, f"'{dotted}' is not in the answer ({part} missing)"
        answer = answer[part]
    return answer


def find(path: str, **where: Any) -> Example:
    """The one example of ``path`` whose body has the given top-level values (by key: a
    predicate of the value)."""
    hits = [ex for ex in EXAMPLES if ex.path == path and all(pred(ex.body.get(k)) for k, pred in where.items())]
    assert len(hits) == 1, f"{len(hits)} examples of {path} match {list(where)}"
    return hits[0]


def post(client: Any, ex: Example, body: dict[str, Any] | None = None) -> Any:
    r = client.request(ex.method, ex.path, json=ex.body if body is None else body)
    return r


def kind(name: str) -> Any:
    return lambda c: isinstance(c, dict) and c.get("kind") == name


# ---- the examples are there --------------------------------------------------------------------

def test_every_addition_has_examples() -> None:
    """Each addition of issue 21's engine part is shown by at least one example, with errors."""
    paths = {ex.path for ex in EXAMPLES}
    assert {"/api/simulate", "/api/lqr", "/api/derive/newton-euler", "/api/identify", "/api/identify/excite",
            "/api/check"} <= paths
    simulate = [ex for ex in EXAMPLES if ex.path == "/api/simulate"]
    kinds = {ex.body["controller"]["kind"] for ex in simulate if "controller" in ex.body}
    assert kinds >= {"pd_gravity", "computed_torque", "expression", "lqr", "switch"}
    assert any("controller_params" in ex.body for ex in simulate) and any("quantities" in ex.body for ex in simulate)
    assert any(ex.body.get("target", "").startswith("body_frame_momentum:") for ex in EXAMPLES)
    assert len(ERROR_ROWS) >= 60


def test_documented_codes_are_the_engines() -> None:
    """Every code a table names is one of the contract's error codes."""
    assert {code for *_, code, _ in ERROR_ROWS} <= set(ERROR_CODES)


# ---- each example, as written ------------------------------------------------------------------

@pytest.mark.parametrize("ex", EXAMPLES, ids=lambda ex: ex.id)
def test_example_answers_as_documented(client: Any, ex: Example) -> None:
    r = post(client, ex)
    assert r.status_code == ex.status, r.text
    answer = r.json()
    for name in ex.fields:
        lookup(answer, name)


@pytest.mark.parametrize("ex,patch,code,where", ERROR_ROWS,
                         ids=[f"{ex.id}:{code}:{where}:{i}" for i, (ex, _, code, where) in enumerate(ERROR_ROWS)])
def test_error_row_answers_its_code(client: Any, ex: Example, patch: dict[str, Any], code: str, where: str) -> None:
    r = post(client, ex, changed(ex.body, patch))
    assert r.status_code == (404 if code in NOT_FOUND else 422), r.text
    detail = r.json()["detail"]
    assert (detail["error"], detail["where"]) == (code, where), detail
    assert detail["message"]


# ---- what the examples compute, against references worked out by hand ----------------------------

def test_body_frame_momentum_is_dl_du(client: Any) -> None:
    """L(u, v, r) = ½ m ((u − y_bc r)² + (v + x_bc r)²) + ½ I_z r², so ∂L/∂u = m (u − y_bc r):
    the documented answer is right, and the other two momenta are too."""
    ex = find("/api/check", target=lambda t: t == "body_frame_momentum:1")
    assert post(client, ex).json()["correct"] is True
    for target, answer in (("body_frame_momentum:2", "m*(v + x_bc*r)"),
                           ("body_frame_momentum:3", "m*(x_bc*(v + x_bc*r) - y_bc*(u - y_bc*r)) + I_z*r")):
        body = ex.body | {"target": target, "answer": answer}
        assert client.post("/api/check", json=body).json()["correct"] is True
    assert client.post("/api/check", json=ex.body | {"answer": "m*u"}).json()["correct"] is False


def test_pd_gravity_torque_at_the_start(client: Any) -> None:
    """τ(0) = K_p (q_d − q0) + g(q0), with the two-link arm's g by hand:
    g1 = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2), g2 = m2 lc2 g cos(q1 + q2)."""
    ex = find("/api/simulate", controller=kind("pd_gravity"), quantities=lambda v: v is None)
    out = post(client, ex).json()
    q1, q2, g = 0.3, 0.2, 9.81
    g1 = (1.0 * 0.5 + 1.0 * 1.0) * g * math.cos(q1) + 1.0 * 0.5 * g * math.cos(q1 + q2)
    g2 = 1.0 * 0.5 * g * math.cos(q1 + q2)
    assert out["tau"][0] == pytest.approx([30 * (0.5 - q1) + g1, 30 * (0.0 - q2) + g2], rel=1e-12)
    assert np.allclose(np.array(out["reference"]) - np.array(out["q"]), out["error"])


def test_model_error_shows_in_the_tracking(client: Any) -> None:
    """Computed torque tracks to rounding with the exact model; with the controller believing
    m2 = 1.2 (the plant has 1.0) the error is visible but bounded (docs/simulation.md: 0.030 rad)."""
    ex = find("/api/simulate", controller=kind("computed_torque"))
    wrong = np.abs(post(client, ex).json()["error"]).max()
    exact = np.abs(post(client, ex, changed(ex.body, {"controller_params": None})).json()["error"]).max()
    assert exact < 1e-6 < 1e-3 < wrong < 0.1


def test_expression_with_the_dynamics_names_settles(client: Any) -> None:
    """M (K_p e − K_d q̇) + h is computed torque to a set point: e ends near zero."""
    out = post(client, find("/api/simulate", controller=kind("expression"))).json()
    assert np.abs(out["error"][-1]).max() < 1e-4 and np.abs(out["error"][0]).max() == pytest.approx(0.5)


def test_switch_latches(client: Any) -> None:
    """The switch happens once q1 passes 0.4, and the run ends held near q1 = −0.5 (never back)."""
    out = post(client, find("/api/simulate", controller=kind("switch"))).json()
    assert out["switch_time"] is not None and 0 < out["switch_time"] < 6
    assert out["q"][-1][0] < 0 and out["reference"][-1][0] == pytest.approx(-0.5)


def test_quantities_show_the_power_identity(client: Any) -> None:
    """q̇ᵀC q̇ = ½ q̇ᵀṀ q̇ along every motion (not zero), and `energy` is the answer's energy;
    with format csv the quantities are columns under their names."""
    ex = find("/api/simulate", quantities=lambda v: isinstance(v, dict))
    out = post(client, ex).json()
    power, half = np.array(out["quantities"]["power"]), np.array(out["quantities"]["half_mdot"])
    assert power.shape == (21,) and np.abs(power).max() > 1e-3 and np.allclose(power, half, atol=1e-9)
    assert np.allclose(out["quantities"]["E"], out["energy"], atol=1e-9)
    csv = client.post("/api/simulate", json=ex.body | {"format": "csv"}).text.splitlines()
    assert csv[0].split(",")[-3:] == ["power", "half_mdot", "E"] and len(csv) == 22
    assert float(csv[-1].split(",")[-1]) == pytest.approx(out["quantities"]["E"][-1])


def test_lqr_gain_stabilises_the_cart_pole(client: Any) -> None:
    """The closed loop A − BK is stable; the controller example's K is that gain, rounded, and
    it brings the cart-pole back to rest at the origin."""
    out = post(client, find("/api/lqr")).json()
    assert max(re for re, _ in out["eigenvalues"]) < 0
    A, B, K = (np.array(out[k]) for k in ("A", "B", "K"))
    assert np.linalg.eigvals(A - B @ K).real.max() < 0
    ex = find("/api/simulate", controller=kind("lqr"))
    assert np.allclose(ex.body["controller"]["K"], K, atol=1e-4)
    run = post(client, ex).json()
    assert np.abs(run["q"][-1]).max() < 1e-3 and run["tau"] == run["inputs"]


def test_newton_euler_agrees_with_euler_lagrange(client: Any) -> None:
    out = post(client, find("/api/derive/newton-euler")).json()
    assert out["agrees"] is True and out["max_residual"] < 1e-9
    assert [e["lhs"] for e in out["tau"]] == ["tau_q1", "tau_q2"]
    ids = [s["id"] for s in out["steps"]]
    assert ids[0] == "ne_base" and ids[-2:] == ["ne_torques", "ne_check"]
    assert {"ne_out_link1", "ne_out_link2", "ne_in_link1", "ne_in_link2"} <= set(ids)


def test_identification_recovers_the_pendulum(client: Any) -> None:
    """The five documented samples were made with m l² = 1, m g l = 9.81, F_v = 0.1 (τ rounded to
    1e-3): the estimate is within rounding of them, and tau_predicted is Y Θ̂ beside τ."""
    ex = find("/api/identify")
    out = post(client, ex).json()
    assert out["columns"] == ["l**2*m", "g*l*m", "viscous_theta"]
    assert [out["theta"][c] for c in out["columns"]] == pytest.approx([1.0, 9.81, 0.1], abs=5e-3)
    predicted, tau = np.array(out["tau_predicted"]), np.array(ex.body["samples"]["tau"])
    assert predicted.shape == tau.shape and np.abs(predicted - tau).max() < 5e-3


def test_excitation_then_identification(client: Any) -> None:
    """The excitation's samples go to /api/identify as they are; every estimate lies within four
    standard errors of the excitation's true value, under the same names."""
    made = post(client, find("/api/identify/excite")).json()
    assert made["theta"] == pytest.approx({"l**2*m": 1.0, "g*l*m": 9.81, "viscous_theta": 0.1})
    fit = client.post("/api/identify", json={"model": "pendulum", "samples": made["samples"],
                                             "friction": {"viscous": True}}).json()
    for name, truth in made["theta"].items():
        assert abs(fit["theta"][name] - truth) < 4 * fit["std"][name] + 1e-12, name
