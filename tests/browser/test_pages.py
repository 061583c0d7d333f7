"""The course, the lesson pages and the workbench in headless Chromium.

Every lesson that ``GET /api/lessons`` lists must load with its math rendered by KaTeX, its
live derivations and plots filled in, no console error, and no request leaving 127.0.0.1
(KaTeX, its fonts and uPlot are served by the app). An exercise is answered wrongly, then
rightly (its intended answer is read from the lesson file, not from the app), and the progress
survives a reload; a slider re-runs its simulation; the workbench derives a model edited in
its form.
"""

from __future__ import annotations

import json
import re
import urllib.request
from pathlib import Path
from typing import Any

import pytest
import yaml

pytestmark = pytest.mark.browser

LESSONS = Path(__file__).resolve().parents[2] / "lessons"
TIMEOUT_MS = 90_000


def get_json(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=60) as r:
        return json.loads(r.read())


class Tab:
    """A fresh browser context and page that records console errors and every request."""

    def __init__(self, chromium: Any, base: str, width: int = 1280) -> None:
        self.base = base
        self.context = chromium.new_context(viewport={"width": width, "height": 900}, accept_downloads=True)
        self.page = self.context.new_page()
        self.page.set_default_timeout(TIMEOUT_MS)
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.errors.append(f"console: {m.text}") if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"page error: {e}"))
        #: how many times this tab navigated, and when each request started (by that count): a
        #: request the tab's own navigation cut short (a live block's simulation still running
        #: when the test reloads or leaves the page) is no error of the page
        self._navigations = 0
        self._started: dict[Any, int] = {}
        self.context.on("request", self._request)
        self.context.on("requestfailed", self._failed)

    def _request(self, request: Any) -> None:
        self.requests.append(request.url)
        self._started[request] = self._navigations

    def _failed(self, request: Any) -> None:
        if request.failure == "net::ERR_ABORTED" and self._started.get(request, self._navigations) < self._navigations:
            return  # (cut short by this tab's navigation since it started)
        self.errors.append(f"request failed: {request.url} {request.failure}")

    def open(self, path: str) -> Any:
        self._navigations += 1
        self.page.goto(self.base + path, wait_until="load")
        self.page.wait_for_selector("html[data-ready]")
        return self.page

    def reload(self) -> Any:
        """The page loaded again (its requests still running cut short: not errors)."""
        self._navigations += 1
        self.page.reload()
        self.page.wait_for_selector("html[data-ready]")
        return self.page

    def foreign_requests(self) -> list[str]:
        origins = (self.base + "/", self.base.replace("http://", "ws://") + "/", "data:", "blob:", "about:")
        return [u for u in self.requests if not u.startswith(origins)]

    def close(self) -> None:
        self.context.close()


@pytest.fixture()
def tab(chromium: Any, app_server: str):
    t = Tab(chromium, app_server)
    yield t
    t.close()


def settle(page: Any) -> None:
    """Wait until no live derivation is still deriving and no plot, recursion or identification is computing."""
    from playwright.sync_api import expect

    expect(page.locator('.live-derive .status[data-kind="info"]:not([hidden])')).to_have_count(0, timeout=TIMEOUT_MS)
    expect(page.locator(".live-block[aria-busy]")).to_have_count(0, timeout=TIMEOUT_MS)


#: how many formulas on the screen are not typeset (web/js/typeset.js typesets what is on or near
#: the screen, and the rest as the reader scrolls to it)
UNTYPESET_ON_SCREEN_JS = """() => [...document.querySelectorAll('.tex-later, .math:not([data-rendered])')].filter((e) => {
  const r = e.getBoundingClientRect();
  return (r.width || r.height) && r.bottom > 0 && r.top < innerHeight;
}).length"""


def read_through(page: Any) -> None:
    """Once its derivations are in, scroll the page from the top to the bottom a screen at a time,
    as a reader does: each screen drawn and its math typeset before the next; then every live
    block (the plots started on the way) settled."""
    settle(page)
    y = 0
    while True:
        page.evaluate("y => window.scrollTo(0, y)", y)
        page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        page.wait_for_function(f"() => ({UNTYPESET_ON_SCREEN_JS})() === 0")
        height, screen = page.evaluate("() => [document.documentElement.scrollHeight, window.innerHeight]")
        if y + screen >= height:
            break
        y += screen
    settle(page)


