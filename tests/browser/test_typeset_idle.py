"""A lesson page typesets what is close to the screen at once and what is a little farther in idle time.

``web/js/typeset.js``: the formulas within half a screen of the viewport are typeset before the
page's first frame; those between half a screen and a screen away are typeset in slices while the
page is idle (a screenful of KaTeX in one task held up what arrived meanwhile, a derivation's next
steps); those farther off when they come within a screen. Here the page's idle callbacks are held
back (an init script replaces ``requestIdleCallback``), so the test sees each stage apart: the
near band typeset and the next band not yet, then, the held callbacks run, the next band typeset
without a scroll and the far formulas still TeX. One of the held band's formulas that scrolling
brings within half a screen is typeset at once, its idle slice still held.
"""

from __future__ import annotations

from typing import Any

import pytest
from test_pages import Tab, settle

pytestmark = pytest.mark.browser

LESSON = "euler-lagrange"

#: the page's idle callbacks kept until the test runs them
HOLD_IDLE = """window.__held = [];
window.requestIdleCallback = (fn) => { window.__held.push(fn); return window.__held.length; };"""
#: run the held idle callbacks (and those they ask for in turn) until none is left; how many ran
RUN_HELD = """() => {
  let ran = 0;
  while (window.__held.length && ran < 1000) {
    const fn = window.__held.shift();
    fn({ didTimeout: false, timeRemaining: () => 50 });
    ran += 1;
  }
  return ran;
}"""
#: the lesson text's formulas by their distance from the viewport, in screen heights, each band
#: kept clear of the bands' edges (typesetting moves the text a little): [typeset, not typeset]
BANDS_JS = """() => {
  const h = innerHeight, out = { near: [0, 0], next: [0, 0], far: [0, 0] };
  for (const el of document.querySelectorAll("article.lesson .math.inline, article.lesson .math.display")) {
    const r = el.getBoundingClientRect();
    if (!r.width && !r.height) continue;
    const away = r.top > h ? (r.top - h) / h : r.bottom < 0 ? -r.bottom / h : 0;
    const band = away <= 0.4 ? "near" : away >= 0.6 && away <= 0.9 ? "next" : away >= 1.2 ? "far" : null;
    if (band) out[band][el.dataset.rendered ? 0 : 1] += 1;
  }
  return out;
}"""


def _open(chromium: Any, base: str, init_script: str = HOLD_IDLE) -> Tab:
    """The lesson in a fresh tab, ``init_script`` run before the page's own, its blocks settled."""
    tab = Tab(chromium, base)
    tab.page.add_init_script(init_script)
    settle(tab.open(f"/lessons/{LESSON}"))
    return tab


def test_the_next_screen_is_typeset_in_idle_time_and_the_far_text_when_it_comes_near(chromium: Any, app_server: str) -> None:
    tab = _open(chromium, app_server)
    try:
        page = tab.page
        held = page.evaluate(BANDS_JS)
        assert held["near"][0] > 0 and held["near"][1] == 0, held  # typeset before the first frame
        assert held["next"][1] > 0, held  # waiting for idle time
        assert page.evaluate(RUN_HELD) > 0
        ran = page.evaluate(BANDS_JS)
        assert ran["next"][1] == 0 and ran["next"][0] > 0, ran  # typeset without a scroll
        assert ran["far"][1] > 0, ran  # still TeX until it comes within a screen
    finally:
        tab.close()
    assert tab.errors == []


def test_a_formula_waiting_for_idle_time_is_typeset_at_once_when_scrolled_close(chromium: Any, app_server: str) -> None:
    tab = _open(chromium, app_server)
    try:
        page = tab.page
        before = page.evaluate(BANDS_JS)
        assert before["next"][1] > 0, before
        page.evaluate("() => window.scrollBy(0, innerHeight * 0.5)")  # the held band comes within half a screen
        page.wait_for_function(f"() => ({BANDS_JS})().near[1] === 0")
        assert page.evaluate(BANDS_JS)["near"][0] > 0
        assert page.evaluate("() => window.__held.length") > 0  # (its idle slice still held: not what typeset it)
    finally:
        tab.close()
    assert tab.errors == []


def test_without_idle_callbacks_the_next_screen_is_typeset_in_a_task_of_its_own(chromium: Any, app_server: str) -> None:
    """A browser without ``requestIdleCallback`` (Safari) gets its slices as timer tasks."""
    tab = _open(chromium, app_server, "delete window.requestIdleCallback")
    try:
        page = tab.page
        assert page.evaluate("() => 'requestIdleCallback' in window") is False
        page.wait_for_function(f"() => ({BANDS_JS})().next[1] === 0")
        bands = page.evaluate(BANDS_JS)
        assert bands["next"][0] > 0 and bands["near"][1] == 0 and bands["far"][1] > 0, bands
    finally:
        tab.close()
    assert tab.errors == []
