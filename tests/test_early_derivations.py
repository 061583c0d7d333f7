"""A lesson page names its open derivations in its head, for ``web/js/early_derivations.js`` to ask
for while the page's other scripts load (the browser side, one request per model and none twice,
is ``tests/browser/test_page_speed.py``'s)."""

from __future__ import annotations

import json
import re

from lagrangelab.api.assets import IMMUTABLE, asset_version

LIST = re.compile(r'<script type="application/json" id="lesson-derivations">(.*?)</script>', re.S)
DATA = re.compile(r'<script type="application/json" id="lesson-data">(.*?)</script>', re.S)


def _open_models(blocks: list[dict]) -> list:
    """What lesson.js asks for at once: the models of the derive blocks not gated, in page order."""
    return [b["model"] for b in blocks if b["kind"] == "derive" and b.get("model")
            and not b.get("gate") and not b.get("error")]


def test_a_lesson_page_lists_its_open_derivations_in_its_head(client):
    script = f'<script async fetchpriority="high" src="/static/v/{asset_version()}/js/early_derivations.js"></script>'
    listed_some = gated_some = False
    for item in client.get("/api/lessons").json():
        page = client.get(f"/lessons/{item['slug']}").text
        blocks = json.loads(DATA.search(page).group(1))["blocks"]
        found = LIST.search(page)
        expected = _open_models(blocks)
        gated_some |= any(b["kind"] == "derive" and b.get("gate") for b in blocks)
        if not expected:
            assert found is None and "early_derivations.js" not in page, item["slug"]
            continue
        listed_some = True
        assert json.loads(found.group(1)) == expected, item["slug"]
        head = page[:page.index("</head>")]
        # in the head, before KaTeX and the page's modules, so its requests go out first
        assert found.group(0) in head and script in head, item["slug"]
        assert head.index(script) < head.index("katex.min.js") < head.index("js/lesson.bundle-"), item["slug"]
    assert listed_some and gated_some  # the course has both kinds; a gated one is never listed


def test_the_early_script_is_a_hashed_asset_cached_for_a_year(client):
    r = client.get(f"/static/v/{asset_version()}/js/early_derivations.js")
    assert r.status_code == 200 and r.headers["cache-control"] == IMMUTABLE
    assert "lesson-derivations" in r.text and "import " not in r.text  # a classic script: no imports