@pytest.mark.reference  # 35-58 s of the default run; every lesson page, its math and its requests
def test_every_lesson_loads_with_math_and_nothing_from_elsewhere(tab: Tab, app_server: str) -> None:
    lessons = get_json(app_server + "/api/lessons")
    assert lessons, "no lessons are served"
    course = tab.open("/")
    assert course.locator(".lesson-item").count() == len(lessons)
    for lesson in lessons:
        page = tab.open(f"/lessons/{lesson['slug']}")
        read_through(page)
        assert page.locator(".katex").count() > 0, f"{lesson['slug']}: no rendered math"
        assert page.locator(".math:not([data-rendered]), .tex-later").count() == 0, f"{lesson['slug']}: math left as TeX"
        problems = page.locator('.live-error, .status[data-kind="error"], .problems').all_inner_texts()
        assert not problems, f"{lesson['slug']}: {problems}"
        assert page.locator(".live-block").count() == page.locator(".live").count()
        if lesson.get("kind", "lesson") == "lesson":  # every lesson links to the notation page
            assert page.locator('.reference-links a[href$="/lessons/notation"]').count() == 1, lesson["slug"]
        for img in page.locator("figure.figure img").all():  # each figure is drawn, with alt text
            img.scroll_into_view_if_needed()
            page.wait_for_function("i => i.complete && i.naturalWidth > 0", arg=img.element_handle())
            assert len(img.get_attribute("alt")) > 40
    assert tab.errors == []
    assert tab.foreign_requests() == []
    fonts = [u for u in tab.requests if u.endswith(".woff2")]
    assert fonts and all(u.startswith(app_server + "/static/vendor/katex/fonts/") for u in fonts)


def first_exercise() -> tuple[str, dict]:
    """The first exercise of the course with its intended answer, read from the lesson file."""
    for slug in yaml.safe_load((LESSONS / "index.yaml").read_text())["lessons"]:
        (path,) = [p for p in LESSONS.glob("*.md") if re.fullmatch(rf"\d+-{re.escape(slug)}\.md", p.name)]
        for m in re.finditer(r"^```exercise[ \t]*\n(.*?)^```", path.read_text(), re.M | re.S):
            body = yaml.safe_load(m.group(1))
            if body.get("answer") and body.get("id"):
                return slug, body
    pytest.fail("no lesson has an exercise with an intended answer (the course ships several)")


def test_exercise_round_trip_keeps_progress(tab: Tab) -> None:
    from playwright.sync_api import expect

    slug, exercise = first_exercise()
    page = tab.open(f"/lessons/{slug}")
    block = page.locator(f'.live[data-id="{exercise["id"]}"]')
    answer_box = block.locator("input.answer")
    feedback = block.locator(".feedback")
    answer_box.fill(f"-({exercise['answer']})")
    block.locator("button[type=submit]").click()
    expect(feedback).to_have_attribute("data-kind", "wrong")
    assert "sign" in feedback.inner_text().lower()
    assert not block.evaluate("n => n.classList.contains('solved')")
    answer_box.fill(str(exercise["answer"]))
    answer_box.press("Enter")  # the keyboard works as well as the button
    expect(feedback).to_have_attribute("data-kind", "correct")
    expect(block.locator(".badge")).to_be_visible()
    page = tab.reload()
    block = page.locator(f'.live[data-id="{exercise["id"]}"]')
    expect(block).to_have_class(re.compile(r"\bsolved\b"))
    assert block.locator("input.answer").input_value() == str(exercise["answer"])
    stored = json.loads(page.evaluate("localStorage.getItem('lagrangelab:progress')"))
    assert exercise["id"] in stored[slug]
    course = tab.open("/")
    progress = course.locator(f'.lesson-item[data-slug="{slug}"] .lesson-progress').inner_text()
    assert progress.startswith("1 of "), progress
    assert tab.errors == [] and tab.foreign_requests() == []


