"""The instructor's page in headless Chromium (issue 19): axe-core finds no serious or critical
violation on ``/instructor`` signed in, with a class that has students and attempts; the grid
is grouped by lesson with exercises and concept checks apart; the drill-down shows a student's
attempts; the wrong answers say who; a new resume key is shown; the three grade files download.
Students join and answer over HTTP against the same live server, as browsers would."""

from __future__ import annotations

from typing import Any

import httpx
import pytest
from test_class_flow import shot
from test_pages import TIMEOUT_MS, Tab

from classroom import PASSWORD, RIGHT, WRONG, new_class

pytestmark = pytest.mark.browser

EMAIL = "prof@example.edu"



def _students(base: str, code: str) -> None:
    """Ada answers an exercise wrong then right and a concept check; Bob gives the same wrong answer."""
    for name, answers in (("Ada", [WRONG["l01-pendulum-torque"][0], RIGHT["l01-pendulum-torque"]]),
                          ("Bob", [WRONG["l01-pendulum-torque"][0]])):
        with httpx.Client(base_url=base, timeout=60) as c:
            assert c.post("/api/class/join", json={"code": code, "name": name}).status_code == 200
            for answer in answers:
                r = c.post("/api/check", json={"exercise": "l01-pendulum-torque", "answer": answer})
                assert r.status_code == 200, r.text
            concept = next(le["concepts"][0] for le in c.get("/api/lessons").json() if le["concepts"])
            c.post("/api/concept-check", json={"id": concept, "choice": 0})


def _serious(page: Any) -> list[str]:
    from axe_playwright_python.sync_playwright import Axe

    results = Axe().run(page)
    return [f"{v['id']} ({v['impact']}): {v['help']} at {[n['target'] for n in v['nodes']][:3]}"
            for v in results.response["violations"] if v["impact"] in ("serious", "critical")]


def test_the_instructor_page_is_accessible_and_manages_the_class(chromium: Any, class_server: Any) -> None:
    from playwright.sync_api import expect

    app, base = class_server
    code = new_class(app, EMAIL, title="Robot dynamics")
    _students(base, code)
    teacher = Tab(chromium, base, width=1280)
    try:
        page = teacher.open("/instructor")
        page.fill("#signin-form input[name=email]", EMAIL)
        page.fill("#signin-form input[name=password]", PASSWORD)
        page.click("#signin-form button[type=submit]")
        page.locator(f'.class-item[data-code="{code}"] .class-open').click()
        rows = page.locator("#grid tbody tr[data-student]")
        expect(rows).to_have_count(2, timeout=TIMEOUT_MS)

        # grouped by lesson: a colgroup header a lesson, exercises and checks apart, a true legend
        lessons = page.locator('#grid thead th[scope="colgroup"].lesson-col')
        assert lessons.count() >= 2
        assert page.locator("#grid thead th.kind-col.exercise").count() >= 1
        assert page.locator("#grid thead th.kind-col.concept").count() >= 1
        assert "C1 is its first concept check" in page.locator("#legend").inner_text()
        ada = page.locator('#grid tbody tr[data-student]').filter(has_text="Ada")
        expect(ada.locator('td[data-exercise="l01-pendulum-torque"]')).to_have_attribute("data-solved", "1")
        assert ada.locator("td.total-col").first.inner_text().startswith("1/")

        # everything open at once for the audit: settings, admin, deadlines, a student, wrong answers
        for summary in (".settings summary", ".class-admin summary", ".deadlines summary"):
            page.click(summary)
        expect(page.locator("#co-list li")).to_have_count(1)
        ada.locator(".student-button").click()
        attempts = page.locator("#attempt-table tbody tr")
        expect(attempts).to_have_count(3)
        expect(attempts.nth(0)).to_contain_text("l01-pendulum-torque")
        expect(attempts.nth(0)).to_contain_text(WRONG["l01-pendulum-torque"][0])
        page.click('.exercise-button[data-exercise="l01-pendulum-torque"]')
        who = page.locator("#exercise-detail .wrong-answers tbody tr .who")
        expect(who).to_have_count(1)
        expect(who).to_contain_text("Ada")
        expect(who).to_contain_text("Bob")
        shot(page, "instructor-class-1280")
        violations = _serious(page)
        assert violations == [], "\n".join(violations)

        # every button's accessible name is its text (no aria-label that differs from it)
        mismatched = page.evaluate("""() => [...document.querySelectorAll('button[aria-label]')]
            .filter(b => b.getAttribute('aria-label') !== b.textContent.trim()).map(b => b.outerHTML)""")
        assert mismatched == []

        # a new resume key is shown to hand over
        page.click("#reset-key")
        expect(page.locator("#new-key")).to_be_visible()
        assert len(page.locator("#new-key-value").inner_text()) == 19

        # rename from the drill-down; the grid follows
        page.fill("#rename-form input[name=name]", "Ada Lovelace")
        page.click("#rename-form button[type=submit]")
        expect(page.locator("#student-title")).to_have_text("Ada Lovelace")
        expect(page.locator("#grid tbody tr[data-student]").filter(has_text="Ada Lovelace")).to_have_count(1)

        # a deadline in a named time zone
        page.select_option("#assignment-form select[name=slug]", index=1)
        page.fill("#assignment-form input[name=due]", "2027-01-15T23:59")
        page.fill("#assignment-form input[name=time_zone]", "Europe/Berlin")
        page.click("#assignment-form button[type=submit]")
        expect(page.locator("#assignment-table tbody tr")).to_contain_text("2027-01-15 23:59:00+01:00")

        # the three grade files, with the instructor's cookies
        for link, first in (("#grades-link", "student,student_id"), ("#grades-canvas", "Student,ID,SIS User ID"),
                            ("#grades-moodle", "ID number,Full name")):
            response = teacher.context.request.get(base + page.locator(link).get_attribute("href"))
            assert response.ok and response.text().startswith(first), link

        # archive the class and take it out again: the page follows what the server answers
        page.click("#archive")
        expect(page.locator("#archive")).to_have_text("Unarchive class")
        page.click("#archive")
        expect(page.locator("#archive")).to_have_text("Archive class")

        # a keyboard reaches the grid's column buttons and opens one with Enter
        button = page.locator('.exercise-button[data-exercise="l01-pendulum-torque"]')
        button.focus()
        page.keyboard.press("Enter")
        expect(page.locator("#exercise-detail")).to_be_visible()
        # (the one 401 is /api/instructor/me before signing in)
        assert [e for e in teacher.errors if "401" not in e] == [] and teacher.foreign_requests() == []
    finally:
        teacher.close()
