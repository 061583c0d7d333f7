"""A published-style arm pasted into the workbench: imported, derived, simulated and drawn (issue 23).

A person pastes ``published_arm(0, n)``'s URDF (vendor-style numbers: four-digit lengths, rounded
quarter turns, full inertia tensors, a flange and a tool merged into the last link) into the
workbench's import, with its numbers, on a server with the default limits (30 s for a
derivation). Then, as they would: Derive (every step of the outline shown), open a deferred entry
of the mass matrix (drawn by KaTeX; its exact sympy text agrees with pinocchio's ``crba`` on the
file as the importer read it), Simulate (the coordinates' plot drawn), and open the 3D scene (its
canvas shows the robot's coloured links). No request answers an error: none went over a limit.

Both are ``reference`` tests (not in the default run): on a loaded 2-core machine the 6-joint arm's
test takes about a minute, and the 7-joint arm's cold derivation (14 s CPU) goes over the 30 s
limit there when the other processes leave it too little of the cores (two of four cold runs: see
docs/performance.md, "Published arms", "pasted into the workbench"): then the test fails with the
server's own message, "The derivation took longer than 30 s, this server's limit".
"""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import numpy as np
import pytest
import sympy as sp
from canvas_pixels import canvas_rgb, coloured

from lagrangelab.api.app import create_app
from live_server import serve, wait_until
from urdf_published import published_arm, written_back

