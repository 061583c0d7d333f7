"""Shared fixtures of the browser tests: one app server and one headless Chromium per session.

The server is the real app (``create_app()``) under uvicorn in a thread, on a free port of
127.0.0.1; the browser is the system's Chromium driven by Playwright (never downloaded).
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator

import pytest

from shared import serving

ARGS = ["--no-sandbox", "--disable-background-networking", "--enable-unsafe-swiftshader", "--disable-gpu",
        "--disable-quic", "--no-first-run", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="session")
def app_server() -> Iterator[str]:
    """Base URL of the running app (stopped at the end of the session)."""
    from lagrangelab.api.app import create_app

    with serving(create_app(), "browser-test-server") as url:
        yield url


@pytest.fixture(scope="session")
def chromium() -> Iterator[object]:
    """One headless Chromium for the whole session (each launch costs seconds)."""
    sync_api = pytest.importorskip("playwright.sync_api")
    path = shutil.which("chromium")
    if path is None:
        pytest.skip("chromium is not installed")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=path, args=ARGS)
        yield browser
        browser.close()
