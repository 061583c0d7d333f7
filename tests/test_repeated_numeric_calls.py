"""A workbench repeats the same simulate and inverse dynamics: what does not change is found once.

* the constant mass matrix's positive-definiteness (``starts.check_constant_mass_matrix``) once
  per numeric model, i.e. per model and parameter values: counted by the ``eigvalsh`` calls;
* a trajectory's parse, derivatives and lambdified function once per text and parameter values
  (``trajectories.trajectory_of``): counted by the ``lambdify`` calls;
* the answers are the bytes an uncached call gives, and a bad trajectory is refused with the
  same 4xx answer every time (never kept as good).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from lagrangelab.core.lru import LRU
from lagrangelab.core.numeric import trajectories

PENDULUM_BODY = {"t_final": 2.0, "dt": 0.01, "integrator": "rk4", "samples": 50}
INVERSE = {"model": "two_link_arm", "trajectory": ["0.5*sin(2*t)", "0.3*cos(t)"], "t_final": 1.0, "dt": 0.01,
           "samples": 11, "round_trip": True}


@pytest.fixture
def pendulum_json(client):
    return client.get("/api/models/pendulum").raise_for_status().json()


def _counting(monkeypatch, module, name):
    calls = []
    real = getattr(module, name)

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)
    return calls


def _uncached(client, path, body):
    """The answer with every cache of this change emptied first: what the call gave before it."""
    trajectories._CACHE.clear()
    num = client.app.state.service.numeric(body["model"], body.get("params"))
    num.facts.clear()
    return client.post(path, json=body)


def test_repeated_simulation_checks_the_constant_mass_matrix_once(client, pendulum_json, monkeypatch):
    body = {"model": pendulum_json, "q0": [0.5], "qdot0": [0.0], **PENDULUM_BODY}
    first = _uncached(client, "/api/simulate", body)
    assert first.status_code == 200, first.text
    eig = _counting(monkeypatch, np.linalg, "eigvalsh")
    again = [client.post("/api/simulate", json=body) for _ in range(4)]
    assert eig == []  # the pendulum's M = m l² is constant: found positive once, at the first run
    assert all(r.content == first.content for r in again)
    heavier = body | {"params": {"m": 2.0}}
    client.app.state.service.numeric(body["model"], heavier["params"]).facts.clear()  # an earlier test may have run it
    for _ in range(3):
        assert client.post("/api/simulate", json=heavier).status_code == 200
    assert len(eig) == 1  # other parameter values: another numeric model, checked once


def test_a_singular_constant_mass_matrix_is_refused_every_time(client, monkeypatch):
    model = {"name": "spring", "title": "M = a", "coordinates": ["x"], "parameters": {"a": 1.0, "k": 1.0},
             "kinetic_energy": "a*x_dot**2/2", "potential": "k*x**2/2"}
    body = {"model": model, "q0": [0.1], "qdot0": [0.0], "t_final": 1.0, "dt": 0.1, "params": {"a": 0.0}}
    eig = _counting(monkeypatch, np.linalg, "eigvalsh")
    answers = [client.post("/api/simulate", json=body) for _ in range(3)]
    assert answers[0].status_code == 422, answers[0].text
    assert answers[0].json()["detail"]["error"] == "singular_mass_matrix"
    assert all(r.status_code == 422 and r.content == answers[0].content for r in answers)
    assert len(eig) == 1
    assert client.post("/api/simulate", json=body | {"params": {"a": 2.0}}).status_code == 200


def test_repeated_inverse_dynamics_lambdifies_its_trajectory_once(client, monkeypatch):
    before = _uncached(client, "/api/inverse-dynamics", INVERSE)
    assert before.status_code == 200, before.text
    lam = _counting(monkeypatch, sp, "lambdify")
    again = [client.post("/api/inverse-dynamics", json=INVERSE) for _ in range(4)]
    assert lam == []
    assert all(r.content == before.content for r in again)
    # a slider of the plant or the gains: the same trajectory text, nothing parsed or compiled again
    for gains in ([5.0, 1.0], [8.0, 2.0], [5.0, 1.0]):
        assert client.post("/api/inverse-dynamics", json=INVERSE | {"feedback": gains}).status_code == 200
    for mass in (1.5, 2.0):
        assert client.post("/api/inverse-dynamics", json=INVERSE | {"plant_params": {"m2": mass}}).status_code == 200
    gains_compiled = len(lam)
    assert client.post("/api/inverse-dynamics", json=INVERSE | {"feedback": [8.0, 2.0]}).status_code == 200
    assert len(lam) == gains_compiled
    # the cached answers with gains are the uncached ones too
    with_gains = INVERSE | {"feedback": [8.0, 2.0]}
    assert client.post("/api/inverse-dynamics", json=with_gains).content == _uncached(client, "/api/inverse-dynamics", with_gains).content


def test_new_parameter_values_parse_the_trajectory_at_those_values(client):
    """The trajectory holds the parameters' values (q* = l1 sin t): another value is another entry."""
    body = INVERSE | {"trajectory": ["l1*sin(t)", "0*t"], "round_trip": False}
    short = client.post("/api/inverse-dynamics", json=body).json()
    long = client.post("/api/inverse-dynamics", json=body | {"params": {"l1": 2.0}}).json()
    t = np.array(short["t"])
    assert np.allclose(np.array(short["q"])[:, 0], np.sin(t)) and np.allclose(np.array(long["q"])[:, 0], 2.0 * np.sin(t))
    assert client.post("/api/inverse-dynamics", json=body).json() == short


