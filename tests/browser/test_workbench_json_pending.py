"""Derive pressed right after an edit of the workbench's JSON derives the edited model.

The JSON editor is read 350 ms after its last keystroke; a button pressed before then reads it
first. Both happen in one task here (the edit, then the click), so the timer cannot have fired:
the derivation must be the edited model's, and JSON that does not parse is refused by name.
"""

from __future__ import annotations

import json

import pytest
from workbench_page import open_workbench

from lagrangelab.core.model.builtin import planar_arm

pytestmark = pytest.mark.browser

_EDIT_THEN = """([text, id]) => {
  const box = document.getElementById("json");
  box.value = text;
  box.dispatchEvent(new Event("input", {bubbles: true}));
  document.getElementById(id).click();
}"""


def test_derive_right_after_a_json_edit_derives_the_edited_model(app_server: str, chromium) -> None:
    from playwright.sync_api import expect

    model = planar_arm(2) | {"name": "edited_arm", "title": "The edited arm"}
    with open_workbench(chromium, app_server) as (page, errors):
        page.evaluate(_EDIT_THEN, [json.dumps(model), "derive"])
        expect(page.locator("#run-message")).to_have_attribute("data-kind", "ok", timeout=180_000)
        assert page.locator("#derivation h3").first.text_content() == "Derivation of The edited arm"
        assert page.input_value("#coordinates") == "q1, q2"  # the form follows the JSON it read

        page.evaluate(_EDIT_THEN, ["{\"coordinates\": [", "derive"])
        expect(page.locator("#run-message")).to_have_attribute("data-kind", "error")
        assert "The model JSON is not valid yet" in page.text_content("#run-message")
        assert page.locator("#derivation h3").first.text_content() == "Derivation of The edited arm"
        assert errors == []
