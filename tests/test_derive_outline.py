"""``POST /api/derive`` with ``"detail": "outline"`` and ``POST /api/derive/part`` (issues 22, 23).

The outline is the full answer with its large expressions left unprinted: every key of the full
answer is there, every string it prints is the full answer's, and each deferred part fetched is
the full answer's part at that path (a matrix entry also carries its exact sympy text, which the
full answer keeps in the matrix's ``sympy``). A small model's outline is its full answer. The
counters of :attr:`ModelService.stats` show that an outline request prints no full answer, and
that the full answer and each part are printed once, later, when asked for.
"""

from __future__ import annotations

import json
from typing import Any

import httpx
import pytest

from lagrangelab.app import config
from lagrangelab.core.model.builtin import planar_arm
from live_server import serve

#: seconds a request may take before the test fails (a hang guard, never a measurement)
HANG_GUARD_S = 300.0


def lookup(answer: Any, path: str) -> Any:
    """The node of ``answer`` at ``path`` (list items by index, the steps by id or index)."""
    parts = path.split("/")
    if parts[0] == "steps" and len(parts) > 1 and not parts[1].isdigit():
        answer, parts = next(s for s in answer["steps"] if s["id"] == parts[1]), parts[2:]
    for p in parts:
        answer = answer[int(p)] if isinstance(answer, list) else answer[p]
    return answer


def deferred_paths(node: Any) -> list[str]:
    """Every ``deferred`` path of an outline, and the paths of its null (deferred) sympy texts."""
    out: list[str] = []

    def walk(n: Any, path: str) -> None:
        if isinstance(n, dict):
            if "deferred" in n:
                out.append(n["deferred"])
            for k, v in n.items():
                walk(v, f"{path}/{k}" if path else k)
        elif isinstance(n, list):
            for i, v in enumerate(n):
                walk(v, f"steps/{v['id']}" if path == "steps" else f"{path}/{i}")
        elif n is None and "/sympy/" in path:
            out.append(path)

    walk(node, "")
    return out


def entry_sympy(full: dict[str, Any], path: str) -> str:
    """The sympy text of the matrix entry at ``path`` (``…/entries/i/j``): the full answer keeps
    it in the matrix's ``sympy``."""
    head, _, index = path.strip("/").partition("/entries/")
    sympy = lookup(full, head)["sympy"]
    for i in index.split("/"):
        sympy = sympy[int(i)]
    return sympy


def same_where_printed(outline: Any, full: Any, path: str = "", root: Any = None) -> None:
    """The outline has every key of the full answer; where it prints, it prints the same (a
    printed entry of a deferred matrix also has its sympy text)."""
    root = full if root is None else root
    if isinstance(outline, dict):
        assert isinstance(full, dict), path
        deferred = "deferred" in outline
        missing = set(full) - set(outline) - ({"latex", "sympy"} if deferred else set())
        assert not missing, (path, missing)
        for k, v in outline.items():
            if deferred and k in ("size", "big", "deferred"):
                continue
            if k == "sympy" and "/entries/" in path:  # a printed entry of a deferred matrix
                assert v == entry_sympy(root, path), path
                continue
            assert k in full, (path, k)
            same_where_printed(v, full[k], f"{path}/{k}", root)
    elif isinstance(outline, list):
        assert isinstance(full, list) and len(outline) == len(full), path
        for i, (a, b) in enumerate(zip(outline, full)):
            same_where_printed(a, b, f"{path}/{i}", root)
    elif outline is not None or "/sympy" not in path:
        assert outline == full, path


def check_parts(post: Any, model: Any, outline: dict[str, Any], full: dict[str, Any]) -> int:
    """Every deferred part fetched is the full answer's part (an entry: with its sympy text)."""
    paths = deferred_paths(outline)
    for path in paths:
        part = post("/api/derive/part", {"model": model, "path": path})
        assert part.status_code == 200, part.text
        got, want = part.json(), lookup(full, path)
        if "/entries/" in path:
            assert got.pop("sympy") == entry_sympy(full, path)
        assert got == want, path
    return len(paths)


def test_a_small_models_outline_is_its_full_answer(client: Any) -> None:
    for model in (planar_arm(3) | {"name": "outline_three"}, "double_pendulum"):
        full = client.post("/api/derive", json={"model": model})
        outline = client.post("/api/derive", json={"model": model, "detail": "outline"})
        assert full.status_code == outline.status_code == 200
        assert outline.content == full.content


def test_the_outline_defers_large_parts_and_each_part_is_the_full_answers(client: Any) -> None:
    model = planar_arm(4) | {"name": "outline_four"}
    outline = client.post("/api/derive", json={"model": model, "detail": "outline"}).json()
    full = client.post("/api/derive", json={"model": model}).json()
    assert set(outline) == set(full)
    same_where_printed(outline, full)
    # C q̇ (the coriolis step), by its structure: the whole vector deferred, each entry too
    cqd = lookup(outline, "steps/coriolis/equations/1")
    assert "latex" not in cqd and "sympy" not in cqd and cqd["deferred"] == "steps/coriolis/equations/1"
    assert cqd["shape"] == [4, 1] and cqd["size"]["nonzero"] == 4 and len(cqd["entries"]) == 4
    big = cqd["entries"][0]
    assert big["deferred"] == "steps/coriolis/equations/1/entries/0" and "latex" not in big
    assert big["summary"]["kind"] == "sum" and big["size"]["terms"] == big["summary"]["terms"] > 1
    assert all("latex" in e for e in cqd["entries"][1:])  # the small entries printed
    assert outline["mass_matrix"] == full["mass_matrix"]  # no large entry: as in full
    assert check_parts(lambda p, b: client.post(p, json=b), model, outline, full) >= 10
    step = client.post("/api/derive/part", json={"model": model, "path": "steps/mass_matrix"})
    assert step.json() == lookup(full, "steps/mass_matrix")