def first_simulation_plot(app_server: str) -> tuple[str, dict]:
    for lesson in get_json(app_server + "/api/lessons"):
        for block in get_json(f"{app_server}/api/lessons/{lesson['slug']}")["blocks"]:
            if block["kind"] == "plot" and block.get("plot_kind") in ("simulate", "energy") and block.get("sliders"):
                return lesson["slug"], block
    pytest.fail("no lesson has a simulation plot with a slider (the course ships several)")


def test_slider_reruns_the_simulation(tab: Tab, app_server: str) -> None:
    from playwright.sync_api import expect

    probe = urllib.request.Request(app_server + "/api/simulate", data=b"{}", headers={"Content-Type": "application/json"})
    try:
        urllib.request.urlopen(probe, timeout=30)
    except urllib.error.HTTPError as err:  # an empty body is refused, but the route must exist
        assert err.code not in (404, 405), f"POST /api/simulate answered {err.code}"
    slug, block = first_simulation_plot(app_server)
    page = tab.open(f"/lessons/{slug}")
    plot = page.locator(f'.live[data-id="{block["id"]}"]')
    plot.scroll_into_view_if_needed()  # its simulation runs when it comes near the screen
    expect(plot).to_have_attribute("data-checksum", re.compile(r"."))
    expect(plot.locator(".u-over")).to_have_count(1)  # uPlot drew a chart
    before = plot.get_attribute("data-checksum")
    slider = plot.locator("input[type=range]").first
    slider.focus()
    slider.press("End")  # keyboard: the slider jumps to its maximum
    expect(plot).not_to_have_attribute("data-checksum", before)
    assert plot.locator("output").first.inner_text() != ""
    assert tab.errors == [] and tab.foreign_requests() == []


def test_control_plot_gain_slider_reruns_the_controller(tab: Tab, app_server: str) -> None:
    """A control plot's gain slider (the `{name}` places of its controller) runs it again: the
    plotted q changes and the slider's output shows the new gain."""
    from playwright.sync_api import expect

    slug, block = next(((lesson["slug"], b) for lesson in get_json(app_server + "/api/lessons")
                        for b in get_json(f"{app_server}/api/lessons/{lesson['slug']}")["blocks"]
                        if b["kind"] == "plot" and b.get("plot_kind") == "control"), (None, None))
    assert block is not None, "no lesson has a control plot (the control lesson has several)"
    page = tab.open(f"/lessons/{slug}")
    plot = page.locator(f'.live[data-id="{block["id"]}"]')
    plot.scroll_into_view_if_needed()
    expect(plot).to_have_attribute("data-checksum", re.compile(r"."))
    before = plot.get_attribute("data-checksum")
    slider = plot.locator(".slider-group input[type=range]").first
    shown = plot.locator(".slider-group output").first.inner_text()
    slider.focus()
    slider.press("End")
    expect(plot).not_to_have_attribute("data-checksum", before)
    assert plot.locator(".slider-group output").first.inner_text() != shown
    assert tab.errors == [] and tab.foreign_requests() == []


def test_phase_portraits_draw_one_curve_per_initial_state(tab: Tab, app_server: str) -> None:
    from playwright.sync_api import expect

    phase = [(lesson["slug"], block) for lesson in get_json(app_server + "/api/lessons")
             for block in get_json(f"{app_server}/api/lessons/{lesson['slug']}")["blocks"]
             if block["kind"] == "plot" and block.get("plot_kind") == "phase"]
    assert phase, "no lesson has a phase portrait"
    slug = phase[0][0]
    page = tab.open(f"/lessons/{slug}")
    sums = []
    for _, block in [p for p in phase if p[0] == slug]:
        plot = page.locator(f'.live[data-id="{block["id"]}"]')
        plot.scroll_into_view_if_needed()  # its simulation runs when it comes near the screen
        expect(plot).to_have_attribute("data-curves", str(len(block["q0"])))
        expect(plot.locator(".u-over")).to_have_count(1)
        sums.append(plot.get_attribute("data-checksum"))
    assert len(set(sums)) == len(sums), "different integrators must draw different curves"
    plot = page.locator(f'.live[data-id="{phase[0][1]["id"]}"]')
    before = plot.get_attribute("data-checksum")
    slider = plot.locator("input[type=range]").first
    slider.focus()
    slider.press("Home")
    expect(plot).not_to_have_attribute("data-checksum", before)
    assert tab.errors == [] and tab.foreign_requests() == []


