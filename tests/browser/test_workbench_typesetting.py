"""The workbench typesets a derivation as a lesson page does (issue 22).

The steps of a derivation arrive streamed; what is on or near the screen is typeset before it is
drawn, a step further down when it comes near (it is its TeX as text until then), everything
before printing. What is shown once typeset is what the API's LaTeX gives: each equation's KaTeX
carries the TeX of the answer. A wide equation of a step that arrived later is made keyboard
scrollable, and only the boxes that overflow are.
"""

from __future__ import annotations

import json

import httpx
import pytest
from workbench_page import open_workbench

from lagrangelab.core.model.builtin import planar_arm

pytestmark = pytest.mark.browser

#: every box scrollable.js looks at, with whether it overflows and whether it is marked so
_SCROLL_STATE = """() => [...document.querySelectorAll(
    "#derivation .math.display, #derivation .equation, #derivation .entry-body, #derivation .grid-wrap")]
  .filter((el) => el.getClientRects().length)
  .map((el) => {
    const s = getComputedStyle(el), scrolls = (v) => v === "auto" || v === "scroll";
    const over = (scrolls(s.overflowX) && el.scrollWidth > el.clientWidth + 1)
      || (scrolls(s.overflowY) && el.scrollHeight > el.clientHeight + 1);
    return [over, el.dataset.scrolls === "1" && el.tabIndex === 0];
  })"""


def test_a_derivation_is_typeset_as_it_comes_on_screen_and_before_printing(app_server: str, chromium) -> None:
    from playwright.sync_api import expect

    model = planar_arm(3) | {"name": "typeset_arm"}
    with open_workbench(chromium, app_server) as (page, errors):
        page.fill("#json", json.dumps(model))
        expect(page.locator("#coordinates")).to_have_value("q1, q2, q3", timeout=60_000)
        page.click("#derive")
        expect(page.locator("#run-message")).to_have_attribute("data-kind", "ok", timeout=180_000)
        full = httpx.post(f"{app_server}/api/derive", json={"model": model}, timeout=180).json()
        steps = page.locator("#derivation section.step")
        assert steps.count() == len(full["steps"])

        # on the screen: typeset; far below it: its TeX, as text, until it comes near
        first = steps.first
        expect(first.locator(".katex").first).to_be_attached()
        assert first.locator(".tex-later").count() == 0
        last = steps.last
        assert last.locator(".tex-later").count() > 0 and last.locator(".katex").count() == 0
        last.scroll_into_view_if_needed()
        expect(last.locator(".tex-later")).to_have_count(0)
        assert last.locator(".katex").count() > 0

        # what is shown is the answer's LaTeX: each equation's KaTeX carries it
        for sent in full["steps"]:
            step = page.locator(f"#derivation section.step[data-step='{sent['id']}']")
            step.scroll_into_view_if_needed()
            expect(step.locator(".tex-later")).to_have_count(0)
            for k, eq in enumerate(sent["equations"]):
                if eq.get("big"):
                    continue  # collapsed: drawn when opened (test_workbench_big_entries)
                annotation = step.locator("li.equation").nth(k).locator(".katex-display annotation").first
                assert annotation.text_content().strip() == eq["latex"].strip(), (sent["id"], k)

        # a wide equation that arrived with the later steps scrolls by keyboard; the others do not
        state = page.evaluate(_SCROLL_STATE)
        assert any(over for over, _ in state)
        assert all(over == marked for over, marked in state), state

        # printing typesets all of it, scrolled to or not
        page.evaluate("() => window.scrollTo(0, 0)")
        page.click("#derive")  # the same model again: replayed from the page's memo, untypeset below
        expect(page.locator("#run-message")).to_have_attribute("data-kind", "ok", timeout=60_000)
        assert page.locator("#derivation .tex-later").count() > 0
        page.evaluate("() => window.dispatchEvent(new Event('beforeprint'))")
        assert page.locator("#derivation .tex-later").count() == 0
        assert errors == []
