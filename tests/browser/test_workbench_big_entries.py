"""Huge entries in the workbench: a spatial arm's derivation shown so that a person can read it.

A three-joint URDF chain with arbitrary joint axes and rpy is imported with its numbers and
derived in the workbench. Its mass matrix is a grid whose long entries are collapsed cells
(size and structure in one line, no KaTeX drawn yet); opening one draws its LaTeX below the
grid; a long equation of motion is a closed ``<details>`` whose LaTeX is drawn only when it is
opened; "Copy exact sympy" copies the exact expression the API returns (fractions and all).
"""

from __future__ import annotations

import json

import httpx
import pytest
from workbench_page import open_workbench

from urdf_random import random_chain

pytestmark = pytest.mark.browser


def test_big_entries_are_collapsed_with_their_summary_and_open_to_katex(app_server: str, chromium) -> None:
    from playwright.sync_api import expect

    with open_workbench(chromium, app_server, ["clipboard-read", "clipboard-write"]) as (page, errors):
        page.fill("#urdf", random_chain(4, 3, aligned=False))
        page.select_option("#urdf-parameters", "numeric")
        page.click("#import-urdf")
        page.wait_for_selector("#urdf-message[data-kind='ok']")
        page.click("#derive")
        page.wait_for_selector("#run-message[data-kind='ok'], #run-message[data-kind='error']", timeout=180_000)
        assert page.get_attribute("#run-message", "data-kind") == "ok", page.text_content("#run-message")
        model = json.loads(page.input_value("#json"))
        d = httpx.post(f"{app_server}/api/derive", json={"model": model}, timeout=180).json()

        # the mass matrix: a 3×3 grid, its long entries collapsed cells with their size and structure
        step = page.locator("section.step[data-step='mass_matrix'] li.equation[data-lhs='M']")
        cells = step.locator(".entry-grid td.entry-cell")
        assert cells.count() == 9
        collapsed = step.locator(".entry-grid td.entry-cell.collapsed")
        entries = [e for row in d["mass_matrix"]["entries"] for e in row]
        assert collapsed.count() == sum(1 for e in entries if "summary" in e) > 0
        first = collapsed.first.locator("button.cell-button")
        title = first.get_attribute("title")
        assert "terms" in title and "sin/cos of" in title and "characters" in title
        assert collapsed.locator(".katex").count() == 0  # nothing drawn until opened
        step.scroll_into_view_if_needed()  # the short entries are typeset once on (or near) the screen
        expect(step.locator(".entry-grid td.entry-cell:not(.collapsed) .katex")).to_have_count(9 - collapsed.count())
        assert collapsed.locator(".katex").count() == 0
        assert "long entr" in step.locator(".grid-note").text_content()

        # opening a cell draws that entry below the grid, with its summary and its exact sympy
        first.click()
        panel = step.locator(".entry-panel").first
        panel.locator(".entry-body .katex").first.wait_for()
        assert first.get_attribute("aria-expanded") == "true"
        assert "sum of" in panel.locator(".entry-structure").text_content()
        i, j = (int(k) - 1 for k in first.locator(".cell-index").text_content().split(","))
        copy = panel.locator("button.copy-sympy")
        assert copy.get_attribute("data-sympy") == d["mass_matrix"]["sympy"][i][j]
        copy.click()
        page.wait_for_selector(".entry-panel button.copy-sympy[data-copied]")
        if copy.get_attribute("data-copied") == "true":
            assert page.evaluate("navigator.clipboard.readText()") == d["mass_matrix"]["sympy"][i][j]
        panel.locator("button.panel-close").click()
        assert panel.is_hidden() and first.get_attribute("aria-expanded") == "false"

        # a long equation of motion: closed, its summary shown, its LaTeX drawn only when opened
        tau = page.locator("section.step[data-step='euler_lagrange'] details.big-entry").first
        assert tau.get_attribute("open") is None
        summary = tau.locator("summary").text_content()
        assert "terms" in summary and "rates" in summary and "accelerations" in summary
        assert tau.locator(".entry-body .katex").count() == 0
        tau.locator("summary").click()
        tau.locator(".entry-body .katex").first.wait_for()
        assert tau.locator(".entry-body").get_attribute("data-rendered") == "1"
        assert errors == []