def test_inverse_dynamics_plot_misses_with_a_heavier_robot_and_feedback_pulls_it_back(tab: Tab, app_server: str) -> None:
    from playwright.sync_api import expect

    found = [(lesson["slug"], block) for lesson in get_json(app_server + "/api/lessons")
             for block in get_json(f"{app_server}/api/lessons/{lesson['slug']}")["blocks"]
             if block["kind"] == "plot" and block.get("plot_kind") == "inverse" and block.get("gains")]
    assert found, "no lesson has an inverse-dynamics plot with feedback gains"
    slug, block = found[0]
    page = tab.open(f"/lessons/{slug}")
    plot = page.locator(f'.live[data-id="{block["id"]}"]')
    plot.scroll_into_view_if_needed()  # its simulation runs when it comes near the screen
    expect(plot.locator(".u-over")).to_have_count(2)  # the motion and the torques
    expect(plot).to_have_attribute("data-max-error", re.compile(r"."))
    assert float(plot.get_attribute("data-max-error")) < 1e-4  # the robot is the model: it tracks
    sliders = plot.locator("input[type=range]")
    assert sliders.count() == len(block["sliders"]) + 2

    def error_after_end(k: int) -> float:
        """Slider k to its maximum (keyboard); the largest tracking error of the new run."""
        before = plot.get_attribute("data-updated")
        sliders.nth(k).focus()
        sliders.nth(k).press("End")
        expect(plot).not_to_have_attribute("data-updated", before)
        expect(plot).not_to_have_attribute("aria-busy", "true")
        return float(plot.get_attribute("data-max-error"))

    heavy = error_after_end(0)  # the robot's parameter (its mass) to the maximum
    assert heavy > 0.1, heavy
    n = len(block["sliders"])
    error_after_end(n)  # kp
    closed = error_after_end(n + 1)  # kd
    assert closed < heavy / 5, (heavy, closed)
    assert "tracking error" in plot.locator(".status").inner_text()
    assert tab.errors == [] and tab.foreign_requests() == []


def test_workbench_derives_a_model_edited_in_the_form(tab: Tab) -> None:
    from playwright.sync_api import expect

    page = tab.open("/workbench")
    page.select_option("#preset", "pendulum")
    # the page starts on the pendulum too: wait for the preset's own load, which replaces the form
    expect(page.locator("#model-form")).not_to_have_attribute("aria-busy", "true")
    expect(page.locator("#coordinates")).to_have_value("theta")
    # add a torsional spring through the form: a parameter k and an extra potential
    page.click("#add-parameter")
    name = page.locator("#parameters .param-row").last.locator("input").first
    name.fill("k")
    name.press("Tab")
    page.locator("#parameters .param-row").last.locator("input").nth(1).fill("2.5")
    page.fill("#potential", "k*theta**2/2")
    model = json.loads(page.input_value("#json"))  # the JSON editor follows the form
    assert model["parameters"]["k"] == 2.5 and model["potential"] == "k*theta**2/2"
    page.click("#derive")
    steps = page.locator("#derivation .step")
    expect(steps.first).to_be_visible()
    expect(page.locator("#run-message")).to_have_attribute("data-kind", "ok")  # every step has arrived
    assert steps.count() >= 15
    # the steps were streamed: each shown as the server had it (issue 22)
    assert any(u.startswith(tab.base + "/api/derive?stream=true") for u in tab.requests), tab.requests
    # the step's equations (its text carries math too): the equation list's first entry
    step = page.locator('#derivation [data-step="euler_lagrange"]')
    step.scroll_into_view_if_needed()  # typeset once on (or near) the screen
    equation = step.locator("li.equation annotation").first.text_content()
    # tau = m l^2 theta'' + g l m sin(theta) + k theta: the spring term is there
    assert "k" in equation and "\\theta" in equation and "\\ddot" in equation, equation
    # the exports download as files generated from this model
    with page.expect_download() as download:
        page.click("#export-python")
    assert download.value.suggested_filename == "pendulum_dynamics.py"
    source = Path(download.value.path()).read_text()
    assert "def mass_matrix(q, params=None):" in source and "'k': 2.5" in source
    with page.expect_download() as download:
        page.click("#export-latex")
    assert download.value.suggested_filename == "pendulum.tex"
    assert "\\begin{document}" in Path(download.value.path()).read_text()
    # and the JSON editor drives the form back
    model["coordinates"] = ["phi"]
    page.fill("#json", json.dumps(model))
    expect(page.locator("#coordinates")).to_have_value("phi")
    assert tab.errors == [] and tab.foreign_requests() == []


