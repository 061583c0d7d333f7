"""The workbench asks for the fonts of a derivation's first formulas with the page (issue 22).

It typesets nothing until a derivation arrives, so without the preload the browser would ask for
KaTeX's fonts only when the first steps are typeset, and lay them out twice. Each font is
fetched once, before the derivation, and the typeset steps use that fetch.
"""

from __future__ import annotations

import json
import re

import httpx
import pytest
from workbench_page import open_workbench

from lagrangelab.api.routes.pages import FIRST_FONTS
from lagrangelab.app.resources import web_dir
from lagrangelab.core.model.builtin import builtin_data

#: each first font's Resource Timing entries: [start time, …] (ms from navigation)
_FETCHES = """(names) => Object.fromEntries(names.map((name) => [name,
  performance.getEntriesByType("resource").filter((e) => e.name.endsWith("/" + name)).map((e) => e.startTime)]))"""


def test_the_first_fonts_are_katex_own_and_the_page_names_them(app_server: str) -> None:
    css = (web_dir() / "vendor" / "katex" / "katex.min.css").read_text(encoding="utf-8")
    page = httpx.get(f"{app_server}/workbench", timeout=30).text
    for name in FIRST_FONTS:
        assert (web_dir() / "vendor" / "katex" / "fonts" / name).is_file(), name
        assert f"url(fonts/{name})" in css, name  # the URL the style sheet asks for, which the preload must match
        link = re.search(rf'<link rel="preload" as="font" type="font/woff2" crossorigin href="([^"]*/{re.escape(name)})">', page)
        assert link and link.group(1) == f"/static/vendor/katex/fonts/{name}", name
        assert httpx.get(app_server + link.group(1), timeout=30).status_code == 200


@pytest.mark.browser
def test_the_workbench_fetches_its_first_fonts_once_before_a_derivation(app_server: str, chromium) -> None:
    from playwright.sync_api import expect

    with open_workbench(chromium, app_server) as (page, errors):
        model = builtin_data("pendulum") | {"title": "A pendulum of its own (fonts)"}
        page.fill("#json", json.dumps(model))
        expect(page.locator("#coordinates")).to_have_value(", ".join(model["coordinates"]), timeout=60_000)
        clicked = page.evaluate("() => performance.now()")
        page.click("#derive")
        expect(page.locator("#run-message")).to_have_attribute("data-kind", "ok", timeout=120_000)
        expect(page.locator("#derivation .katex").first).to_be_attached()
        fetched = page.evaluate(_FETCHES, list(FIRST_FONTS))
        assert page.evaluate("() => document.fonts.check('1em KaTeX_Main') && document.fonts.check('1em KaTeX_Math')")
        assert errors == []
    for name, starts in fetched.items():
        assert len(starts) == 1, (name, starts)  # the typeset steps used the preload's fetch
        assert starts[0] < clicked, (name, starts, clicked)
