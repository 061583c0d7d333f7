"""The composition root: one factory builds the service, each app holds its own, no module does.

``build_service`` applies the settings' limits to the service it builds (nothing is registered
on it: the engine itself handles every model by its structure); ``create_app`` builds one from
its settings and the routes use that one (via ``api/deps.py``); no module of the package keeps a
service at import time.
"""

from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

from fastapi.testclient import TestClient

import lagrangelab
from lagrangelab.api.app import create_app
from lagrangelab.api.deps import get_service
from lagrangelab.app.composition import build_service
from lagrangelab.app.config import Settings
from lagrangelab.app.service import ModelService
from lagrangelab.core.model.builtin import builtin_data

ROOT = Path(__file__).resolve().parents[1]


def test_no_module_holds_a_service() -> None:
    names = sorted(m.name for m in pkgutil.walk_packages(lagrangelab.__path__, "lagrangelab."))
    holders = []
    for name in names:
        module = importlib.import_module(name)
        holders += [f"{name}.{k}" for k, v in vars(module).items() if isinstance(v, ModelService)]
    assert "lagrangelab.api.app" in names and "lagrangelab.scene.hub" in names
    assert holders == []


def test_importing_the_service_creates_none() -> None:
    code = ("import lagrangelab.app.service\n"
            "assert not hasattr(lagrangelab.app.service, 'service')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr


def test_the_factory_applies_the_settings_and_registers_nothing_by_name() -> None:
    svc = build_service(Settings(max_bodies=3, check_timeout_s=4.0))
    assert svc.limits.max_bodies == 3 and svc.check_timeout_s == 4.0
    assert not any(hasattr(svc, name) for name in ("extensions", "simulators", "inverse_views"))
    d = svc.derive("mobile_robot")  # its speeds and body frame come from the engine, by structure
    assert d.extensions.get("speeds") is not None and d.extensions.get("planar_body") is not None
    assert svc.cached("mobile_robot") is d


def test_each_app_builds_its_own_service_from_its_settings() -> None:
    strict = create_app(Settings(workers=0, max_bodies=1))
    other = create_app(Settings(workers=0))
    assert isinstance(strict.state.service, ModelService)
    assert strict.state.service is not other.state.service
    assert strict.state.scene_host.catalog.service is strict.state.service
    arm = builtin_data("two_link_arm") | {"name": "two_bodies"}
    r = TestClient(strict).post("/api/derive", json={"model": arm})
    assert r.status_code == 422 and r.json()["detail"]["error"] == "too_large"
    assert TestClient(other).get("/api/models/two_link_arm").status_code == 200


def test_routes_take_the_service_from_the_dependency(service: ModelService) -> None:
    seen = []
    app = create_app(Settings(workers=0), service=build_service())

    async def spy() -> ModelService:
        seen.append(True)
        return service

    app.dependency_overrides[get_service] = spy
    assert TestClient(app).get("/api/models").status_code == 200
    assert seen == [True]
