"""A page loads uPlot only when it draws charts.

uPlot (``vendor_charts.html``) is a deferred script that ran before the page's own module; a
lesson without a plot or an identification block (``CHART_KINDS``) draws no chart, so its page
is sent without it. KaTeX stays on every lesson page and the workbench; the course page, which
typesets nothing, has neither.
"""

from __future__ import annotations

from lagrangelab.api.routes.pages import CHART_KINDS

UPLOT = "/static/vendor/uplot/uPlot.iife.min.js"
KATEX = "/static/vendor/katex/katex.min.js"


def test_a_lesson_page_has_uplot_exactly_when_its_blocks_draw_charts(client) -> None:
    lessons = [client.get(f"/api/lessons/{item['slug']}").json() for item in client.get("/api/lessons").json()]
    charted = {les["slug"] for les in lessons if any(b["kind"] in CHART_KINDS for b in les["blocks"])}
    assert charted and len(charted) < len(lessons)  # (both kinds of lesson exist)
    for les in lessons:
        page = client.get(f"/lessons/{les['slug']}").text
        assert KATEX in page, les["slug"]
        assert (UPLOT in page) == (les["slug"] in charted), les["slug"]
        assert ("uPlot.min.css" in page) == (les["slug"] in charted), les["slug"]


def test_the_workbench_has_uplot_and_the_course_page_neither(client) -> None:
    workbench = client.get("/workbench").text
    assert UPLOT in workbench and KATEX in workbench
    course = client.get("/").text
    assert UPLOT not in course and KATEX not in course
