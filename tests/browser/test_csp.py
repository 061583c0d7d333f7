"""The content security policy lets the pages and the 3D scene work, and nothing else in.

A page that violates its CSP logs a ``securitypolicyviolation``; a lesson and a scene must load
with none (the scene's looser policy is scoped to ``/scene/``). The test can fail: with the
strict app policy on ``/scene/`` the viser client never draws.
"""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.browser


def test_no_csp_violations_on_a_lesson_page_and_a_scene(app_server: str, chromium) -> None:
    import httpx

    slug = httpx.get(f"{app_server}/api/lessons").json()[0]["slug"]
    for path, ready in ((f"/lessons/{slug}", "main"), ("/scene/two_link_arm/", "canvas"), ("/docs", ".swagger-ui")):
        page = chromium.new_page()
        violations: list[str] = []
        page.on("console", lambda m, v=violations: v.append(m.text) if "Content Security Policy" in m.text else None)
        page.add_init_script(
            "document.addEventListener('securitypolicyviolation', e => "
            "console.error('Content Security Policy violation: ' + e.violatedDirective + ' ' + e.blockedURI))"
        )
        page.goto(f"{app_server}{path}")
        page.wait_for_selector(ready, state="attached", timeout=60_000)
        # a violation is reported when a blocked resource or script is tried: wait until the page
        # has asked for everything it will (no request for 500 ms), not for a fixed time
        page.wait_for_load_state("networkidle", timeout=60_000)
        page.close()
        assert not violations, (path, violations[:5])
