"""The HTML pages: the course (``/``), a lesson (``/lessons/{slug}``), the workbench and ``/instructor``.

Templates are plain HTML files in ``web/`` with ``{{name}}`` placeholders, filled by string
substitution (values HTML-escaped unless the name ends in ``_html``). The lesson's text is
rendered into the page on the server, so it reads (and prints) without JavaScript; the live
blocks are built in the browser by ``web/js/lesson.js`` from the JSON embedded in the page.
Static files (``/static/…``) are mounted by ``app.py`` from ``web/``; the templates name them by
hashed URLs (``{{v}}`` is :func:`~lagrangelab.api.assets.asset_version`; see ``api/assets.py``).
"""

from __future__ import annotations

import html
import json
import re
from functools import cache
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, Response

from lagrangelab.api.assets import asset_version, bundle_url, versioned
from lagrangelab.api.compression import cached_response
from lagrangelab.api.deps import LessonsDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.app.resources import web_dir
from lagrangelab.core.errors import ModelError
from lagrangelab.lessons.loader import LessonLibrary

router = APIRouter(include_in_schema=False, route_class=OneHopRoute)

HTML = "text/html; charset=utf-8"
_PLACEHOLDER = re.compile(r"\{\{\s*([a-z_]+)\s*\}\}")


@cache
def _template(name: str, mtime_ns: int) -> str:
    return (web_dir() / name).read_text(encoding="utf-8")


#: page template → its module script in web/js/, whether it needs KaTeX (``vendor.html``) and
#: whether it draws charts (uPlot, ``vendor_charts.html``; a lesson page: when its blocks do,
#: :data:`CHART_KINDS`).
PAGES: dict[str, tuple[str | None, bool, bool]] = {
    "index.html": ("course.js", False, False),
    "lesson.html": ("lesson.js", True, False),
    "workbench.html": ("workbench.js", True, True),
    "instructor.html": ("instructor.js", False, False),
    "page.html": (None, False, False),
}
#: the lesson blocks that draw charts (web/js/plot_block.js, a control plot included, and
#: identify_block.js): a lesson without one is sent without uPlot, whose 50 kB a page evaluated
#: before its own module ran
CHART_KINDS = frozenset({"plot", "identify"})
DESCRIPTION = "Robot dynamics by the Euler-Lagrange method, with live derivations, exercises and simulations."


def render_page(name: str, **values: Any) -> str:
    """Fill ``web/<name>``: ``{{x}}`` gets ``values['x']`` escaped, ``{{x_html}}`` it as is.

    A page of :data:`PAGES` gets the shared ``head.html`` (with its script and, when needed,
    ``vendor.html`` and ``vendor_charts.html``: ``charts`` in ``values`` says so for a lesson)
    and ``header.html`` (``nav`` names the current section). Its script is one bundled module
    unless ``bundled`` is false (the setting ``bundle_modules``: see :func:`_script_html`).
    """
    path = web_dir() / name
    text = _template(name, path.stat().st_mtime_ns)
    root = values.get("root", "")
    values.setdefault("v", asset_version())
    if name in PAGES:
        script, katex, charts = PAGES[name]
        vendor = (render_page("vendor.html", root=root) if katex else "") + (
            render_page("vendor_charts.html", root=root) if values.get("charts", charts) else "")
        title = values.get("title")
        values.setdefault("head_html", render_page(
            "head.html", root=root,
            title=f"{title} · Lagrange Lab" if title else "Lagrange Lab · Robot dynamics by the Euler–Lagrange method",
            description=values.get("summary") or DESCRIPTION,
            early_html=values.get("early_html", ""),
            vendor_html=vendor,
            script_html=_script_html(root, script, bundled=values.get("bundled", True)) if script else "",
        ))
        values.setdefault("header_html", render_page("header.html", root=root,
                                                     **{f"nav_{values.get('nav', '')}": "page"}))

    def fill(match: re.Match) -> str:
        key = match.group(1)
        value = values.get(key, "")
        return str(value) if key.endswith("_html") else html.escape(str(value))

    return _PLACEHOLDER.sub(fill, text)


