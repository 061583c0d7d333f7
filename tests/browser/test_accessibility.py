"""axe-core (bundled by ``axe-playwright-python``) on the pages a student and a visitor use.

Every lesson, the course page and the workbench are checked once their live derivations and
plots are in and read through (scrolled from top to bottom, so every formula is typeset), at a phone's width: there most wide equations overflow their column and must
scroll sideways by keyboard (each such box is focusable; at a desktop width they are a subset). No violation
of impact "serious" or "critical" may remain. The instructor's pages are checked by the class
tests, signed in with a class that has students.
"""

from __future__ import annotations

from typing import Any

import pytest
from test_pages import Tab, get_json, read_through

pytestmark = pytest.mark.browser

SEVERE = {"serious", "critical"}
#: a 3D scene's frame, answered here by an empty page. axe checks the top document only (it does not
#: enter a frame it was not injected into: such frames are "frame-tested", incomplete), so a scene's
#: content is never judged here, while a live scene (its viser session on the server, its client
#: drawing WebGL in SwiftShader on the lesson's own renderer thread) made reading and checking its
#: lesson several times slower. The <iframe> itself (its title) is still checked.
SCENE_STUB = "<!doctype html><html lang=en><title>3D scene</title></html>"


def severe_violations(page: Any) -> list[str]:
    """axe's serious and critical violations on ``page``, one line each (rule, count, first node)."""
    from axe_playwright_python.sync_playwright import Axe

    found = Axe().run(page).response["violations"]
    return [f"{v['id']} ({v['impact']}, {len(v['nodes'])}): {v['nodes'][0]['html'][:160]}"
            for v in found if v["impact"] in SEVERE]


def test_no_serious_accessibility_violation_on_lessons(chromium: Any, app_server: str) -> None:
    tab = Tab(chromium, app_server, width=390)
    tab.context.route("**/scene/**", lambda route: route.fulfill(content_type="text/html", body=SCENE_STUB))
    try:
        problems: dict[str, list[str]] = {}
        for path in ["/", "/workbench", *(f"/lessons/{lesson['slug']}" for lesson in get_json(app_server + "/api/lessons"))]:
            page = tab.open(path)
            read_through(page)  # every formula typeset and every plot drawn, as for a reader
            page.evaluate("() => document.fonts.ready")  # the math's widths are final
            page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")  # the scroll boxes looked at
            if found := severe_violations(page):
                problems[path] = found
        assert problems == {}
    finally:
        tab.close()


def test_a_wide_equation_scrolls_by_keyboard(chromium: Any, app_server: str) -> None:
    """At a phone's width the canonical form's equations overflow: Tab reaches one, and the
    right arrow scrolls it."""
    tab = Tab(chromium, app_server, width=390)
    try:
        page = tab.open("/lessons/canonical-form")
        read_through(page)
        box = page.locator("[data-scrolls]").first
        box.wait_for()
        box.focus()
        assert page.evaluate("() => document.activeElement.dataset.scrolls") == "1"
        before = box.evaluate("el => el.scrollLeft")
        page.keyboard.press("ArrowRight")
        page.wait_for_function("el => el.scrollLeft > 0", arg=box.element_handle())
        assert box.evaluate("el => el.scrollLeft") > before
    finally:
        tab.close()
