"""Derive it yourself first, in headless Chromium: lesson 1's gated derivation of the pendulum.

Before any attempt the block shows no equation, only the way to the exercise and a Reveal
button; one wrong answer to the exercise opens it; in a fresh browser, Reveal opens it (and the
reveal is remembered over a reload).
"""

from __future__ import annotations

from typing import Any

import pytest

pytestmark = pytest.mark.browser

TIMEOUT_MS = 90_000
LESSON = "/lessons/what-dynamics-adds"
GATED = '.live-derive[data-gate]'


def _open(chromium: Any, base: str) -> tuple[Any, Any, list[str]]:
    context = chromium.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    page.set_default_timeout(TIMEOUT_MS)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(base + LESSON, wait_until="load")
    page.wait_for_selector("html[data-ready]")
    return context, page, errors


def _closed(page: Any) -> Any:
    from playwright.sync_api import expect

    block = page.locator(GATED)
    expect(block).to_have_count(1)
    expect(block).to_have_attribute("data-gate", "closed")
    assert block.locator("li.equation").count() == 0
    assert block.locator(".katex").count() == 0
    assert "try the exercise below" in block.inner_text()
    return block


def test_an_attempt_opens_the_gated_derivation(chromium: Any, app_server: str) -> None:
    from playwright.sync_api import expect

    context, page, errors = _open(chromium, app_server)
    try:
        block = _closed(page)
        exercise = page.locator('.live[data-id="l01-pendulum-torque"]')
        exercise.locator("input.answer").fill("m*l**2*theta_ddot")
        exercise.locator("button[type=submit]").click()
        expect(exercise.locator(".feedback")).to_have_attribute("data-kind", "wrong")
        expect(block).to_have_attribute("data-gate", "open")
        expect(block.locator("li.equation").first).to_be_visible()
        assert "\\tau" in block.locator("li.equation annotation").first.text_content()
        assert errors == []
    finally:
        context.close()


def test_reveal_opens_it_and_is_remembered(chromium: Any, app_server: str) -> None:
    from playwright.sync_api import expect

    context, page, errors = _open(chromium, app_server)
    try:
        block = _closed(page)
        with page.expect_response(lambda r: r.url.endswith("/api/reveal")) as reveal:
            block.get_by_role("button", name="Reveal the derivation").click()
        assert reveal.value.status == 200 and reveal.value.json() == {"exercise": "l01-pendulum-torque", "recorded": False}
        expect(block).to_have_attribute("data-gate", "open")
        expect(block.locator("li.equation").first).to_be_visible()
        page.reload(wait_until="load")
        page.wait_for_selector("html[data-ready]")
        expect(page.locator(GATED)).to_have_attribute("data-gate", "open")
        expect(page.locator(GATED).locator("li.equation").first).to_be_visible()
        assert errors == []
    finally:
        context.close()


def test_a_gated_note_opens_after_an_attempt_with_its_text_from_the_server(chromium: Any, app_server: str) -> None:
    """Lesson 12 names the surge force's terms in a note closed until F_x is attempted: before,
    none of its text is in the page; after a wrong answer the server sends it, math typeset."""
    from playwright.sync_api import expect

    context = chromium.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    page.set_default_timeout(TIMEOUT_MS)
    try:
        page.goto(app_server + "/lessons/mobile-robot", wait_until="load")
        page.wait_for_selector("html[data-ready]")
        note = page.locator(".live").filter(has=page.locator('.gate[data-gate="l12-mobile-fx"]'))
        expect(note).to_have_count(1)
        note = page.locator(f'.live[data-id="{note.get_attribute("data-id")}"]')
        assert note.locator("table").count() == 0
        exercise = page.locator('.live[data-id="l12-mobile-fx"]')
        exercise.locator("input.answer").fill("m*u_dot")
        exercise.locator("button[type=submit]").click()
        expect(exercise.locator(".feedback")).to_have_attribute("data-kind", "wrong")
        expect(note).to_have_attribute("data-gate", "open")
        note.scroll_into_view_if_needed()  # the reader goes to it: its math is typeset on the way
        expect(note.locator("table .katex").first).to_be_visible()
        assert "centripetal" in note.inner_text()
    finally:
        context.close()
