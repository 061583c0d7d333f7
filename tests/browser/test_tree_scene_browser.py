"""An imported URDF robot's scene in headless Chromium, through the app's own port.

The elbow arm is imported (``POST /api/models/import``) and posted as a custom scene
(``POST /api/scenes``); its tab must draw the robot (coloured links on the grey grid), show it
moving under gravity (the canvas changes while simulated time runs), and, after Pause, pose it
with a joint slider (the session's q follows the slider, and the canvas changes again).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from canvas_pixels import canvas_rgb, coloured

from lagrangelab.api.app import create_app
from lagrangelab.scene.tree_scene import TreeSession
from live_server import serve, wait_until

pytestmark = [pytest.mark.browser, pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")]

ROBOTS = Path(__file__).resolve().parents[2] / "server" / "lagrangelab" / "core" / "model" / "robots"
HIDE_GUI = "body * {visibility: hidden !important} canvas {visibility: visible !important}"


@pytest.fixture(scope="module")
def app_url():
    app = create_app()
    with serve(app) as port:
        yield app, f"http://127.0.0.1:{port}"


def _canvas(page, name: str) -> np.ndarray:
    """The 3D canvas as RGB floats, the GUI hidden (kept as a PNG under $SCENE_SHOTS if set)."""
    style = page.add_style_tag(content=HIDE_GUI)
    try:
        png = page.locator("canvas").first.screenshot(timeout=30_000)
    finally:
        style.evaluate("e => e.remove()")
    return canvas_rgb(png, name)


def _changed(a: np.ndarray, b: np.ndarray) -> int:
    return int((np.abs(a - b).max(axis=2) > 40).sum())


def _frame_after(page, name: str, cond, previous: np.ndarray | None = None) -> np.ndarray:
    """A canvas taken once ``cond()`` holds; with ``previous``, taken again until it differs from
    it (software WebGL may show a new state a frame or two late; a loaded machine, many more):
    polled against a hang guard, the caller's assertion judges the last one."""
    assert wait_until(cond), name
    rgb = _canvas(page, name)
    deadline = time.monotonic() + 30.0
    while previous is not None and _changed(rgb, previous) <= 150 and time.monotonic() < deadline:
        page.wait_for_timeout(200)
        rgb = _canvas(page, name)
    return rgb


def test_an_imported_elbow_arm_is_drawn_moves_and_is_posed_by_its_sliders(app_url, chromium):
    app, url = app_url
    source = (ROBOTS / "elbow_arm.urdf").read_text()
    r = httpx.post(f"{url}/api/models/import", json={"source": source, "parameters": "symbolic"}, timeout=60)
    assert r.status_code == 200
    r = httpx.post(f"{url}/api/scenes", json={"model": r.json()["model"]}, timeout=60)
    assert r.status_code == 200
    scene = r.json()
    page = chromium.new_page(viewport={"width": 640, "height": 420})  # SwiftShader cost ∝ pixels
    try:
        page.goto(url + scene["url"])
        page.get_by_text("Connected").wait_for(timeout=30_000)
        hub = app.state.scene_host.hub  # the app's viser server starts with the first scene page
        assert wait_until(lambda: any(s.model_id == scene["id"] and s.ready.is_set() for s in hub.sessions.values()), 60)
        session = next(s for s in hub.sessions.values() if s.model_id == scene["id"])
        assert isinstance(session, TreeSession) and session.error is None

        first = _frame_after(page, "elbow_arm_start", lambda: session.frames > 2)
        assert first.mean(axis=2).std() > 3.0, "blank canvas"
        assert coloured(first) > 200, "the links are not drawn"

        t1 = session.motion.t
        moved = _frame_after(page, "elbow_arm_moving", lambda: session.motion.t > t1 + 0.5, first)
        assert _changed(moved, first) > 150, "the robot does not move on the canvas"
        assert session.playing

        page.get_by_role("button", name="Pause").click()
        assert wait_until(lambda: not session.playing, 10)
        t_paused, frame = session.motion.t, session.frames
        assert wait_until(lambda: session.frames > frame + 2, 10)  # the sliders show the paused state
        # yaw stays exactly 0 without inputs (gravity has no moment about z), so End is a change
        # whatever the swing; the shoulder and elbow may be past their limits, shown at them
        yaw = page.get_by_role("slider").first  # yaw, shoulder, elbow in the open "Joints" folder
        yaw.focus()
        yaw.press("End")
        assert wait_until(lambda: session.motion.q[0] == pytest.approx(math.pi), 15)  # the arm turned round
        assert session.motion.t == 0.0 and not session.playing and t_paused > 0  # posed: a new start, still
        posed = _frame_after(page, "elbow_arm_posed", lambda: session._drawn is not None, moved)
        assert _changed(posed, moved) > 150, "the slider does not pose the robot"
        assert coloured(posed) > 200
    finally:
        page.close()
    assert wait_until(lambda: not hub.sessions, 15)  # closing the tab stops its session
