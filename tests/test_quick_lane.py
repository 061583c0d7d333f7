"""A plain short simulation or inverse dynamics is answered before the router (api/quick_lane.py)
with what the route answers.

The reference is the route itself: an app whose ``get_service`` is overridden never takes the
lane, so the same requests sent to it and to a plain app (one service shared) must give the same
status, the same headers (but the date) and the same bytes; the lane must have answered the
quick ones (counted) and none of the others, and every refusal is the route's own.
"""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from lagrangelab.api import quick_calls, quick_lane
from lagrangelab.api.app import create_app
from lagrangelab.api.deps import get_service
from lagrangelab.app.config import Settings

PLAIN = {"model": "pendulum", "q0": [0.5], "qdot0": [0.0], "t_final": 5.0, "dt": 0.01, "integrator": "rk4", "samples": 800}
INVERSE = {"model": "pendulum", "trajectory": ["0.8*sin(2*t)"], "t_final": 5.0, "dt": 0.01, "samples": 800, "round_trip": True}


@pytest.fixture(scope="module")
def pair(service):
    # a plain inverse dynamics comes from the lane when its last run took at most
    # QUICK_CALL_S of CPU; these tests are about the lane's answer, not the box's speed (a loaded
    # or slow machine can take more than 5 ms for the 2 s run), so any recorded run counts as quick
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(quick_calls, "QUICK_CALL_S", 10.0)
        yield from _pair(service)


def _pair(service):
    lane = create_app(Settings(workers=0), service=service)
    route = create_app(Settings(workers=0), service=service)

    async def same_service():
        return service

    route.dependency_overrides[get_service] = same_service
    with TestClient(lane) as a, TestClient(route) as b:
        for _ in range(3):  # the kernel and the loop built, the short runs' rent paid, a run timed
            assert a.post("/api/simulate", json=PLAIN).status_code == 200
            assert a.post("/api/inverse-dynamics", json=INVERSE).status_code == 200
        yield a, b


@pytest.fixture
def lane_calls(monkeypatch):
    calls = []

    def counting(run):
        def counted(service, payload):
            calls.append(payload)
            return run(service, payload)
        return counted

    for name in ("_run_simulation", "_run_inverse"):
        monkeypatch.setattr(quick_lane, name, counting(getattr(quick_lane, name)))
    return calls


def _same(a, b, path: str = "/api/simulate", **request) -> None:
    ra, rb = a.post(path, **request), b.post(path, **request)
    assert ra.status_code == rb.status_code
    assert ra.content == rb.content
    assert {k: v for k, v in ra.headers.items() if k != "date"} == {k: v for k, v in rb.headers.items() if k != "date"}


@pytest.mark.parametrize("accept", ["gzip", "identity"])
@pytest.mark.parametrize("body", [PLAIN, PLAIN | {"q0": [1.2], "samples": 11}, PLAIN | {"q0": [-0.3], "t_final": 2.0}])
def test_a_quick_simulation_comes_from_the_lane_as_the_route_answers_it(pair, lane_calls, body, accept) -> None:
    a, b = pair
    a.post("/api/simulate", json=body)  # (its numerics and loop in memory)
    lane_calls.clear()
    _same(a, b, json=body, headers={"Accept-Encoding": accept})
    assert len(lane_calls) == 1


@pytest.mark.parametrize("request_", [
    {"json": PLAIN | {"q0": [0.5, 0.1]}},  # a plain run the lane tries and the route refuses
    {"content": b'{"model": "pendulum", "q0": [1e400], "qdot0": [0], "t_final": 5, "dt": 0.01}',
     "headers": {"Content-Type": "application/json"}},  # (not finite)
    {"json": PLAIN | {"dt": 0.003}},  # t_final / dt not whole
    {"json": PLAIN | {"integrator": "euler9"}},
    {"json": PLAIN | {"model": "no_such_model"}},
    {"content": b"{not json", "headers": {"Content-Type": "application/json"}},
    {"content": b"[1, 2]", "headers": {"Content-Type": "application/json"}},
    {"json": PLAIN | {"params": {"m": 2.0}}},  # not plain: the route (a thread)
    {"json": PLAIN | {"format": "csv"}},
    # quick once its compiled loop is loaded (a disk cache, a background compile), else a thread
    {"json": {"model": "two_link_arm", "q0": [0.4, -0.3], "qdot0": [0.1, 0.0], "t_final": 2.0, "dt": 0.001, "samples": 201}},
])
def test_anything_else_is_the_routes_own_answer(pair, request_) -> None:
    a, b = pair
    _same(a, b, **request_)


@pytest.mark.parametrize("body", [INVERSE, INVERSE | {"round_trip": False, "samples": 11}])
def test_a_quick_inverse_dynamics_comes_from_the_lane_as_the_route_answers_it(pair, lane_calls, body) -> None:
    a, b = pair
    a.post("/api/inverse-dynamics", json=body)  # (its last run timed)
    lane_calls.clear()
    _same(a, b, "/api/inverse-dynamics", json=body, headers={"Accept-Encoding": "gzip"})
    assert len(lane_calls) == 1


@pytest.mark.parametrize("request_", [
    {"json": INVERSE | {"trajectory": ["0.8*sin(2*t)", "t"]}},  # plain, refused by the route
    {"json": INVERSE | {"trajectory": ["sin(2*t"]}},
    {"json": INVERSE | {"dt": 0.003}},
    {"content": json.dumps(INVERSE).encode(), "headers": {"Content-Type": "text/plain"}},  # JSON only as JSON
    {"content": b"", "headers": {"Content-Type": "application/json"}},
    {"json": INVERSE | {"feedback": [10, 1]}},  # not plain
])
def test_any_other_inverse_dynamics_is_the_routes_own_answer(pair, request_) -> None:
    a, b = pair
    _same(a, b, "/api/inverse-dynamics", **request_)


def test_the_lane_keeps_the_apps_limits_and_headers(pair) -> None:
    a, _ = pair
    r = a.post("/api/simulate", json=PLAIN, headers={"Accept-Encoding": "gzip"})
    assert r.headers["content-encoding"] == "gzip" and "default-src 'self'" in r.headers["content-security-policy"]
    big = a.post("/api/simulate", content=b'{"pad": "' + b"x" * 1_100_000 + b'"}', headers={"Content-Type": "application/json"})
    assert big.status_code == 422 and big.json()["detail"]["error"] == "too_large"