_IMPORT = re.compile(r'^\s*(?:import|export)\b[^;]*?\bfrom\s+"\./([\w-]+\.js)"', re.M)


@cache
def _imports(script: str, mtime_ns: int) -> tuple[str, ...]:
    """The modules ``web/js/<script>`` imports itself (``from "./x.js"``)."""
    return tuple(_IMPORT.findall((web_dir() / "js" / script).read_text(encoding="utf-8")))


def module_graph(script: str) -> list[str]:
    """Every module of ``web/js/`` that ``script`` imports, directly or not (breadth first)."""
    seen: list[str] = []
    queue = [script]
    while queue:
        path = web_dir() / "js" / queue.pop(0)
        for name in _imports(path.name, path.stat().st_mtime_ns):
            if name != script and name not in seen:
                seen.append(name)
                queue.append(name)
    return seen


def _script_html(root: str, script: str, *, bundled: bool = True) -> str:
    """The page's module script: ``bundled``, the one module made of its whole module graph
    (``api/module_bundle.py``) by its hashed URL; else the script by its hashed URL and a
    ``modulepreload`` link for each module it imports, so that the browser fetches the whole
    graph at once instead of level by level (for development: each module is its own file)."""
    if bundled:
        return f'<script type="module" src="{html.escape(bundle_url(root, script))}"></script>'
    tags = [f'<link rel="modulepreload" href="{html.escape(versioned(root, "js/" + m, folder=True))}">'
            for m in module_graph(script)]
    tags.append(f'<script type="module" src="{html.escape(versioned(root, "js/" + script, folder=True))}"></script>')
    return "\n".join(tags)


def _json_for_script(data: Any) -> str:
    """JSON safe inside ``<script type="application/json">`` (no ``</script>`` can close it)."""
    return json.dumps(data).replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _root(request: Request) -> str:
    return (request.scope.get("root_path") or "").rstrip("/")


def _bundled(request: Request) -> bool:
    """Whether the app's pages load their module graph as one bundle (``bundle_modules``)."""
    return request.app.state.settings.bundle_modules


def _course_html(library: LessonLibrary, root: str) -> str:
    items = []
    for les in library.ordered():
        exercises = [b["id"] for b in les.blocks if b["kind"] == "exercise"]
        number = (f'<span class="lesson-number">{les.order}</span>' if les.kind == "lesson" else
                  '<span class="lesson-number reference" aria-label="reference page">§</span>')
        items.append(
            f'<li class="lesson-item" data-slug="{html.escape(les.slug)}" data-kind="{les.kind}" '
            f'data-exercises="{html.escape(json.dumps(exercises))}">'
            f'<a class="lesson-link" href="{root}/lessons/{html.escape(les.slug)}">'
            f'{number}'
            f'<span class="lesson-title">{html.escape(les.title)}</span></a>'
            f'<p class="lesson-summary">{html.escape(les.summary)}</p>'
            + (f'<p class="lesson-progress" aria-live="polite">{len(exercises)} exercise'
               f'{"" if len(exercises) == 1 else "s"}</p></li>' if les.kind == "lesson" else
               '<p class="lesson-progress">Reference page: symbols, frames, angles and indices</p></li>')
        )
    return "\n".join(items) or '<li class="empty">No lessons yet: add Markdown files to lessons/.</li>'


def _problems_html(library: LessonLibrary) -> str:
    errors = library.errors
    if not errors:
        return ""
    rows = "".join(
        f"<li><code>{html.escape(e.file)}:{e.line}</code> {html.escape(e.message)}</li>" for e in errors
    )
    return (f'<details class="problems"><summary>{len(errors)} problem{"s" if len(errors) != 1 else ""} '
            f'in the lesson files (for the instructor)</summary><ul>{rows}</ul></details>')


