"""POST /api/simulate and POST /api/inverse-dynamics over HTTP (the contract's shapes and errors)."""

from __future__ import annotations

import math

import numpy as np
import pytest

BASE = {"model": "pendulum", "q0": [1.0], "qdot0": [0.0], "t_final": 1.0, "dt": 0.01}


def _error(r, status: int = 422) -> dict:
    assert r.status_code == status, r.text
    detail = r.json()["detail"]
    assert set(detail) == {"error", "message", "where"}
    assert detail["message"]
    return detail


def test_simulate_json(client):
    r = client.post("/api/simulate", json=BASE | {"inputs": ["-0.5*theta_dot"], "integrator": "dop853"})
    assert r.status_code == 200, r.text
    body = r.json()
    assert set(body) == {"t", "q", "qdot", "inputs", "energy"}
    assert len(body["t"]) == 101 and body["t"][-1] == pytest.approx(1.0)
    assert np.array(body["q"]).shape == (101, 1) and np.array(body["inputs"]).shape == (101, 1)
    assert body["inputs"][10][0] == pytest.approx(-0.5 * body["qdot"][10][0])
    # damped: the energy decreases
    assert body["energy"][-1] < body["energy"][0]


def test_simulate_samples_and_params(client):
    r = client.post("/api/simulate", json=BASE | {"samples": 5, "params": {"l": 2.0}})
    body = r.json()
    assert body["t"] == [0.0, 0.25, 0.5, 0.75, 1.0]
    # V = -m g l cos(theta) with l = 2
    assert body["energy"][0] == pytest.approx(-9.81 * 2.0 * math.cos(1.0))


def test_simulate_batch(client):
    r = client.post("/api/simulate", json=BASE | {"q0": [[1.0], [0.5]], "qdot0": [[0.0], [0.1]], "samples": 3})
    body = r.json()
    assert np.array(body["q"]).shape == (2, 3, 1) and np.array(body["t"]).shape == (2, 3)
    single = client.post("/api/simulate", json=BASE | {"q0": [0.5], "qdot0": [0.1], "samples": 3}).json()
    assert body["q"][1] == single["q"]


def test_simulate_constrained_returns_multipliers(client):
    model = {
        "name": "cartesian_pendulum", "title": "Cartesian pendulum", "coordinates": ["x", "y"],
        "parameters": {"m": 1.0, "l": 1.0, "g": 9.81},
        "bodies": [{"name": "bob", "mass": "m", "com": ["x", "y", "0"]}],
        "gravity": ["0", "-g", "0"], "constraints": [{"holonomic": "x**2 + y**2 - l**2"}],
    }
    r = client.post("/api/simulate", json={"model": model, "q0": [0.0, -1.0], "qdot0": [0.0, 0.0], "t_final": 0.1, "dt": 0.01})
    body = r.json()
    assert r.status_code == 200, r.text
    # hanging at rest: tension m g, 2 λ l = -T
    assert np.allclose(np.array(body["multipliers"])[:, 0], -9.81 / 2)


def test_simulate_csv_download(client):
    r = client.post("/api/simulate", json=BASE | {"format": "csv", "samples": 3})
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/csv")
    assert r.headers["content-disposition"] == 'attachment; filename="pendulum_simulation.csv"'
    lines = r.text.strip().splitlines()
    assert lines[0] == "t,theta,theta_dot,energy,tau" and len(lines) == 4
    assert float(lines[3].split(",")[0]) == pytest.approx(1.0)


@pytest.mark.parametrize("change, code, where", [
    ({"dt": 0.3}, "bad_shape", "dt"),
    ({"dt": -0.1}, "bad_shape", "dt"),
    ({"t_final": 0}, "bad_shape", "t_final"),
    ({"t_final": 1000.0, "dt": 0.001}, "too_large", "dt"),
    ({"integrator": "rk45"}, "bad_shape", "integrator"),
    ({"inputs": ["1", "2"]}, "bad_shape", "inputs"),
    ({"inputs": ["open('x')"]}, "parse_error", "inputs[0]"),
    ({"inputs": ["theta_ddot"]}, "unknown_symbol", "inputs[0]"),
    ({"q0": [1.0, 2.0]}, "bad_shape", "q0"),
    ({"samples": 1}, "bad_shape", "samples"),
    ({"params": {"m": -1}}, "bad_parameter", "params.m"),
    ({"colour": "red"}, "bad_shape", "colour"),
    ({"inputs": ["1/(1 - t)"], "t_final": 2.0, "dt": 0.25}, "diverged", ""),
])
def test_simulate_errors(client, change, code, where):
    body = BASE | change
    detail = _error(client.post("/api/simulate", json=body))
    assert detail["error"] == code and detail["where"] == where
    if code == "diverged":
        assert "t = 1 s" in detail["message"]


