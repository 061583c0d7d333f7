"""Fixtures shared by the whole suite: the service, an app on it and a client of that app.

* ``service`` (session): :func:`shared.shared_service`, built by the app's own factory; its
  caches are shared, so each built-in is derived once per session. Tests that change limits or
  register something on a service build their own (``build_service()``, ``create_app()``).
* ``app`` (session): ``create_app`` on that service with ``workers=0``: no worker pool, so
  derivations run in the test process, as they do for a plain ``TestClient``. A module that
  needs another app (other lessons, other settings) defines its own ``app`` fixture.
* ``client`` (module): a ``TestClient`` of ``app`` inside its lifespan, which stops the 3D
  scenes' viser server when the module is done.
* ``default_server`` (module): the URL of a real server (uvicorn on 127.0.0.1) with the default
  limits (a derivation's 30 s) and its worker pool, for "within the limit over HTTP" tests.

The compiled simulation loops: ``LAGRANGELAB_JIT_CACHE_DIR`` is set to a temporary folder for
the session (unless set already), so numba's disk cache of the tests never lands in the user's.

The class server's database:

* ``LAGRANGELAB_DATA_DIR`` is set to a temporary folder for the session (unless set already), so
  apps and servers started by the tests keep their SQLite file and secret key there, never in
  the working directory;
* ``postgres`` (session): a throw-away PostgreSQL cluster (``tests/postgres.py``), skipped only
  when Debian's ``postgresql`` binaries are not installed;
* ``database_url``: a new empty database, once on SQLite and once on PostgreSQL.

This file also puts ``tests/`` on ``sys.path`` (pytest's rootdir conftest), so that
``pytest tests/browser`` alone imports ``live_server`` and ``shared``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from lagrangelab.api.app import create_app
from lagrangelab.app.config import Settings
from lagrangelab.app.service import ModelService
from lagrangelab.lessons.loader import LessonStore
from live_server import serve
from postgres import Cluster, find_binaries
from shared import shared_service

if not os.environ.get("LAGRANGELAB_JIT_CACHE_DIR"):  # the compiled loops of the session, never ~/.cache
    _JIT_DIR = tempfile.mkdtemp(prefix="lagrangelab-test-jit-")
    os.environ["LAGRANGELAB_JIT_CACHE_DIR"] = _JIT_DIR
    import atexit

    atexit.register(shutil.rmtree, _JIT_DIR, True)

if not os.environ.get("LAGRANGELAB_DATA_DIR"):
    _DATA_DIR = tempfile.mkdtemp(prefix="lagrangelab-test-data-")
    os.environ["LAGRANGELAB_DATA_DIR"] = _DATA_DIR
    import atexit

    atexit.register(shutil.rmtree, _DATA_DIR, True)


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


@pytest.fixture(scope="module")
def default_server() -> Iterator[str]:
    """A server with the default limits (a derivation's 30 s) and its worker pool."""
    with serve(create_app(Settings(log_requests=False))) as port:
        yield f"http://127.0.0.1:{port}"


@pytest.fixture(scope="session")
def postgres() -> Iterator[Cluster]:
    """A PostgreSQL server of the session's own (127.0.0.1, a free port, a temp dir)."""
    binaries = find_binaries()
    if binaries is None:
        pytest.skip("PostgreSQL is not installed (no initdb in /usr/lib/postgresql/*/bin or on PATH); "
                    "`apt-get install postgresql` or `make test` installs it")
    cluster = Cluster(binaries).start()
    try:
        yield cluster
    finally:
        cluster.stop()


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """A new, empty class database: an SQLite file, then a PostgreSQL database."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'classes.sqlite3'}"
    return request.getfixturevalue("postgres").new_database()


@pytest.fixture(scope="session")
def lessons() -> LessonStore:
    """The course's lessons, read once for the apps of the class tests."""
    return LessonStore()


@pytest.fixture
def class_app(database_url: str, service: ModelService, lessons: LessonStore, tmp_path: Path) -> Iterator[FastAPI]:
    """An app on ``database_url`` (migrated by its lifespan, which runs for the test)."""
    settings = Settings(workers=0, database_url=database_url, data_dir=str(tmp_path / "data"))
    app = create_app(settings, service=service, lessons=lessons)
    with TestClient(app):
        yield app