def test_a_floating_point_models_outline_says_rounded_as_its_full_answer(client: Any) -> None:
    """A floating-point derivation (an arbitrary-axis chain) prints its floats rounded: a part
    the outline defers says ``rounded`` exactly as the full answer's printed part does."""
    from lagrangelab.core.model.urdf import import_urdf
    from urdf_random import random_chain

    model = import_urdf(random_chain(0, 4), parameters="numeric")[0] | {"name": "outline_floating"}
    outline = client.post("/api/derive", json={"model": model, "detail": "outline"}).json()
    full = client.post("/api/derive", json={"model": model}).json()
    assert outline["steps"][0]["id"] == full["steps"][0]["id"] and deferred_paths(outline)
    same_where_printed(outline, full)


@pytest.mark.parametrize("path", ["", "mass_matrix/entries/9/9", "steps/no_such_step", "kinetic_energy/../x"])
def test_an_unknown_path_is_a_422_naming_path(client: Any, path: str) -> None:
    r = client.post("/api/derive/part", json={"model": planar_arm(4) | {"name": "outline_four"}, "path": path})
    assert r.status_code == 422, r.text
    assert r.json()["detail"]["error"] == "bad_shape" and r.json()["detail"]["where"] == "path"


def test_an_unknown_model_is_a_404(client: Any) -> None:
    r = client.post("/api/derive/part", json={"model": "no_such_model", "path": "mass_matrix"})
    assert r.status_code == 404 and r.json()["detail"]["error"] == "unknown_model"


def test_a_bad_detail_is_a_422(client: Any) -> None:
    r = client.post("/api/derive", json={"model": "double_pendulum", "detail": "summary"})
    assert r.status_code == 422 and r.json()["detail"]["where"] == "detail"


@pytest.fixture(scope="module")
def pooled():
    from lagrangelab.api.app import create_app

    app = create_app(config.Settings(workers=2, derive_timeout_s=HANG_GUARD_S, log_requests=False))
    with serve(app) as port:
        yield app, f"http://127.0.0.1:{port}"


def test_an_outline_prints_no_full_answer_and_the_rest_is_printed_once(pooled) -> None:
    app, url = pooled
    stats = app.state.service.stats
    model = planar_arm(4) | {"name": "counted_outline"}
    with httpx.Client(base_url=url, timeout=HANG_GUARD_S) as c:
        def post(path: str, body: dict[str, Any]) -> httpx.Response:
            return c.post(path, json=body)

        before = dict(stats)
        streamed = c.post("/api/derive", params={"stream": "true"}, json={"model": model, "detail": "outline"}).text
        outline = post("/api/derive", {"model": model, "detail": "outline"}).json()
        after_outline = {k: stats[k] - before[k] for k in stats}
        assert after_outline["serialized"] == 0 and after_outline["outlined"] == 1 and after_outline["derivations"] == 1
        events = [json.loads(b.split("data: ", 1)[1]) for b in streamed.split("\n\n") if b.startswith("event: ")]
        assert events[-1] == outline
        assert [{k: v for k, v in e.items() if k not in ("index", "total")} for e in events[:-1]] == outline["steps"]

        assert post("/api/derive/part", {"model": model, "path": "steps/coriolis/equations/1/entries/0"}).status_code == 200
        assert stats["serialized"] == before["serialized"] and stats["parts"] == before["parts"] + 1
        full = post("/api/derive", {"model": model}).json()
        count = check_parts(post, model, outline, full)
        post("/api/derive", {"model": model})
        again = c.post("/api/derive", params={"stream": "true"}, json={"model": model, "detail": "outline"}).text
        done = {k: stats[k] - before[k] for k in stats}
    replayed = [json.loads(b.split("data: ", 1)[1]) for b in again.split("\n\n") if b.startswith("event: ")]
    assert replayed == events  # a cached outline streams its steps again, printing nothing
    assert done["serialized"] == 1 and done["derivations"] == 1 and done["pickled"] == 1
    assert done["parts"] == count  # the entry fetched first was not printed again
    assert full == json.loads(httpx.post(f"{url}/api/derive", json={"model": model}, timeout=HANG_GUARD_S).content)


def test_a_display_that_forgot_its_memos_prints_the_same_parts() -> None:
    """What a worker does to the displays it keeps past the most recent few: the parts printed
    again with new printers are the same, and the outline is made again once."""
    from lagrangelab.core import derive_equations, load_model
    from lagrangelab.core.output.outline import Display

    d = derive_equations(load_model(planar_arm(4)))
    display = Display.of(d)
    outline = display.text("outline")
    path = "steps/coriolis/equations/1/entries/0"
    first = display.part(path)
    display.forget_memos()
    assert display.part(path) is first  # printed parts are kept
    assert display.part("steps/canonical_form/equations/0") == Display.of(d).part("steps/canonical_form/equations/0")
    assert display.text("outline") == outline and display.work["outlined"] == 2
    assert display.text("full") == Display.of(d).text("full")