@pytest.mark.parametrize("trajectory, where", [
    (["0.5*sin(2*t", "t"], "trajectory[0]"),     # does not parse
    (["q1", "t"], "trajectory[0]"),              # an unknown symbol
    (["t", "1/t"], "trajectory[1]"),             # parses, but is not finite at t = 0
])
def test_a_bad_trajectory_is_refused_the_same_way_every_time(client, trajectory, where):
    body = INVERSE | {"trajectory": trajectory}
    trajectories._CACHE.clear()
    answers = [client.post("/api/inverse-dynamics", json=body) for _ in range(3)]
    assert answers[0].status_code // 100 == 4, answers[0].text
    assert answers[0].json()["detail"]["where"] == where
    assert all(r.status_code == answers[0].status_code and r.content == answers[0].content for r in answers)
    good = client.post("/api/inverse-dynamics", json=INVERSE)
    assert good.status_code == 200
    assert [r.content for r in (client.post("/api/inverse-dynamics", json=body) for _ in range(2))] == [answers[0].content] * 2


def test_the_trajectory_cache_is_bounded(client, monkeypatch):
    monkeypatch.setattr(trajectories, "_CACHE", LRU(4))
    for k in range(10):
        body = INVERSE | {"trajectory": [f"{k}*sin(t)/10", "0*t"], "round_trip": False}
        assert client.post("/api/inverse-dynamics", json=body).status_code == 200
    assert len(trajectories._CACHE) == 4


def test_a_long_trajectory_is_built_every_time_not_kept(client, monkeypatch):
    monkeypatch.setattr(trajectories, "_CACHE", LRU(4))
    long = " + ".join(f"0.00123456789012345{k}*sin(1.23456789012345{k}*t)" for k in range(trajectories.TRAJECTORY_CACHE_CHARS // 40))
    assert len(long) > trajectories.TRAJECTORY_CACHE_CHARS
    body = INVERSE | {"trajectory": [long, "0*t"], "round_trip": False}
    answers = [client.post("/api/inverse-dynamics", json=body) for _ in range(2)]
    assert answers[0].status_code == 200, answers[0].text
    assert answers[1].content == answers[0].content and len(trajectories._CACHE) == 0
