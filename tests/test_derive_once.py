"""The derive path does each piece of its work once, and a streamed derivation's first step comes first.

* Through a real server and its worker pool: a posted model is validated once, its derivation
  printed (serialized) once and pickled once, however it is asked for afterwards (the answer
  gzipped and not, streamed, an answer checked against it); the answers agree with each other.
  Counted by :attr:`ModelService.stats`, which every place that does that work increments.
* A streamed derivation (``?stream=true``) sends its first step while the derivation is still
  running: the derivation is held after its first step until the client has read that step's
  event (by the order of what happened, never by a clock; a hang guard fails the test).
"""

from __future__ import annotations

import gzip
import json
import threading
from typing import Any

import httpx
import pytest

from lagrangelab.app import config
from lagrangelab.app.workers import WorkerContext
from lagrangelab.core.model.builtin import planar_arm
from live_server import serve

#: seconds the held derivation waits for the client (a hang guard, never a measurement)
HANG_GUARD_S = 120.0


def _events(text: str) -> list[tuple[str, Any]]:
    out = []
    for block in text.split("\n\n"):
        lines = dict(line.split(": ", 1) for line in block.splitlines() if line and not line.startswith(":"))
        if "event" in lines:
            out.append((lines["event"], json.loads(lines["data"])))
    return out


@pytest.fixture(scope="module")
def app():
    from lagrangelab.api.app import create_app

    app = create_app(config.Settings(workers=1, derive_timeout_s=300.0, log_requests=False))
    with serve(app) as port:
        app.state.test_url = f"http://127.0.0.1:{port}"
        yield app


def test_a_posted_model_is_validated_serialized_and_pickled_once(app) -> None:
    model = planar_arm(2) | {"name": "counted_arm"}
    stats = app.state.service.stats
    before = dict(stats)
    with httpx.Client(base_url=app.state.test_url, timeout=HANG_GUARD_S) as c:
        zipped = c.post("/api/derive", json={"model": model}, headers={"Accept-Encoding": "gzip"})
        assert zipped.status_code == 200 and zipped.headers["content-encoding"] == "gzip"
        plain = c.post("/api/derive", json={"model": model}, headers={"Accept-Encoding": "identity"})
        assert plain.status_code == 200 and "content-encoding" not in plain.headers
        assert gzip.decompress(_raw(c, model)) == plain.content  # the same bytes
        streamed = _events(c.post("/api/derive", params={"stream": "true"}, json={"model": model}).text)
        check = c.post("/api/check", json={"model": model, "target": "mass_matrix:1,1", "answer": "0"})
        again = c.post("/api/derive", json={"model": model})
    answer = plain.json()
    assert zipped.json() == answer == again.json()
    assert [name for name, _ in streamed] == ["step"] * len(answer["steps"]) + ["done"]
    assert streamed[-1][1] == answer
    assert [data["id"] for _, data in streamed[:-1]] == [s["id"] for s in answer["steps"]]
    # M11 of a two-link arm is positive (M is positive definite): 0 is a wrong answer
    assert check.status_code == 200 and check.json()["correct"] is False
    done = {k: stats[k] - before[k] for k in stats}
    assert done == {"validated": 1, "derivations": 1, "serialized": 1, "pickled": 1, "unpickled": 0,
                    "outlined": 0, "parts": 0}


def _raw(c: httpx.Client, model: dict) -> bytes:
    """The bytes as sent (gzipped), not decoded by the client."""
    with c.stream("POST", "/api/derive", json={"model": model}, headers={"Accept-Encoding": "gzip"}) as r:
        assert r.headers["content-encoding"] == "gzip"
        return b"".join(r.iter_raw())


class _HeldPool:
    """Runs a job in the calling thread as a worker would (its messages go to ``on_message``),
    holding it after its first step until ``release`` is set: then the job can only finish after
    the client has read the first step."""

    def __init__(self) -> None:
        self.release = threading.Event()
        self.order: list[str] = []

    def run(self, fn, args=(), *, timeout_s=None, on_message=None, key=None):
        pool = self

        class Pipe:
            @staticmethod
            def send(message: tuple) -> None:
                _, kind, data = message
                on_message(kind, data)
                if kind in ("step_json", "step_text") and not pool.release.is_set():  # (a step's JSON, or its text)
                    released = pool.release.wait(HANG_GUARD_S)
                    pool.order.append("first step read" if released else "never read")

        result = fn(WorkerContext(Pipe()), *args)
        self.order.append("derivation done")
        return result


def test_a_streamed_derivation_sends_its_first_step_before_it_is_done() -> None:
    from lagrangelab.api.app import create_app

    app = create_app(config.Settings(workers=0, log_requests=False))
    held = _HeldPool()
    model = planar_arm(2) | {"name": "held_arm"}
    with serve(app) as port:
        app.state.service.use_pool(held)
        events: list[str] = []
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=HANG_GUARD_S) as c, \
                c.stream("POST", "/api/derive", params={"stream": "true"}, json={"model": model}) as r:
            assert r.status_code == 200
            for line in r.iter_lines():
                if line.startswith("event: "):
                    events.append(line[len("event: "):])
                    held.release.set()  # the client has the first event: let the derivation go on
        app.state.service.use_pool(None)
    assert held.order == ["first step read", "derivation done"]
    assert events[0] == "step" and events[-1] == "done" and events.count("step") > 1