def test_workbench_inverse_dynamics_replays_on_a_heavier_robot_with_feedback(tab: Tab) -> None:
    from playwright.sync_api import expect

    page = tab.open("/workbench")
    page.select_option("#preset", "pendulum")
    expect(page.locator("#model-form")).not_to_have_attribute("aria-busy", "true")
    page.click("#inverse")  # no trajectory yet: the field is pointed at
    expect(page.locator("#run-message")).to_contain_text("Give the desired motion as 1 expression of t (theta)")
    expect(page.locator("#trajectory")).to_have_attribute("aria-invalid", "true")
    page.fill("#trajectory", "0.8*sin(2*t)")
    page.fill("#plant-params", "mass = 2")  # not a parameter: the server names it, the field is marked
    page.click("#inverse")
    expect(page.locator("#run-message")).to_contain_text("'mass' is not a parameter")
    expect(page.locator("#plant-params")).to_have_attribute("aria-invalid", "true")

    def tracking_error() -> float:
        expect(page.locator("#run-message")).to_contain_text("largest tracking error")
        return float(page.locator("#run-message").inner_text().split("= ")[-1].rstrip("."))

    page.fill("#plant-params", "m = 2")
    page.click("#inverse")
    open_loop = tracking_error()
    expect(page.locator("#chart-tracking .u-over")).to_have_count(1)
    expect(page.locator("#chart-tau .u-over")).to_have_count(1)
    page.fill("#gains", "60, 12")
    page.click("#inverse")
    expect(page.locator("#run-message")).not_to_contain_text(f"{open_loop:.2e}")
    closed = tracking_error()
    assert open_loop > 0.1 and closed < open_loop / 5, (open_loop, closed)
    assert page.locator("#chart-tau .u-legend").inner_text().count("feed-forward") == 1
    # the run's samples as CSV, for students who plot elsewhere
    expect(page.locator("#export-csv")).to_have_text("Download CSV (inverse dynamics)")
    with page.expect_download() as download:
        page.click("#export-csv")
    assert download.value.suggested_filename == "pendulum_inverse_dynamics.csv"
    rows = Path(download.value.path()).read_text().strip().split("\n")
    assert rows[0] == "t,theta,theta_dot,theta_ddot,tau_theta,theta_replay,theta_dot_replay,tau_theta_applied"
    assert len(rows) == 502  # 5 s at 10 ms, both ends
    # the refused request (the unknown parameter) is the only console message
    assert len(tab.errors) == 1 and "422" in tab.errors[0], tab.errors
    assert tab.foreign_requests() == []


