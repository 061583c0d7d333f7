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
#: axe's options (only the violations are read back) and how long one run may take
AXE_OPTIONS = {"resultTypes": ["violations"]}
AXE_TIMEOUT_MS = 300_000
#: a 3D scene's frame, answered here by an empty page. axe checks the top document only (it does not
#: enter a frame it was not injected into: such frames are "frame-tested", incomplete), so a scene's
#: content is never judged here, while a live scene (its viser session on the server, its client
#: drawing WebGL in SwiftShader on the lesson's own renderer thread) made reading and checking its
#: lesson several times slower. The <iframe> itself (its title) is still checked.
SCENE_STUB = "<!doctype html><html lang=en><title>3D scene</title></html>"


def start_axe(page: Any) -> None:
    """Inject axe-core into ``page`` and start its run on the page's next task: the call returns at
    once, the run goes on in the page's renderer (read it with :func:`severe_violations`)."""
    from axe_playwright_python.sync_playwright import Axe

    page.evaluate(Axe().axe_script)
    page.evaluate("o => { window.__axeRun = new Promise((ok, no) => setTimeout(() => axe.run(o).then(ok, no))); }",
                  AXE_OPTIONS)


def severe_violations(page: Any) -> list[str]:
    """The serious and critical violations of the axe run :func:`start_axe` started on ``page``, one
    line each (rule, count, first node)."""
    found = page.evaluate("""ms => Promise.race([window.__axeRun.then(r => r.violations),
      new Promise((_, no) => setTimeout(() => no(new Error(`axe did not finish in ${ms} ms`)), ms))])""", AXE_TIMEOUT_MS)
    return [f"{v['id']} ({v['impact']}, {len(v['nodes'])}): {v['nodes'][0]['html'][:160]}"
            for v in found if v["impact"] in SEVERE]


@pytest.mark.reference  # 79-94 s of the default run (over its 10 minutes with this session's tests); axe over every lesson
def test_no_serious_accessibility_violation_on_lessons(chromium: Any, app_server: str) -> None:
    """Two tabs take turns: while axe checks one page (most of the time, in that page's renderer),
    the next page is loaded and read through in the other. The scenes' frames are empty pages
    (:data:`SCENE_STUB`)."""
    tabs = [Tab(chromium, app_server, width=390) for _ in range(2)]
    for tab in tabs:
        tab.context.route("**/scene/**", lambda route: route.fulfill(content_type="text/html", body=SCENE_STUB))
    try:
        problems: dict[str, list[str]] = {}
        running: tuple[str, Any] | None = None
        paths = ["/", "/workbench", *(f"/lessons/{lesson['slug']}" for lesson in get_json(app_server + "/api/lessons"))]
        for k, path in enumerate(paths):
            page = tabs[k % 2].open(path)  # (this tab's run before was read back in the turn before)
            read_through(page)  # every formula typeset and every plot drawn, as for a reader
            page.evaluate("() => document.fonts.ready")  # the math's widths are final
            page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")  # the scroll boxes looked at
            start_axe(page)
            if running is not None and (found := severe_violations(running[1])):
                problems[running[0]] = found
            running = (path, page)
        if running is not None and (found := severe_violations(running[1])):
            problems[running[0]] = found
        assert problems == {}
    finally:
        for tab in tabs:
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
