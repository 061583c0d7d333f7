"""The formulas the server typesets are exactly what the browser's own typesetting makes of them.

A lesson page comes with its text's formulas typeset on the server (``api/typeset.py``: the app's
``katex.min.js`` in QuickJS, ``math.js``'s options). For every lesson, in a browser on the page:

* each server-typeset formula's KaTeX markup, as the page's bytes carry it, is the very string
  ``web/js/math.js: texHTML`` (``katex.renderToString`` in Chromium) gives for its TeX;
* the page's lesson article as the server sent it and the same article untypeset (the text as
  ``lessons/`` renders it, every formula TeX) then typeset whole by ``math.js: renderMath`` are
  the same markup (the browser's ``innerHTML`` of both: KaTeX's, ``data-tex``/``data-rendered``,
  the no-wrap spans around a short formula and its punctuation), so the page shows what it showed.

A formula KaTeX cannot parse comes out in its error style, as the client shows it, and never
makes the page fail.
"""

from __future__ import annotations

import html
import re
import urllib.request
from typing import Any

import pytest
from test_pages import LESSONS, Tab, get_json

from lagrangelab.api.routes.pages import _lesson_html
from lagrangelab.api.typeset import ServerMath, math_spans
from lagrangelab.lessons.loader import LessonStore

pytestmark = pytest.mark.browser

_SERVER_FORMULA = re.compile(r'<(span|div) class="math (inline|display)" data-tex="([^"]*)" data-rendered="1">')
_ARTICLE = re.compile(r'<article class="lesson">.*</article>', re.S)

#: in the page: math.js's texHTML of each [tex, display]
TEX_HTML_JS = """async (items) => {
  const url = document.querySelector('script[type="module"]').src.replace(/lesson\\.js$/, "math.js");
  const { texHTML } = await import(url);
  return items.map(([tex, display]) => texHTML(tex, display));
}"""

#: in the page: the served article, and the untypeset one typeset by math.js, as the browser holds them
SAME_TREE_JS = """async ([served, untypeset]) => {
  const url = document.querySelector('script[type="module"]').src.replace(/lesson\\.js$/, "math.js");
  const { renderMath } = await import(url);
  const made = (html) => { const div = document.createElement("div"); div.innerHTML = html; return div; };
  const browser = made(untypeset);
  renderMath(browser);
  const server = made(served).innerHTML, own = browser.innerHTML;
  if (server === own) return null;
  let i = 0;
  while (i < server.length && server[i] === own[i]) i++;
  return { at: i, server: server.slice(Math.max(0, i - 300), i + 300), browser: own.slice(Math.max(0, i - 300), i + 300) };
}"""


def _server_formulas(page: str) -> list[tuple[str, bool, str]]:
    """(TeX, display, KaTeX markup) of each formula the server typeset, as the page's bytes carry it."""
    found = []
    for m in _SERVER_FORMULA.finditer(page):
        tag, kind, tex = m.groups()
        depth, pos = 1, m.end()
        for close in re.finditer(rf"<(/?){tag}\b", page[m.end():]):
            depth += -1 if close.group(1) else 1
            if depth == 0:
                pos = m.end() + close.start()
                break
        found.append((html.unescape(tex), kind == "display", page[m.end():pos]))
    return found


def _page(url: str) -> str:
    with urllib.request.urlopen(url, timeout=120) as r:
        return r.read().decode()


def test_server_typeset_formulas_are_the_browsers_own(chromium: Any, app_server: str) -> None:
    library = LessonStore(LESSONS).library()
    slugs = [item["slug"] for item in get_json(app_server + "/api/lessons")]
    assert slugs
    for slug in slugs:
        served = _page(f"{app_server}/lessons/{slug}")
        formulas = _server_formulas(served)
        assert formulas, f"{slug}: no formula typeset on the server"
        untypeset = _ARTICLE.search(_lesson_html(library, "", slug))
        article = _ARTICLE.search(served)
        assert untypeset and article
        tab = Tab(chromium, app_server)
        try:
            page = tab.open(f"/lessons/{slug}")
            browser = page.evaluate(TEX_HTML_JS, [[tex, display] for tex, display, _ in formulas])
            differs = page.evaluate(SAME_TREE_JS, [article.group(0), untypeset.group(0)])
        finally:
            tab.close()
        for (tex, _, markup), own in zip(formulas, browser, strict=True):
            assert markup == own, f"{slug}: the server's KaTeX of {tex!r} is not the browser's"
        assert differs is None, f"{slug}: the served article differs from the browser's typesetting: {differs}"
        assert tab.errors == [], (slug, tab.errors)


def test_a_formula_katex_cannot_parse_is_shown_in_its_error_style() -> None:
    page = ('<article class="lesson"><p><span class="math inline">\\frac{</span>, and '
            '<span class="math inline">x^2^3</span>.</p></article>')
    out = ServerMath().typeset_page(page)
    assert not math_spans(out)  # nothing left for the client: both typeset, as errors
    assert out.count('class="katex-error"') == 2 and "color:#cc0000" in out