def _not_found(root: str, slug: str) -> HTMLResponse:
    body = render_page("page.html", root=root, title="Lesson not found", content_html=(
        f'<h1>Lesson not found</h1><p>There is no lesson “{html.escape(slug[:80])}”. '
        f'<a href="{root}/">Back to the course</a>.</p>'))
    return HTMLResponse(body, status_code=404)


class RenderedPages:
    """One app's rendered pages (``app.state.pages``, made by ``create_app``) by (page, root path,
    slug), valid for one lesson library (re-read on change). The library itself is kept, not its
    id, so that a new library can never pass for the old one."""

    def __init__(self, limit: int = 256) -> None:
        self.limit = limit
        self.library: LessonLibrary | None = None
        self.pages: dict[tuple[str, str, str], bytes] = {}

    def get(self, library: LessonLibrary, key: tuple[str, str, str], render: Any) -> bytes:
        """``render()`` once per lesson library and key, as UTF-8: pages are the same for every
        student (progress lives in the browser), so a class opening a lesson at once costs one
        rendering (and, sent by :func:`~lagrangelab.api.compression.cached_response`, one gzip)."""
        if self.library is not library:
            self.pages.clear()
            self.library = library
        page = self.pages.get(key)
        if page is None:
            if len(self.pages) >= self.limit:
                self.pages.clear()
            page = self.pages[key] = render().encode()
        return page


def _rendered(request: Request) -> RenderedPages:
    return request.app.state.pages


@router.get("/", response_class=HTMLResponse)
async def read_course(request: Request, lessons: LessonsDep) -> Response:
    """The course: every lesson in order, with the student's progress (from localStorage)."""
    root = _root(request)
    library = lessons.library()
    return cached_response(request, _rendered(request).get(library, ("course", root, ""), lambda: render_page(
        "index.html", root=root, nav="course", bundled=_bundled(request), lessons_html=_course_html(library, root),
        problems_html=_problems_html(library))), HTML)


@router.get("/lessons/{slug:path}", response_class=HTMLResponse)
async def read_lesson_page(slug: str, request: Request, lessons: LessonsDep) -> Response:
    """One lesson page: the text rendered on the server, the live blocks built in the browser."""
    root = _root(request)
    library = lessons.library()
    try:
        library.get(slug)
    except ModelError:
        return _not_found(root, slug)
    page = _rendered(request).get(library, ("lesson", root, slug), lambda: _lesson_html(library, root, slug, bundled=_bundled(request)))
    return cached_response(request, page, HTML)