def test_workbench_inverse_dynamics_of_the_mobile_robot_shows_the_body_frame_wrench(tab: Tab) -> None:
    from playwright.sync_api import expect

    page = tab.open("/workbench")
    page.select_option("#preset", "mobile_robot")
    expect(page.locator("#model-form")).not_to_have_attribute("aria-busy", "true")
    expect(page.locator("#coordinates")).to_have_value("X, Y, psi")
    page.locator("#inverse-options summary").click()
    page.fill("#trajectory", "2*sin(0.5*t); 2*(1 - cos(0.5*t)); 0.5*t")  # a steady turn
    page.click("#inverse")
    expect(page.locator("#run-message")).to_contain_text("largest tracking error")
    expect(page.locator("#tau-title")).to_have_text("Wrench at B, body frame")
    legend = page.locator("#chart-tau .u-legend").inner_text()
    assert all(name in legend for name in ("F_x", "F_y", "M_z")), legend
    assert tab.errors == [] and tab.foreign_requests() == []


def test_workbench_simulates_a_constrained_model_with_its_multiplier_and_drift(tab: Tab) -> None:
    from playwright.sync_api import expect

    page = tab.open("/workbench")
    page.select_option("#preset", "pendulum_xy")
    expect(page.locator("#coordinates")).to_have_value("x, y")
    expect(page.locator("#stabilization-field")).to_be_visible()
    # the default start (0.5, 0.5) is off the circle: refused with the constraint's name
    page.click("#simulate")
    expect(page.locator("#run-message")).to_contain_text("off the constraint lam")
    # on the circle it runs; the workbench shows λ(t), the drift and a phase portrait
    page.fill("#q0", "0.8414709848, -0.5403023059")
    page.select_option("#integrator", "euler")
    page.fill("#t-final", "5")
    page.fill("#dt", "0.005")
    page.click("#simulate")
    expect(page.locator("#run-message")).to_contain_text("largest constraint drift")
    loose = float(page.locator("#run-message").inner_text().split("largest constraint drift ")[1].rstrip("."))
    expect(page.locator("#constraint-charts")).to_be_visible()
    expect(page.locator("#chart-phase .u-over")).to_have_count(1)
    expect(page.locator("#chart-lambda .u-over")).to_have_count(1)
    page.fill("#stabilization", "20")
    page.click("#simulate")
    expect(page.locator("#run-message")).not_to_contain_text(f"{loose:.2e}")
    expect(page.locator("#run-message")).to_contain_text("largest constraint drift")
    tight = float(page.locator("#run-message").inner_text().split("largest constraint drift ")[1].rstrip("."))
    assert loose > 0.05 and tight < loose / 10, (loose, tight)
    with page.expect_download() as download:
        page.click("#export-csv")  # "Download CSV (simulation)": the stabilised run just shown
    assert download.value.suggested_filename == "pendulum_xy_simulation.csv"
    header = Path(download.value.path()).read_text().split("\n")[0]
    assert header.startswith("t,x,y,x_dot,y_dot,energy") and "lam" in header and "residual_1" in header
    # an unconstrained model hides the field
    page.select_option("#preset", "pendulum")
    expect(page.locator("#stabilization-field")).to_be_hidden()
    # the one refused request (the start off the circle) is the only console message
    assert len(tab.errors) == 1 and "422" in tab.errors[0], tab.errors
    assert tab.foreign_requests() == []


def lesson_blocks(kind: str) -> list[tuple[str, dict]]:
    """Every ``kind`` block of the course as written in the lesson files (secrets included)."""
    out = []
    for slug in yaml.safe_load((LESSONS / "index.yaml").read_text())["lessons"]:
        (path,) = [p for p in LESSONS.glob("*.md") if re.fullmatch(rf"\d+-{re.escape(slug)}\.md", p.name)]
        for m in re.finditer(rf"^```{kind}[ \t]*\n(.*?)^```", path.read_text(), re.M | re.S):
            out.append((slug, yaml.safe_load(m.group(1))))
    return out


def plain_words(markdown: str, count: int = 4) -> str:
    """The first words of a Markdown text before any math, to find it in the rendered page."""
    text = re.split(r"\$", markdown.strip())[0]
    return " ".join(text.replace("*", "").split()[:count])


