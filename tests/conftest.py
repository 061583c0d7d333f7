"""Fixtures shared by the whole suite: the service, an app on it and a client of that app.

* ``service`` (session): :func:`shared.shared_service`, built by the app's own factory; its
  caches are shared, so each built-in is derived once per session. Tests that change limits or
  register something on a service build their own (``build_service()``, ``create_app()``).
* ``app`` (session): ``create_app`` on that service with ``workers=0``: no worker pool, so
  derivations run in the test process, as they do for a plain ``TestClient``. A module that
  needs another app (other lessons, other settings) defines its own ``app`` fixture.
* ``client`` (module): a ``TestClient`` of ``app`` inside its lifespan, which stops the 3D
  scenes' viser server when the module is done.

This file also puts ``tests/`` on ``sys.path`` (pytest's rootdir conftest), so that
``pytest tests/browser`` alone imports ``live_server`` and ``shared``.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from lagrangelab.api.app import create_app
from lagrangelab.app.config import Settings
from lagrangelab.app.service import ModelService
from shared import shared_service


@pytest.fixture(scope="session")
def service() -> ModelService:
    """The service shared by the tests that only derive, simulate and read."""
    return shared_service()


@pytest.fixture(scope="session")
def app(service: ModelService) -> FastAPI:
    """The app on the shared service, without worker processes."""
    return create_app(Settings(workers=0), service=service)


@pytest.fixture(scope="module")
def client(app: FastAPI) -> Iterator[TestClient]:
    """A client of ``app``, its lifespan running for the module."""
    with TestClient(app) as c:
        yield c