pytestmark = [pytest.mark.browser, pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")]

HIDE_GUI = "body * {visibility: hidden !important} canvas {visibility: visible !important}"


@pytest.fixture(scope="module")
def app_url() -> Iterator[tuple[object, str]]:
    """(app, base URL): the real app with its default limits, on a free port of 127.0.0.1."""
    app = create_app()
    with serve(app, timeout_s=60) as port:
        yield app, f"http://127.0.0.1:{port}"


def _entry_against_pinocchio(text: str, sympy_text: str, i: int, j: int, coordinates: list[str]) -> float:
    """|M_ij(q) − pinocchio's crba(q)_ij| relative to the largest entry, at one random q."""
    import pinocchio as pin

    q = np.random.default_rng(7).uniform(-2, 2, len(coordinates))
    symbols = {name: sp.Symbol(name) for name in coordinates}
    entry = sp.sympify(sympy_text, locals=symbols)
    assert entry.free_symbols <= set(symbols.values()), entry.free_symbols  # numbers only
    ours = float(entry.xreplace({symbols[name]: sp.Float(v, 30) for name, v in zip(coordinates, q, strict=True)}))
    pm = pin.buildModelFromXML(written_back(text))
    Mp = pin.crba(pm, pm.createData(), q)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    return abs(ours - Mp[i, j]) / float(np.abs(Mp).max())


def _paste_derive_simulate_draw(app, url: str, chromium, n: int, fingers: bool = False) -> None:
    """The flow on ``published_arm(0, n, fingers=fingers)``; with ``fingers`` its gripper's second
    finger is a ``<mimic>`` of the first: the import says so, the page's start (q = 0.5 for every
    coordinate) satisfies the constraint, and the simulation keeps to it (the drift in the message)."""
    from playwright.sync_api import expect

    text = published_arm(0, n, fingers=fingers)
    context = chromium.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    errors: list[str] = []
    failed: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("response", lambda r: failed.append(f"{r.status} {r.url}") if "/api/" in r.url and r.status >= 400 else None)
    scene_page = None
    try:
        page.goto(f"{url}/workbench")
        page.wait_for_selector("html[data-ready='1']", state="attached")
        expect(page.locator("#model-form")).not_to_have_attribute("aria-busy", "true", timeout=120_000)
        page.fill("#urdf", text)
        page.select_option("#urdf-parameters", "numeric")
        page.click("#import-urdf")
        page.wait_for_selector("#urdf-message[data-kind='ok'], #urdf-message[data-kind='error']", timeout=120_000)
        assert page.get_attribute("#urdf-message", "data-kind") == "ok", page.text_content("#urdf-message")
        coordinates = [f"joint_{k + 1}" for k in range(n)] + (["finger_joint1", "finger_joint2"] if fingers else [])
        if fingers:  # the mimic, said: imported as the constraint q_f2 = 1·q_f1 and its multiplier
            assert ("'finger_joint2' mimics 'finger_joint1': imported as the holonomic constraint "
                    "finger_joint2 = finger_joint1") in page.text_content("#urdf-message")
        expect(page.locator("#coordinates")).to_have_value(", ".join(coordinates), timeout=60_000)

        # Derive: every step of the outline shown (a limit hit would be an error message here)
        page.click("#derive")
        page.wait_for_selector("#run-message[data-kind='ok'], #run-message[data-kind='error']", timeout=300_000)
        assert page.get_attribute("#run-message", "data-kind") == "ok", page.text_content("#run-message")
        model = page.evaluate("JSON.parse(document.querySelector('#json').value)")
        outline = httpx.post(f"{url}/api/derive", json={"model": model, "detail": "outline"}, timeout=120).json()
        shown = page.locator("#derivation section.step").evaluate_all("els => els.map(e => e.dataset.step)")
        assert shown == [s["id"] for s in outline["steps"]] and len(shown) >= 18

        # a deferred entry of the mass matrix, opened: fetched, typeset, right
        step = page.locator("section.step[data-step='mass_matrix'] li.equation[data-lhs='M']")
        assert step.locator(".entry-grid td.entry-cell").count() == len(coordinates) ** 2
        cell = step.locator(".entry-grid td.entry-cell.collapsed").first
        assert cell.locator(".show-deferred").text_content() == "show" and cell.locator(".katex").count() == 0
        cell.locator("button.cell-button").click()
        panel = step.locator(".entry-panel").first
        panel.locator(".entry-body .katex").first.wait_for(timeout=120_000)
        i, j = (int(k) - 1 for k in cell.locator(".cell-index").text_content().split(","))
        sympy_text = panel.locator("button.copy-sympy").get_attribute("data-sympy")
        assert _entry_against_pinocchio(text, sympy_text, i, j, coordinates) < 1e-9

        # Simulate (the page's duration and step): the coordinates' plot drawn
        with page.expect_response(lambda r: "/api/simulate" in r.url) as simulated:
            page.click("#simulate")
        page.wait_for_selector("#run-message[data-kind='ok']:has-text('Simulated'), #run-message[data-kind='error']",
                               timeout=300_000)
        message = page.text_content("#run-message")
        assert page.get_attribute("#run-message", "data-kind") == "ok" and message.startswith("Simulated"), message
        assert page.locator("#simulation").is_visible()
        if fingers:  # the fingers stay on the mimic: its drift and multiplier are shown
            answer = simulated.value.json()
            drift = np.abs(np.asarray(answer["constraint_residual"], float)).max()
            assert drift < 1e-9 and "largest constraint drift" in message, (drift, message)
            assert np.isfinite(np.asarray(answer["multipliers"], float)).all()
            assert page.locator("#constraint-charts").is_visible()
        assert page.locator("#chart-q canvas").count() >= 1 and page.locator("#chart-q canvas").first.bounding_box()["height"] > 50

        # the 3D scene: its tab draws the robot's links
        page.click("#scene")
        page.wait_for_selector("#scene-link", timeout=120_000)
        scene_url = page.locator("#scene-link").evaluate("a => a.href")
        scene_page = context.new_page()
        scene_page.set_viewport_size({"width": 640, "height": 420})  # SwiftShader cost ∝ pixels
        scene_page.goto(scene_url)
        scene_page.get_by_text("Connected").wait_for(timeout=60_000)
        hub = app.state.scene_host.hub
        assert wait_until(lambda: any(s.model_id in scene_url and s.ready.is_set() for s in hub.sessions.values()), 120)
        session = next(s for s in hub.sessions.values() if s.model_id in scene_url)
        assert session.error is None, session.error
        scene_page.get_by_text(f"{len(coordinates)} joints").first.wait_for(timeout=60_000)
        assert wait_until(lambda: session.frames > 2, 60)
        style = scene_page.add_style_tag(content=HIDE_GUI)
        drawn = []  # the client draws its first frames after the server's (SwiftShader): look again until then

        def links_drawn() -> bool:
            drawn.append(coloured(canvas_rgb(scene_page.locator("canvas").first.screenshot(timeout=60_000))))
            return drawn[-1] > 200

        assert wait_until(links_drawn, 60), f"the links are not drawn ({drawn[-1]} coloured pixels)"
        style.evaluate("e => e.remove()")
        assert failed == [] and errors == []
    finally:
        if scene_page is not None:
            scene_page.close()
        context.close()


@pytest.mark.reference
def test_a_pasted_six_joint_published_arm_derives_simulates_and_draws(app_url, chromium) -> None:
    app, url = app_url
    _paste_derive_simulate_draw(app, url, chromium, 6)


@pytest.mark.reference
def test_a_pasted_seven_joint_published_arm_derives_simulates_and_draws(app_url, chromium) -> None:
    """The flow (``bench/pasted_arm.py``; docs/performance.md, "The pasted arm's flow") within the
    server's default limits: 14 s on a quiet 2-core machine, 24-32 s beside two busy processes
    (load 4, three runs); in `make test`'s reference run."""
    app, url = app_url
    _paste_derive_simulate_draw(app, url, chromium, 7)


@pytest.mark.reference
def test_a_pasted_arm_with_mimic_fingers_derives_simulates_and_draws(app_url, chromium) -> None:
    """The Panda's structure (a gripper of two prismatic fingers, the second a ``<mimic>``) on a
    5-joint arm: 7 coordinates and one constraint (its derivation 4.5 s CPU; at 4 joints no entry
    of M is long enough to be deferred), within the default limits on this machine (the Panda's
    own 9 coordinates are not: docs/performance.md, "Branch h64")."""
    app, url = app_url
    _paste_derive_simulate_draw(app, url, chromium, 5, fingers=True)