def test_concept_check_explains_the_chosen_answer_and_keeps_it(tab: Tab) -> None:
    from playwright.sync_api import expect

    slug, concept = next((s, c) for s, c in lesson_blocks("concept") if c.get("choices") and len(c["choices"]) >= 3)
    right = next(i for i, c in enumerate(concept["choices"]) if c.get("correct"))
    wrong = next(i for i, c in enumerate(concept["choices"]) if not c.get("correct"))
    page = tab.open(f"/lessons/{slug}")
    data = page.locator("#lesson-data").text_content()
    for choice in concept["choices"]:  # neither the right answer nor any explanation is in the page
        assert plain_words(choice["explain"], 6) not in data and plain_words(choice["explain"], 6) not in page.content()
    block = page.locator(f'.live[data-id="{concept["id"]}"]')
    radios = block.locator("input[type=radio]")
    expect(radios).to_have_count(len(concept["choices"]))
    feedback = block.locator(".feedback")
    block.locator("button[type=submit]").click()  # nothing picked yet: asked to pick
    expect(feedback).to_have_attribute("data-kind", "error")
    block.locator(".choice").nth(wrong).click()
    block.locator("button[type=submit]").click()
    expect(feedback).to_have_attribute("data-kind", "wrong")
    expect(feedback).to_contain_text(plain_words(concept["choices"][wrong]["explain"]))
    radios.nth(right).check()
    radios.nth(right).press("Enter")  # the keyboard submits as well
    expect(feedback).to_have_attribute("data-kind", "correct")
    expect(feedback).to_contain_text(plain_words(concept["choices"][right]["explain"]))
    expect(block).to_have_class(re.compile(r"\banswered-right\b"))
    assert feedback.locator(".katex").count() > 0 and feedback.locator(".math:not([data-rendered])").count() == 0
    page = tab.reload()
    block = page.locator(f'.live[data-id="{concept["id"]}"]')
    expect(block.locator("input[type=radio]").nth(right)).to_be_checked()
    expect(block.locator(".feedback")).to_have_attribute("data-kind", "correct")
    stored = json.loads(page.evaluate("localStorage.getItem('lagrangelab:concepts')"))
    assert stored[slug][concept["id"]]["choice"] == right and stored[slug][concept["id"]]["correct"] is True
    # a true/false check answers through the same endpoint
    tf_slug, tf = next((s, c) for s, c in lesson_blocks("concept") if c.get("kind") == "truefalse")
    page = tab.open(f"/lessons/{tf_slug}")
    block = page.locator(f'.live[data-id="{tf["id"]}"]')
    expect(block.locator(".choice")).to_have_text(["True", "False"])
    block.locator(".choice").nth(0 if tf["answer"] else 1).click()
    block.locator("button[type=submit]").click()
    expect(block.locator(".feedback")).to_have_attribute("data-kind", "correct")
    expect(block.locator(".feedback")).to_contain_text(plain_words(tf["explain_true" if tf["answer"] else "explain_false"]))
    assert tab.errors == [] and tab.foreign_requests() == []


def test_worked_solution_opens_after_the_third_wrong_try(tab: Tab) -> None:
    from playwright.sync_api import expect

    slug, exercise = next((s, e) for s, e in lesson_blocks("exercise") if e.get("solution"))
    words = plain_words(exercise["solution"])
    page = tab.open(f"/lessons/{slug}")
    assert words not in page.content()  # not in the page before it is earned
    block = page.locator(f'.live[data-id="{exercise["id"]}"]')
    solution = block.locator(".solution")
    tries = block.locator(".tries")
    expect(tries).to_contain_text("after three wrong tries")
    for n in (1, 2):
        block.locator("input.answer").fill(f"{n}*({exercise['answer']}) + {n}")
        block.locator("button[type=submit]").click()
        expect(block.locator(".feedback")).to_have_attribute("data-kind", "wrong")
        expect(tries).to_contain_text(f"{n} wrong")
        expect(solution).to_be_hidden()
    block.locator("input.answer").fill(f"-({exercise['answer']})")
    block.locator("button[type=submit]").click()
    expect(solution).to_be_visible()
    expect(solution).to_have_attribute("open", "")
    expect(solution.locator(".solution-text")).to_contain_text(words)
    assert solution.locator(".katex").count() > 0  # the math is rendered
    expect(tries).to_be_hidden()
    page = tab.reload()
    block = page.locator(f'.live[data-id="{exercise["id"]}"]')
    expect(block.locator(".solution")).to_be_visible()  # kept, folded, after a reload
    block.locator(".solution summary").click()
    expect(block.locator(".solution-text")).to_contain_text(words)
    stored = json.loads(page.evaluate("localStorage.getItem('lagrangelab:tries')"))
    assert stored[slug][exercise["id"]]["wrong"] == 3
    assert tab.errors == [] and tab.foreign_requests() == []


