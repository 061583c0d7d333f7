"""A very long entry opened in the workbench: its leading terms drawn at once, the rest on request.

The Panda's M₁₁ is a sum of 300k characters of LaTeX; typeset in one piece it kept the page's
thread for about a minute after the click (docs/performance.md, "Branch h64"). An opened entry
longer than ``DRAW_AT_ONCE`` characters now shows its top-level terms up to that length and
"+ ⋯", with a button that draws the whole sum; its exact sympy text stays one click away.
The entry here is made on the page (the module's own ``equationNode``), not derived.
"""

from __future__ import annotations

import pytest
from workbench_page import open_workbench

pytestmark = pytest.mark.browser

# 1500 top-level terms, each with " + " and " - " inside braces and inside \left( \right)
TERMS = [f"\\frac{{{k} - x}}{{7 + y}} \\sin{{\\left(q_{{1}} + {k} \\right)}}" for k in range(1500)]
TEX = TERMS[0] + "".join((" - " if k % 3 else " + ") + t for k, t in enumerate(TERMS[1:], 1))

MAKE = """async ([tex, terms]) => {
  const m = await import("/static/js/entries.js");
  const entry = {summary: {text: "a long sum"}, size: {terms, nodes: 99999, latex_chars: tex.length},
                 latex: tex, sympy: "x"};
  const eq = {big: true, lhs: "M", lhs_latex: "M", shape: [1, 1], entries: [[entry]],
              size: {terms, nodes: 99999, latex_chars: tex.length}, sympy: [["x"]]};
  const node = m.equationNode(eq);
  node.id = "long-entry";
  document.body.prepend(node);
  return {cut: m.topLevelTerms(tex), at_once: m.DRAW_AT_ONCE};
}"""


def test_a_long_opened_entry_draws_its_leading_terms_then_all_on_request(app_server: str, chromium) -> None:
    with open_workbench(chromium, app_server) as (page, errors):
        made = page.evaluate(MAKE, [TEX, len(TERMS)])
        # the cuts are the sum's own signs: nothing inside a fraction or a bracket
        assert [t.removeprefix(" + ").removeprefix(" - ") for t in made["cut"]] == TERMS
        assert "".join(made["cut"]) == TEX
        box = page.locator("#long-entry")
        box.locator("button.cell-button").click()
        body = box.locator(".entry-panel .entry-body")
        body.locator(".entry-head .katex").first.wait_for(timeout=60_000)
        shown = sum(1 for k in range(1, len(TERMS) + 1) if len("".join(made["cut"][:k])) <= made["at_once"])
        note = body.locator(".entry-note").text_content()
        assert f"The first {shown} of {len(TERMS)} terms are drawn." in note and 0 < shown < len(TERMS)
        assert "⋯" in body.locator(".entry-head").text_content()
        drawn = body.locator(".entry-head annotation").text_content()
        assert drawn.startswith("\\left[M\\right]_{11} = " + TERMS[0]) and TERMS[shown - 1] in drawn and TERMS[shown] not in drawn
        more = body.locator("button.draw-all")
        assert more.text_content().startswith(f"Draw all {len(TERMS)} terms")
        more.click()
        page.wait_for_function("() => !document.querySelector('#long-entry .entry-head')", timeout=120_000)
        whole = body.locator("annotation").first.text_content()
        assert whole == "\\left[M\\right]_{11} = " + TEX and "⋯" not in body.text_content()
        assert box.locator(".entry-panel button.copy-sympy").get_attribute("data-sympy") == "x"
        assert errors == []
