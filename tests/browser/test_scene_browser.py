"""The 3D scenes in headless Chromium, through the app's own port (relay to viser).

One uvicorn server for the module (the test needs the app object to read the sessions), the
shared headless Chromium of ``conftest.py``, at most two tabs. Each built-in scene must
draw a non-blank WebGL canvas; two tabs of the same scene keep separate state; closing a tab
stops its session thread.
"""

from __future__ import annotations

import time

import pytest
from canvas_pixels import canvas_rgb, coloured

from lagrangelab.api.app import create_app
from lagrangelab.app.config import Settings
from live_server import serve, wait_until
from shared import fast_builtin_ids, shared_service

pytestmark = [pytest.mark.browser, pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")]


@pytest.fixture(scope="module")
def app_url():
    # the session's shared service (each built-in derived once per session, here or by the other
    # tests), without a worker pool: the scenes derive nothing of their own
    app = create_app(Settings(workers=0), service=shared_service())
    t0 = time.perf_counter()
    for mid in fast_builtin_ids():  # derive before the clock starts (cached by content); the 6-DOF arm,
        # kept out of the default run (shared.SLOW_BUILTINS), is left to tests/test_scene.py's slow test
        app.state.service.derive(mid)
    print(f"derivations {time.perf_counter() - t0:.1f} s")
    with serve(app) as port:
        yield app, f"http://127.0.0.1:{port}"
    assert app.state.scene_host.server is None  # the lifespan stopped the viser server


#: how long a step may take before the test calls it hung (a loaded 2-core machine is slow)
HANG_S = 120.0


def _hub(app):
    """The app's scene hub (the host makes its viser server and hub on first use)."""
    app.state.scene_host.ensure()
    return app.state.scene_host.hub


def _canvas_stats(page, name: str) -> tuple[float, int]:
    """(grey-level standard deviation, number of strongly coloured pixels) of the 3D canvas.

    The background and the grid are grey; the bodies, links' centres of mass and arrows are
    coloured, so coloured pixels mean the model itself was drawn.
    """
    rgb = canvas_rgb(page.locator("canvas").first.screenshot(timeout=HANG_S * 1000), name)
    return float(rgb.mean(axis=2).std()), coloured(rgb)


@pytest.mark.reference  # 77 s of the default run's 10 minutes; the tree-scene test stays in it
def test_every_builtin_scene_draws_through_the_app_port(app_url, chromium):
    app, url = app_url
    page = chromium.new_page(viewport={"width": 480, "height": 320})  # SwiftShader cost ∝ pixels
    try:
        for mid in fast_builtin_ids():
            page.goto(f"{url}/scene/{mid}")  # redirected to /scene/<id>/
            assert page.url.endswith(f"/scene/{mid}/")
            page.get_by_text("Connected").wait_for(timeout=HANG_S * 1000)
            assert wait_until(lambda: any(s.model_id == mid and s.ready.is_set() for s in _hub(app).sessions.values()), HANG_S)  # noqa: B023 - waited on at once
            session = next(s for s in _hub(app).sessions.values() if s.model_id == mid)
            assert session.error is None
            # hide the GUI panel and labels: only the WebGL canvas is left to judge
            page.add_style_tag(content="body * {visibility: hidden !important} canvas {visibility: visible !important}")
            t0 = time.perf_counter()
            std, coloured = _canvas_stats(page, mid)
            deadline = time.monotonic() + HANG_S  # on a loaded machine the first frames can come late
            while not (std > 3.0 and coloured > 30) and time.monotonic() < deadline:
                page.wait_for_timeout(500)
                std, coloured = _canvas_stats(page, mid)
            print(f"{mid}: canvas std {std:.1f}, {coloured} coloured px, screenshot {time.perf_counter() - t0:.1f} s")
            assert std > 3.0, f"{mid}: blank canvas"
            assert coloured > 30, f"{mid}: the model is not drawn"
    finally:
        page.close()


@pytest.mark.reference  # 15-21 s; the default run of a fresh clone reached 9:57 of its 10 minutes
def test_two_tabs_are_independent_and_closing_one_stops_its_thread(app_url, chromium):
    app, url = app_url
    hub = _hub(app)
    wait_until(lambda: not hub.sessions, 10)  # leftovers of the test before (not asserted)
    a = chromium.new_page(viewport={"width": 560, "height": 360})
    a.set_default_timeout(HANG_S * 1000)  # the viser client answers late on a loaded machine
    a.goto(f"{url}/scene/two_link_arm/")
    assert wait_until(lambda: len(hub.sessions) == 1 and next(iter(hub.sessions.values())).ready.is_set(), HANG_S)
    id_a = next(iter(hub.sessions))
    b = chromium.new_page(viewport={"width": 560, "height": 360})
    b.set_default_timeout(HANG_S * 1000)
    b.goto(f"{url}/scene/two_link_arm/")
    assert wait_until(lambda: len(hub.sessions) == 2 and all(s.ready.is_set() for s in hub.sessions.values()), HANG_S)
    id_b = next(k for k in hub.sessions if k != id_a)
    sa, sb = hub.sessions[id_a], hub.sessions[id_b]
    assert sa.thread is not sb.thread and sa.motion is not sb.motion

    slider = a.get_by_role("slider").first  # δq1 in the open "Virtual work" folder
    slider.focus()
    slider.press("End")
    assert wait_until(lambda: sa.dq_sliders[0].value == pytest.approx(0.5), HANG_S)
    assert sb.dq_sliders[0].value == 0.0
    a.get_by_role("button", name="Pause").click()
    assert wait_until(lambda: not sa.playing, HANG_S)
    assert sb.playing
    t_b = sb.motion.t
    assert wait_until(lambda: sb.motion.t > t_b + 0.2, HANG_S)  # B still runs

    a.close()
    assert wait_until(lambda: id_a not in hub.sessions and not sa.alive, HANG_S)
    assert sb.alive and id_b in hub.sessions
    b.close()
    assert wait_until(lambda: not sb.alive, HANG_S)