def test_workbench_imports_a_wheeled_robot_on_a_planar_base(tab: Tab) -> None:
    """Issue 23: the differential drive's URDF, wheels rolling, becomes the lecture's planar body
    with its no-slip constraint; its derivation has the body-frame step."""
    from pathlib import Path

    from playwright.sync_api import expect

    page = tab.open("/workbench")
    expect(page.locator("#model-form")).not_to_have_attribute("aria-busy", "true")
    urdf = (Path(__file__).resolve().parents[2] / "server/lagrangelab/core/model/robots/diff_drive.urdf").read_text()
    page.fill("#urdf", urdf)
    page.check("#urdf-no-slip")
    page.click("#import-urdf")
    expect(page.locator("#urdf-message")).to_contain_text("Imported a planar base (X, Y, psi) with 2 wheels", timeout=TIMEOUT_MS)
    model = json.loads(page.input_value("#json"))
    assert model["speeds"]["names"] == ["u", "v", "r"] and len(model["constraints"]) == 1
    page.click("#derive")
    expect(page.locator('#derivation [data-step="body_frame"]')).to_be_visible(timeout=TIMEOUT_MS)
    assert tab.errors == [] and tab.foreign_requests() == []


def test_workbench_imports_a_urdf_and_derives_it(tab: Tab) -> None:
    """Issue 13: a URDF pasted into the workbench becomes a tree model; its derivation starts with
    the links' homogeneous transforms; a hostile file is refused with the error's place."""
    from pathlib import Path

    from playwright.sync_api import expect

    page = tab.open("/workbench")
    expect(page.locator("#model-form")).not_to_have_attribute("aria-busy", "true")
    urdf = (Path(__file__).resolve().parents[2] / "server/lagrangelab/core/model/robots/pan_tilt.urdf").read_text()
    page.fill("#urdf", '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><robot name="&x;"/>')
    page.click("#import-urdf")
    expect(page.locator("#urdf-message")).to_contain_text("DTD", timeout=TIMEOUT_MS)
    page.fill("#urdf", urdf)
    page.select_option("#urdf-parameters", "numeric")
    page.click("#import-urdf")
    expect(page.locator("#urdf-message")).to_contain_text("Imported 2 joints (pan, tilt)", timeout=TIMEOUT_MS)
    expect(page.locator("#urdf-message")).to_contain_text("merged")
    model = json.loads(page.input_value("#json"))
    assert model["coordinates"] == ["pan", "tilt"] and "links" in model
    page.click("#derive")
    kinematics = page.locator('#derivation [data-step="kinematics"]')
    expect(kinematics).to_contain_text("kinematic tree", timeout=TIMEOUT_MS)
    page.fill("#q0", "0.3, -0.2")
    page.fill("#qdot0", "0, 0")
    page.click("#simulate")
    expect(page.locator("#simulation")).to_be_visible(timeout=TIMEOUT_MS)
    page.click("#scene")  # and the 3D robot: the scene of this very model
    link = page.locator("#scene-link")
    expect(link).to_have_attribute("href", re.compile(r"/scene/custom-[0-9a-f]{16}/$"), timeout=TIMEOUT_MS)
    # the only console line is the browser's note of the refused (422) hostile import
    assert not [e for e in tab.errors if "status of 422" not in e], tab.errors
    page.goto(tab.base + link.get_attribute("href"), wait_until="load")  # the viser client page
    expect(page.locator("canvas").first).to_be_visible(timeout=TIMEOUT_MS)
