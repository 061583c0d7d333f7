"""``POST /api/evaluate`` answers on the event loop only when no sympy work is left to do.

The numeric functions are lambdified on first use; an evaluation whose functions are not built
yet must run in a worker thread (building them), and only later ones on the loop.
"""

from __future__ import annotations

import numpy as np
from fastapi.testclient import TestClient

from lagrangelab.api.app import create_app
from lagrangelab.api.routes import evaluate as route
from lagrangelab.api.schemas import EvaluateRequest


def test_functions_are_built_before_the_fast_path_uses_them() -> None:
    with TestClient(create_app()) as client:
        body = {"model": "pendulum_xy", "q": [0.6, -0.8], "qdot": [0.8, 0.6], "tau": [0.0, 0.0]}
        request = EvaluateRequest.model_validate(body)
        first = client.post("/api/evaluate", json=body)
        assert first.status_code == 200
        num = client.app.state.service.cached_numeric("pendulum_xy")  # what the fast path will find
        assert num is not None and num.core.built(*route._needed(num, request))  # built by the thread
        again = client.post("/api/evaluate", json=body).json()
        assert again == first.json()
        assert np.isfinite(again["multipliers"][0])
