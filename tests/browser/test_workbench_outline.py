"""The workbench derives through the outline and fetches a deferred part when it is opened.

A four-link planar arm's outline defers its largest expressions (the equations of motion, the
entries of C q̇ and of the canonical form): the workbench shows them as collapsed cells and
summaries with a "show" mark and no LaTeX; opening one fetches it (``POST /api/derive/part``)
and draws it, with the exact sympy text of the full answer.
"""

from __future__ import annotations

import json

import httpx
import pytest
from workbench_page import open_workbench

from lagrangelab.core.model.builtin import planar_arm

pytestmark = pytest.mark.browser


def test_a_deferred_entry_and_equation_are_fetched_when_opened(app_server: str, chromium) -> None:
    from playwright.sync_api import expect

    model = planar_arm(4) | {"name": "outline_arm"}
    parts: list[dict] = []
    with open_workbench(chromium, app_server) as (page, errors):
        page.on("request", lambda r: parts.append(json.loads(r.post_data or "{}")) if r.url.endswith("/api/derive/part") else None)
        page.fill("#json", json.dumps(model))
        expect(page.locator("#coordinates")).to_have_value("q1, q2, q3, q4", timeout=60_000)
        page.click("#derive")
        page.wait_for_selector("#run-message[data-kind='ok'], #run-message[data-kind='error']", timeout=180_000)
        assert page.get_attribute("#run-message", "data-kind") == "ok", page.text_content("#run-message")
        full = httpx.post(f"{app_server}/api/derive", json={"model": model}, timeout=180).json()
        assert parts == []  # nothing fetched before it is opened

        # the canonical form's vector: its large entries collapsed cells marked "show", no LaTeX yet
        step = page.locator("section.step[data-step='canonical_form'] li.equation").first
        cell = step.locator(".entry-grid td.entry-cell.collapsed").first
        assert cell.locator(".show-deferred").text_content() == "show"
        assert "nodes" in cell.locator(".cell-size").text_content()
        cell.locator("button.cell-button").click()
        panel = step.locator(".entry-panel").first
        panel.locator(".entry-body .katex").first.wait_for()
        i = int(cell.locator(".cell-index").text_content()) - 1
        want = next(s for s in full["steps"] if s["id"] == "canonical_form")["equations"][0]
        assert panel.locator("button.copy-sympy").get_attribute("data-sympy") == want["sympy"][i]
        assert parts == [{"model": model, "path": f"steps/canonical_form/equations/0/entries/{i}"}]

        # a deferred equation of motion: a closed summary marked "show", drawn when opened
        tau = page.locator("section.step[data-step='euler_lagrange'] details.big-entry").first
        assert tau.locator(".show-deferred").count() == 1 and tau.locator(".entry-body .katex").count() == 0
        tau.locator("summary").click()
        tau.locator(".entry-body .katex").first.wait_for()
        eq = next(s for s in full["steps"] if s["id"] == "euler_lagrange")["equations"][0]
        copy = page.locator("section.step[data-step='euler_lagrange'] li.equation").first.locator("button.copy-sympy")
        assert copy.get_attribute("data-sympy") == eq["sympy"]
        assert errors == []
