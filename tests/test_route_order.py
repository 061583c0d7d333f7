"""The routers are tried in the order requests need them; /docs keeps its groups' order."""

from __future__ import annotations

from fastapi.testclient import TestClient

from lagrangelab.api.app import DOCS_TAG_ORDER, create_app
from lagrangelab.app.config import Settings


def test_docs_groups_keep_their_order_and_every_route_still_answers(tmp_path) -> None:
    app = create_app(Settings(workers=0, data_dir=str(tmp_path / "data")))
    schema = app.openapi()
    used = {t for ops in schema["paths"].values() for op in ops.values() for t in op.get("tags", [])}
    assert [t["name"] for t in schema["tags"]] == list(DOCS_TAG_ORDER)
    assert used == set(DOCS_TAG_ORDER), "a route's tag is missing from DOCS_TAG_ORDER (its /docs group would come last)"
    assert list(schema["paths"])[1:3] == ["/api/simulate", "/api/inverse-dynamics"]  # tried right after the health check
    with TestClient(app) as client:
        assert client.get("/api/models").status_code == 200
        assert client.post("/api/simulate", json={"model": "pendulum", "q0": [0.1], "qdot0": [0.0], "t_final": 0.1, "dt": 0.01}).status_code == 200
        assert client.get("/api/simulate").status_code == 405
        assert client.get("/lessons/no-such-lesson").status_code == 404
        assert client.get("/docs").status_code == 200