def _lesson_html(library: LessonLibrary, root: str, slug: str, *, bundled: bool = True) -> str:
    lesson = library.get(slug)
    ordered = library.ordered()
    i = ordered.index(lesson)
    prev_html = (f'<a rel="prev" href="{root}/lessons/{ordered[i - 1].slug}">← {html.escape(ordered[i - 1].title)}</a>'
                 if i > 0 else f'<a href="{root}/">← The course</a>')
    next_html = (f'<a rel="next" href="{root}/lessons/{ordered[i + 1].slug}">{html.escape(ordered[i + 1].title)} →</a>'
                 if i + 1 < len(ordered) else f'<a href="{root}/workbench">The workbench →</a>')
    data = lesson.to_json()
    goals = "".join(f"<li>{g}</li>" for g in data["goals_html"])
    problems = "".join(f"<li><code>{html.escape(e.file)}:{e.line}</code> {html.escape(e.message)}</li>"
                       for e in lesson.errors)
    kicker = (f"Lesson {lesson.order} of {len(library.numbered())}" if lesson.kind == "lesson"
              else "Reference")
    references = [r for r in library.references() if r is not lesson]
    reference_html = ("" if not references else
                      '<p class="reference-links">Symbols, frames and conventions: ' + ", ".join(
                          f'<a href="{root}/lessons/{html.escape(r.slug)}">{html.escape(r.title)}</a>'
                          for r in references) + ".</p>")
    prerequisites_html = ("" if not lesson.prerequisites_html else
                          '<section class="prerequisites" aria-label="Before this lesson"><h2>Before this lesson</h2>'
                          "<ul>" + "".join(f"<li>{p}</li>" for p in lesson.prerequisites_html) + "</ul></section>")
    body = lesson.html.replace('src="/static/', f'src="{root}/static/').replace('href="/static/', f'href="{root}/static/')
    return render_page(
        "lesson.html", root=root, nav="course", bundled=bundled, title=lesson.title, summary=lesson.summary, kicker=kicker,
        goals_title="After this lesson you can" if lesson.kind == "lesson" else "On this page you can",
        reference_html=reference_html, prerequisites_html=prerequisites_html,
        goals_html=goals, body_html=body, prev_html=prev_html,
        next_html=next_html, data_html=_json_for_script({"slug": lesson.slug, "blocks": data["blocks"]}),
        charts=any(b["kind"] in CHART_KINDS for b in data["blocks"]),
        early_html=_early_html(root, data["blocks"]),
        problems_html=(f'<details class="problems" open><summary>Problems in {html.escape(lesson.file)}</summary>'
                       f"<ul>{problems}</ul></details>") if problems else "",
    )


def _early_html(root: str, blocks: list[dict]) -> str:
    """The models of the open (ungated) derive blocks, and ``early_derivations.js`` as an async
    module right after them: it posts them to ``/api/derive`` while the page's other scripts load
    (``lesson.js`` then takes those requests instead of making its own). Empty without any."""
    models = [b["model"] for b in blocks if b["kind"] == "derive" and b.get("model")
              and not b.get("gate") and not b.get("error")]
    if not models:
        return ""
    src = html.escape(versioned(root, "js/early_derivations.js", folder=True))
    return (f'<script type="application/json" id="lesson-derivations">{_json_for_script(models)}</script>\n'
            f'<script async fetchpriority="high" src="{src}"></script>\n')


#: the KaTeX fonts of a derivation's first formulas (its upright text and italic letters)
FIRST_FONTS = ("KaTeX_Main-Regular.woff2", "KaTeX_Math-Italic.woff2")


def _font_preloads(root: str) -> str:
    """``<link rel="preload">`` of :data:`FIRST_FONTS`, for a page that typesets nothing until a
    derivation arrives (the workbench): without it the browser asks for the fonts only when the
    first steps are typeset, lays the steps out in a fallback font, and again once the fonts
    come (issue 22: asked at 81 ms after the click, there at 154 ms, the worker and its printer
    holding both cores). The URLs are the ones ``katex.min.css`` names (no version)."""
    return "".join(f'<link rel="preload" as="font" type="font/woff2" crossorigin '
                   f'href="{html.escape(root)}/static/vendor/katex/fonts/{name}">\n' for name in FIRST_FONTS)


@router.get("/workbench", response_class=HTMLResponse)
def read_workbench(request: Request) -> HTMLResponse:
    """The workbench: define a model, derive it step by step, simulate it, export it."""
    root = _root(request)
    return HTMLResponse(render_page("workbench.html", root=root, nav="workbench", title="Workbench",
                                    bundled=_bundled(request), early_html=_font_preloads(root)))


@router.get("/instructor", response_class=HTMLResponse)
def read_instructor_page(request: Request) -> HTMLResponse:
    """The instructor's page: sign in, classes, the live grid, grades and wrong answers
    (everything it shows comes from ``/api/instructor/…``; the page itself is the same for all)."""
    return HTMLResponse(render_page("instructor.html", root=_root(request), nav="instructor", title="Instructor",
                                    bundled=_bundled(request)),
                        headers={"cache-control": "no-store"})
