"""A lesson page asks for its derivations before it typesets its math, and nothing it loads is big.

With the server's derive cache warm (every model the page derives posted once before), each
lesson with live derivations is opened in a fresh browser context. ``web/js/lesson.js`` sets the
performance mark ``lagrangelab:typeset`` right after KaTeX has rendered the lesson text; every
``POST /api/derive`` of the page (the Resource Timing API) must have started before that mark,
one per distinct model of the page's open derive blocks (a gated block is not fetched until its
exercise is attempted), each live derivation must show its equations, every formula on the
first screen must be typeset (the page typesets the rest as it is scrolled to), and no response
may carry more than 1 MB. The test fails on a page that typesets first and derives after.
"""

from __future__ import annotations

import json
import urllib.request
from typing import Any

import pytest
from test_pages import UNTYPESET_ON_SCREEN_JS, Tab, get_json, settle

pytestmark = pytest.mark.browser

MB = 1_000_000

#: the derive requests and every response's size, read in the page once it has settled
TIMINGS_JS = """() => {
  const mark = performance.getEntriesByName("lagrangelab:typeset")[0];
  const all = performance.getEntriesByType("resource");
  const derive = all.filter((e) => new URL(e.name).pathname.endsWith("/api/derive"));
  return {
    typeset: mark ? mark.startTime : null,
    derive: derive.map((e) => e.startTime),
    sizes: all.map((e) => [e.name, e.encodedBodySize, e.decodedBodySize]),
  };
}"""


def _post(url: str, body: Any) -> None:
    request = urllib.request.Request(url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=300) as r:
        r.read()


def _open_models(lesson: dict) -> dict[str, Any]:
    """The distinct models of the lesson's derive blocks that are not gated, by their JSON."""
    return {json.dumps(b["model"], sort_keys=True): b["model"] for b in lesson["blocks"]
            if b["kind"] == "derive" and b.get("model") and not b.get("gate") and not b.get("error")}


def _lessons_with_derivations(base: str) -> list[dict]:
    lessons = [get_json(f"{base}/api/lessons/{item['slug']}") for item in get_json(base + "/api/lessons")]
    return [les for les in lessons if any(b["kind"] == "derive" for b in les["blocks"])]


def test_derive_requests_start_before_typesetting_ends(chromium: Any, app_server: str) -> None:
    lessons = _lessons_with_derivations(app_server)
    assert lessons, "no lesson has a live derivation"
    for lesson in lessons:
        models = _open_models(lesson)
        for model in models.values():
            _post(app_server + "/api/derive", {"model": model})  # the derive cache is warm
        tab = Tab(chromium, app_server)
        try:
            page = tab.open(f"/lessons/{lesson['slug']}")
            settle(page)
            # ready: the first screen typeset too (before the frame that draws a derivation's answer)
            page.wait_for_function(f"() => ({UNTYPESET_ON_SCREEN_JS})() === 0")
            untypeset = page.evaluate(UNTYPESET_ON_SCREEN_JS)
            timings = page.evaluate(TIMINGS_JS)
            shown = page.eval_on_selector_all(
                '.live-derive:not([data-gate="closed"])', "ns => ns.map(n => n.querySelectorAll('ol.equations li').length)")
            closed = page.locator('.live-derive[data-gate="closed"]').count()
        finally:
            tab.close()
        slug = lesson["slug"]
        assert tab.errors == [], (slug, tab.errors)
        assert untypeset == 0, f"{slug}: {untypeset} formulas on the first screen left as TeX"
        assert timings["typeset"] is not None, f"{slug}: lesson.js set no typeset mark"
        assert len(timings["derive"]) == len(models), (slug, timings["derive"], list(models))
        late = [t for t in timings["derive"] if t >= timings["typeset"]]
        assert not late, f"{slug}: derive requests started at {late} ms, typesetting ended at {timings['typeset']} ms"
        assert len(shown) + closed == sum(b["kind"] == "derive" for b in lesson["blocks"]), slug
        assert (shown and all(n > 0 for n in shown)) or not models, (slug, shown)
        big = [(name, enc, dec) for name, enc, dec in timings["sizes"] if max(enc, dec) > MB]
        assert not big, f"{slug}: responses over 1 MB: {big}"


def test_without_intersection_observer_every_formula_is_typeset(chromium: Any, app_server: str) -> None:
    """A browser without IntersectionObserver cannot be told when a formula nears the screen, so
    both typeset() and typesetSoon() (a derivation's answer) typeset everything at once."""
    lessons = _lessons_with_derivations(app_server)
    lesson = max(lessons, key=lambda l: sum(b["kind"] == "derive" for b in l["blocks"]))
    tab = Tab(chromium, app_server)
    try:
        tab.page.add_init_script("delete window.IntersectionObserver")
        page = tab.open(f"/lessons/{lesson['slug']}")
        settle(page)
        left = page.evaluate("() => document.querySelectorAll('.tex-later, .math:not([data-rendered])').length")
        shown = page.eval_on_selector_all('.live-derive:not([data-gate="closed"]) ol.equations li', "ns => ns.length")
    finally:
        tab.close()
    assert tab.errors == [], tab.errors
    assert shown > 0, lesson["slug"]
    assert left == 0, f"{lesson['slug']}: {left} formulas left as TeX without IntersectionObserver"
