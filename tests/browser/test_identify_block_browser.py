"""The lesson's live identification block (``web/js/identify_block.js``) in a real browser.

The block excites the simulated two-link arm, identifies it and fills its table with the five
base parameters (true, estimated, standard error) and the condition number of W; moving the
amplitude slider to a small value (a poorer excitation) must raise the condition number shown;
switching the fit's friction and rotor columns on must add their rows and bring the residual
down to the noise level.
"""

from __future__ import annotations

import re
from typing import Any

import pytest
from test_pages import Tab

pytestmark = pytest.mark.browser

BLOCK = ".live-identify"


def _shown_condition(block: Any) -> float:
    text = block.locator(".identify-numbers").inner_text()
    match = re.search(r"cond\(W\) = ([0-9.e+-]+)", text)
    assert match, text
    return float(match.group(1))


def _wait_update(page: Any, block: Any, before: str | None) -> None:
    page.wait_for_function("([n, b]) => n.dataset.updated && n.dataset.updated !== b && !n.hasAttribute('aria-busy')",
                           arg=[block.element_handle(), before])


def _set_slider(block: Any, name: str, value: float) -> None:
    block.locator(f'input[type="range"][data-name="{name}"]').evaluate(
        "(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input', {bubbles: true})); }", value)


def test_the_block_fills_its_table_and_a_poor_excitation_raises_the_condition_number(chromium: Any, app_server: str) -> None:
    tab = Tab(chromium, app_server)
    try:
        page = tab.open("/lessons/identification")
        block = page.locator(BLOCK).first
        block.scroll_into_view_if_needed()  # it identifies when it comes near the screen
        _wait_update(page, block, None)
        rows = block.locator("table.identify-table tbody tr")
        assert rows.count() == 5
        names = rows.evaluate_all("rs => rs.map(r => r.dataset.parameter)")
        assert "l1*lc2*m2" in names and "g*lc2*m2" in names
        cells = rows.first.locator("td").all_inner_texts()
        assert cells[0] == "1.333" and abs(float(cells[1]) - 1.333) < 0.05 and float(cells[2]) > 0, cells
        rich = _shown_condition(block)
        assert rich == pytest.approx(float(block.get_attribute("data-condition")), rel=1e-2)
        before = block.get_attribute("data-updated")
        _set_slider(block, "A", 0.05)
        _wait_update(page, block, before)
        poor = _shown_condition(block)
        assert poor > 5 * rich, (rich, poor)
        assert not block.locator('.status[data-kind="error"]:not([hidden])').count()
        assert tab.errors == []
    finally:
        tab.close()


def test_switching_on_the_fit_columns_adds_rows_and_brings_the_residual_down(chromium: Any, app_server: str) -> None:
    tab = Tab(chromium, app_server)
    try:
        page = tab.open("/lessons/identification")
        block = page.locator(BLOCK).nth(1)
        block.scroll_into_view_if_needed()  # it identifies when it comes near the screen
        _wait_update(page, block, None)
        unmodelled = float(block.get_attribute("data-residual"))
        for effect in ("viscous", "coulomb", "rotor"):
            before = block.get_attribute("data-updated")
            block.locator(f'[data-switches="fit"] input[data-effect="{effect}"]').check()
            _wait_update(page, block, before)
        assert block.locator("table.identify-table tbody tr").count() == 10
        modelled = float(block.get_attribute("data-residual"))
        assert modelled < unmodelled / 4, (unmodelled, modelled)
        assert tab.errors == []
    finally:
        tab.close()
