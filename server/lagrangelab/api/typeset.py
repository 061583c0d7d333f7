"""The lesson text's formulas typeset on the server, once per rendered page, by the app's own KaTeX.

A lesson page's text carries its formulas as TeX in math elements (``lessons/markdown.py``:
``<span class="math inline">…</span>``, ``<span|div class="math display">…``), which the browser
typesets with KaTeX (``web/js/math.js: typesetElement``). :class:`ServerMath` does the same on
the server: it runs ``web/vendor/katex/katex.min.js`` itself in QuickJS (the ``quickjs``
package), with ``math.js``'s own ``OPTIONS`` read from that file, and writes each formula as
``typesetElement`` leaves it in the page:

* ``data-tex`` = the TeX, the element's content = ``katex.renderToString(tex, {...OPTIONS,
  displayMode})`` (the same string ``math.js: texHTML`` gives), ``data-rendered="1"``, so the
  client's ``PENDING_MATH`` skips it;
* ``keepPunctuation``: an inline formula of at most 30 characters (UTF-16 units, as JavaScript
  counts) followed by ``.,;:!?)]`` is wrapped with that punctuation in ``<span class="nowrap">``.

A formula KaTeX cannot parse comes out as the client shows it (``throwOnError: false``: its
``katex-error`` span); one whose rendering throws anyway, or a page whose typesetting fails or
exceeds :data:`TIME_LIMIT_S`, is left as TeX for the client to typeset as before: never an error
answer. ``tests/browser/test_server_math.py`` holds the markup equal to the browser's own.
"""

from __future__ import annotations

import html
import logging
import re
import threading
from typing import Any

from lagrangelab.app.resources import web_dir

__all__ = ["ServerMath", "TIME_LIMIT_S", "math_spans"]

log = logging.getLogger(__name__)

#: CPU seconds one page's typesetting may take in QuickJS (the heaviest lesson needs about 0.5 s)
TIME_LIMIT_S = 20.0
#: what keepPunctuation (math.js) moves into the no-wrap span, and the longest TeX it does it for
_PUNCTUATION = re.compile(r"[.,;:!?)\]]+")
_NOWRAP_MAX = 30
#: a math element of the rendered lesson text (its TeX is escaped, so it holds no "<")
_MATH = re.compile(r'<(span|div) class="math (inline|display)">([^<]*)</\1>')
_OPTIONS = re.compile(r"^const OPTIONS = \{[^;\n]*\};$", re.M)
_ARTICLE = re.compile(r'<article class="lesson">.*</article>', re.S)

_RENDER_ALL = """
function renderAll(items) {
  return items.map(([tex, display]) => {
    try { return katex.renderToString(tex, { ...OPTIONS, displayMode: display }); } catch (e) { return null; }
  });
}
"""


def math_spans(page: str) -> list[re.Match]:
    """The math elements of a page's lesson article, in page order."""
    article = _ARTICLE.search(page)
    return list(_MATH.finditer(page, article.start(), article.end())) if article else []


def _js_length(text: str) -> int:
    return len(text.encode("utf-16-le")) // 2


class ServerMath:
    """KaTeX in a QuickJS context, made on first use (one per app: ``RenderedPages`` keeps it)."""

    def __init__(self) -> None:
        self._function: Any = None
        self._failed = False
        self._lock = threading.Lock()

    def _render_all(self) -> Any:
        with self._lock:
            if self._function is None and not self._failed:
                try:
                    import quickjs

                    source = (web_dir() / "vendor" / "katex" / "katex.min.js").read_text(encoding="utf-8")
                    options = _OPTIONS.search((web_dir() / "js" / "math.js").read_text(encoding="utf-8"))
                    if options is None:
                        raise ValueError("web/js/math.js has no one-line `const OPTIONS = {…};`")
                    function = quickjs.Function("renderAll", "var window = globalThis, self = globalThis;\n"
                                                + source + "\n" + options.group(0) + _RENDER_ALL)
                    function.set_time_limit(TIME_LIMIT_S)
                    self._function = function
                except Exception:  # no quickjs, no KaTeX file: the browser typesets, as before
                    log.exception("server-side KaTeX unavailable; formulas are typeset in the browser")
                    self._failed = True
            return self._function

    def render(self, items: list[tuple[str, bool]]) -> list[str | None]:
        """KaTeX's HTML of each ``(tex, display)``; ``None`` where it could not be made."""
        render_all = self._render_all()
        if render_all is None or not items:
            return [None] * len(items)
        try:
            out = render_all([[tex, display] for tex, display in items])
        except Exception:  # a time or memory limit, a crash of the engine: the browser typesets
            log.exception("server-side KaTeX failed on %d formulas", len(items))
            return [None] * len(items)
        if not isinstance(out, list) or len(out) != len(items):
            return [None] * len(items)
        return [s if isinstance(s, str) else None for s in out]

    def typeset_page(self, page: str, limit: int | None = None) -> str:
        """``page`` with the formulas of its lesson article typeset (the first ``limit`` of them,
        or all), each as ``math.js: typesetElement`` leaves it; the rest left as TeX."""
        spans = math_spans(page)[:limit]
        rendered = self.render([(html.unescape(m.group(3)), m.group(2) == "display") for m in spans])
        parts: list[str] = []
        pos = 0
        for m, markup in zip(spans, rendered, strict=True):
            if markup is None:
                continue
            tag, kind, escaped = m.groups()
            parts.append(page[pos:m.start()])
            element = (f'<{tag} class="math {kind}" data-tex="{html.escape(html.unescape(escaped))}" '
                       f'data-rendered="1">{markup}</{tag}>')
            pos = m.end()
            punct = _PUNCTUATION.match(page, pos)
            if kind == "inline" and punct and _js_length(html.unescape(escaped)) <= _NOWRAP_MAX:
                element = f'<span class="nowrap">{element}{punct.group(0)}</span>'
                pos = punct.end()
            parts.append(element)
        parts.append(page[pos:])
        return "".join(parts)

