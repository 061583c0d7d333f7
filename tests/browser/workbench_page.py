"""The workbench opened as the workbench browser tests open it: a fresh context, page errors
collected, the page ready and its start-up model in the form."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def open_workbench(chromium: Any, app_server: str, permissions: list[str] | None = None) -> Iterator[tuple[Any, list[str]]]:
    """Yields (page, errors): the workbench at 1280×900 in a new context (granted ``permissions``
    on the app's origin), ``errors`` the page's uncaught errors; the context is closed after."""
    from playwright.sync_api import expect

    context = chromium.new_context(viewport={"width": 1280, "height": 900})
    if permissions:
        context.grant_permissions(permissions, origin=app_server)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(f"{app_server}/workbench")
        page.wait_for_selector("html[data-ready='1']", state="attached")
        expect(page.locator("#model-form")).not_to_have_attribute("aria-busy", "true", timeout=120_000)
        yield page, errors
    finally:
        context.close()