def test_simulate_missing_field_and_bad_json(client):
    body = dict(BASE)
    del body["q0"]
    assert _error(client.post("/api/simulate", json=body))["where"] == "q0"
    bad = client.post("/api/simulate", content=b"{not json", headers={"content-type": "application/json"})
    assert _error(bad)["error"] == "parse_error"
    assert _error(client.post("/api/simulate", json=BASE | {"model": "no_such_model"}), 404)["error"] == "unknown_model"


def test_simulate_singular_mass_matrix(client):
    model = {"name": "singular", "title": "M = x^2", "coordinates": ["x"], "parameters": {"k": 1.0},
             "kinetic_energy": "x**2*x_dot**2/2", "potential": "k*x**2/2"}
    detail = _error(client.post("/api/simulate", json={"model": model, "q0": [0.0], "qdot0": [1.0], "t_final": 1.0, "dt": 0.1}))
    assert detail["error"] == "singular_mass_matrix"


def test_inverse_dynamics_and_round_trip(client):
    body = {"model": "two_link_arm", "trajectory": ["sin(t)", "0.5*t"], "t_final": 1.0, "dt": 0.001,
            "round_trip": True, "samples": 5}
    r = client.post("/api/inverse-dynamics", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    assert set(out) == {"t", "q", "qdot", "qddot", "tau", "round_trip"}
    assert out["t"] == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert out["qddot"][0] == pytest.approx([0.0, 0.0])
    # at t = 0 the arm is horizontal at rest: tau = g(q) = ((m1 lc1 + m2 l1) g + m2 lc2 g, m2 lc2 g)
    assert out["tau"][0] == pytest.approx([(0.5 + 1.0) * 9.81 + 0.5 * 9.81, 0.5 * 9.81])
    assert out["round_trip"]["max_error"] < 1e-6


def test_inverse_dynamics_errors(client):
    base = {"model": "two_link_arm", "trajectory": ["sin(t)", "t"], "t_final": 1.0, "dt": 0.1}
    assert _error(client.post("/api/inverse-dynamics", json=base | {"trajectory": ["t"]}))["where"] == "trajectory"
    assert _error(client.post("/api/inverse-dynamics", json=base | {"trajectory": ["q1", "t"]}))["error"] == "unknown_symbol"
    assert _error(client.post("/api/inverse-dynamics", json=base | {"integrator": "euler"}))["where"] == "integrator"


def test_inverse_dynamics_reads_its_body_as_fastapi_did(client):
    """The route reads its body itself (to answer a short run on the event loop): a body that is
    not JSON, no object, not sent as JSON or empty is refused as when FastAPI read it."""
    def post(content: bytes, content_type: str | None = "application/json") -> dict:
        headers = {"content-type": content_type} if content_type else {}
        return _error(client.post("/api/inverse-dynamics", content=content, headers=headers))

    assert post(b"{not json")["error"] == "parse_error"
    assert post(b"[1, 2]") == post(b'{"model": "pendulum"}', "text/plain") == post(b'{"model": "pendulum"}', None) == {
        "error": "bad_shape", "message": "Input should be a valid dictionary or object to extract fields from", "where": ""}
    assert post(b"") == {"error": "bad_shape", "message": "'body' is required.", "where": ""}
    for content_type in ("application/json; charset=utf-8", "application/problem+json"):
        assert post(b'{"model": "pendulum"}', content_type)["where"] == "trajectory"


def test_inverse_dynamics_into_a_heavier_plant_with_and_without_feedback(client):
    body = {"model": "pendulum", "trajectory": ["0.8*sin(2*t)"], "t_final": 5.0, "dt": 0.005,
            "round_trip": True, "samples": 11, "plant_params": {"m": 1.5}}
    open_loop = client.post("/api/inverse-dynamics", json=body)
    assert open_loop.status_code == 200, open_loop.text
    rt = open_loop.json()["round_trip"]
    assert set(rt) == {"q", "qdot", "tau", "max_error"}
    assert rt["tau"] == open_loop.json()["tau"]
    closed = client.post("/api/inverse-dynamics", json=body | {"feedback": [60, 12]}).json()["round_trip"]
    assert rt["max_error"] > 0.1 and closed["max_error"] < rt["max_error"] / 5
    # the torque is computed with 'params' (here the nominal m = 1), not with the plant's values
    assert open_loop.json()["tau"] == client.post("/api/inverse-dynamics", json=body | {"plant_params": {"m": 3}}).json()["tau"]


def test_inverse_dynamics_plant_and_feedback_errors(client):
    base = {"model": "pendulum", "trajectory": ["sin(t)"], "t_final": 1.0, "dt": 0.1, "round_trip": True}
    assert _error(client.post("/api/inverse-dynamics", json=base | {"plant_params": {"mass": 2}}))["where"] == "plant_params.mass"
    assert _error(client.post("/api/inverse-dynamics", json=base | {"feedback": [1]}))["where"] == "feedback"
    assert _error(client.post("/api/inverse-dynamics", json=base | {"feedback": [-1, 0]}))["where"] == "feedback[0]"
    err = _error(client.post("/api/inverse-dynamics", json=base | {"round_trip": False, "feedback": [1, 1]}))
    assert err["where"] == "feedback" and "round_trip" in err["message"]


def test_simulate_csv_of_a_model_in_constrained_speeds(client):
    """The differential drive (speeds that remove its rolling constraints) downloads as CSV too."""
    body = {"model": "differential_drive", "q0": [0.1, 0.2, 0.3], "nu0": [0.5, 0.2], "t_final": 0.1, "dt": 0.01,
            "samples": 3, "format": "csv"}
    r = client.post("/api/simulate", json=body)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    lines = r.text.strip().splitlines()
    assert len(lines) == 4 and len({len(line.split(",")) for line in lines}) == 1


def test_inverse_dynamics_as_csv(client):
    body = {"model": "two_link_arm", "trajectory": ["sin(t)", "0.5*t"], "t_final": 1.0, "dt": 0.01, "samples": 5}
    as_json = client.post("/api/inverse-dynamics", json=body | {"round_trip": True, "feedback": [10, 2]}).json()
    r = client.post("/api/inverse-dynamics", json=body | {"round_trip": True, "feedback": [10, 2], "format": "csv"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert r.headers["content-disposition"] == 'attachment; filename="two_link_arm_inverse_dynamics.csv"'
    lines = r.text.strip().split("\n")
    assert lines[0] == ("t,q1,q2,q1_dot,q2_dot,q1_ddot,q2_ddot,tau_q1,tau_q2,"
                        "q1_replay,q2_replay,q1_dot_replay,q2_dot_replay,tau_q1_applied,tau_q2_applied")
    assert len(lines) == 6
    row = [float(x) for x in lines[3].split(",")]
    assert row[0] == as_json["t"][2] and row[7:9] == as_json["tau"][2]
    assert row[9:11] == as_json["round_trip"]["q"][2] and row[13:15] == as_json["round_trip"]["tau"][2]
    plain = client.post("/api/inverse-dynamics", json=body | {"format": "csv"}).text.split("\n")[0]
    assert plain == "t,q1,q2,q1_dot,q2_dot,q1_ddot,q2_ddot,tau_q1,tau_q2"


def test_the_documented_examples_run(client):
    """The request examples shown on /docs are valid requests that answer 200."""
    schema = client.get("/openapi.json").json()
    for path in ("/api/simulate", "/api/inverse-dynamics"):
        body = schema["paths"][path]["post"]["requestBody"]["content"]["application/json"]["schema"]
        if "$ref" in body:
            body = schema["components"]["schemas"][body["$ref"].rsplit("/", 1)[-1]]
        examples = body["examples"]
        assert examples, path
        for example in examples:
            r = client.post(path, json=example)
            assert r.status_code == 200, (path, r.text)
