"""The lesson loader, the lesson API, the pages and the exports.

The loader is run on the fixture course in ``tests/fixtures/lessons`` (two small lessons that
use every directive) and on broken courses written into a temporary folder: every problem must
come back with the right file and line (found here by searching the file text, not from the
loader), and nothing may be dropped silently. The Python export is compared with the two-link
arm's mass matrix, gravity vector and forward dynamics worked out by hand.
"""

from __future__ import annotations

import json
import math
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from lagrangelab.api.app import create_app
from lagrangelab.app.config import Settings
from lagrangelab.app.service import ModelService
from lagrangelab.core.errors import ModelError
from lagrangelab.lessons.loader import LessonStore, load_lessons, render_markdown

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "lessons"


def line_of(path: Path, needle: str, nth: int = 1) -> int:
    """1-based line of the nth line of ``path`` that contains ``needle``."""
    hits = [i + 1 for i, text in enumerate(path.read_text().split("\n")) if needle in text]
    return hits[nth - 1]


def write_course(folder: Path, files: dict[str, str], index: list[str] | str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    if isinstance(index, str):
        (folder / "index.yaml").write_text(index)
    else:
        (folder / "index.yaml").write_text("lessons:\n" + "".join(f"  - {s}\n" for s in index))
    for name, text in files.items():
        (folder / name).write_text(textwrap.dedent(text).lstrip("\n"))
    return folder


GOOD = """
---
slug: {slug}
title: A lesson
summary: One sentence.
models: [pendulum]
goals: [Know $T$.]
---

Text with $a_1 * b_1 * c$.
"""


# ---- Markdown and math ------------------------------------------------------------------------

@pytest.mark.parametrize("source,expected", [
    ("$a_1 * b_2 * c_3$", '<p><span class="math inline">a_1 * b_2 * c_3</span></p>'),
    ("$x<y$ and $a&b$", '<p><span class="math inline">x&lt;y</span> and <span class="math inline">a&amp;b</span></p>'),
    ("$$\n\\frac{a}{b}\n$$", '<div class="math display">\\frac{a}{b}</div>'),
    ("$$ x^2 $$", '<div class="math display">x^2</div>'),
    ("in text $$\\sum_i x_i$$ here", '<p>in text <span class="math display">\\sum_i x_i</span> here</p>'),
    ("costs $5 and $6 today", "<p>costs $5 and $6 today</p>"),
    ("`code $x$` stays", "<p><code>code $x$</code> stays</p>"),
    (r"a \$ dollar", "<p>a $ dollar</p>"),
    ("**bold** $\\dot q_k$", '<p><strong>bold</strong> <span class="math inline">\\dot q_k</span></p>'),
])
def test_math_is_protected_from_markdown(source: str, expected: str) -> None:
    assert render_markdown(source).strip() == expected


def test_code_fences_keep_dollars() -> None:
    html = render_markdown("```python\nx = '$a$'\n```")
    assert "math" not in html and "$a$" in html


# ---- the fixture course -----------------------------------------------------------------------

def test_fixture_course_loads_in_index_order() -> None:
    lib = load_lessons(FIXTURE)
    assert lib.errors == [], [str(e) for e in lib.errors]
    assert [(les.slug, les.order) for les in lib.ordered()] == [("pendulum-energy", 1), ("arm-inertia", 2)]
    les = lib.get("pendulum-energy")
    assert [b["kind"] for b in les.blocks] == ["derive", "exercise", "plot", "note", "scene"]
    assert les.models == ["pendulum"] and len(les.goals) == 2
    # each directive is a placeholder in the HTML, in order, pointing at its block
    ids = re.findall(r'<div class="live" data-kind="(\w+)" data-id="([^"]+)"', les.html)
    assert ids == [(b["kind"], b["id"]) for b in les.blocks]
    # its line is the line of its fence in the file
    path = FIXTURE / "01-pendulum-energy.md"
    for kind in ("derive", "exercise", "plot", "note", "scene"):
        block = next(b for b in les.blocks if b["kind"] == kind)
        assert block["line"] == line_of(path, f"```{kind}")
    # the TeX survives untouched and unescaped by Markdown
    assert '<span class="math inline">q_1 * q_2 * q_3</span>' in les.html
    assert "<em>" not in les.html


def test_blocks_carry_what_the_page_needs() -> None:
    lib = load_lessons(FIXTURE)
    blocks = {b["id"]: b for b in lib.get("pendulum-energy").blocks}
    ex = blocks["pendulum-T"]
    assert ex["target"] == "kinetic_energy" and ex["symbols"] == ["m", "l", "theta", "theta_dot"]
    assert '<span class="math inline">T</span>' in ex["prompt_html"] and ex["has_hint"] is True
    assert "hint_html" not in ex and "hint" not in ex  # the hint comes from POST /api/hint only
    assert lib.get("pendulum-energy").secrets["pendulum-T"]["hint_html"].startswith("<p>")
    plot = blocks["plot-1"]
    assert plot["plot_kind"] == "simulate"
    assert plot["sliders"] == [{"name": "l", "min": 0.2, "max": 3.0, "value": 1.0}]
    assert blocks["note-1"]["text_html"].startswith("<p>A point mass")
    arm = {b["kind"]: b for b in lib.get("arm-inertia").blocks}
    assert arm["plot"]["plot_kind"] == "evaluate" and arm["plot"]["sweep"] == "q2"


def test_answers_are_never_served(tmp_path: Path) -> None:
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a") + """
```exercise
id: e1
model: pendulum
target: kinetic_energy
prompt: Type $T$.
answer: m*l**2*theta_dot**2/2
```
"""}, ["a"])
    lib = load_lessons(tmp_path)
    assert lib.errors == []
    data = lib.get("a").to_json()
    assert "answer" not in data["blocks"][0] and "theta_dot**2" not in str(data)


def test_leading_title_heading_is_not_repeated(tmp_path: Path) -> None:
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a").replace("Text with", "# A lesson\n\nText with")}, ["a"])
    assert "<h1>" not in load_lessons(tmp_path).get("a").html


# ---- problems, with file and line ---------------------------------------------------------------

def problems(folder: Path) -> list[tuple[str, int, str]]:
    return [(e.file, e.line, e.message) for e in load_lessons(folder).errors]


def test_a_plots_labels_and_dashed_series_must_name_its_series(tmp_path: Path) -> None:
    """``labels`` and ``dashed`` are served with the block; a name outside ``series`` is reported
    on its line."""
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a") + """
```plot
model: pendulum
series: [theta]
labels: {theta: "θ (rad)"}
dashed: [theta]
```

```plot
model: pendulum
series: [theta]
labels: {theta_dot: "rate"}
dashed: [energy]
```
"""}, ["a"])
    path = tmp_path / "01-a.md"
    lib = load_lessons(tmp_path)
    assert [(e.line, e.message) for e in lib.errors] == [
        (line_of(path, 'labels: {theta_dot: "rate"}'), "'labels' names theta_dot, not in 'series'."),
        (line_of(path, "dashed: [energy]"), "'dashed' names energy, not in 'series'.")]
    good = next(b for b in lib.get("a").blocks if b["kind"] == "plot")
    assert good["labels"] == {"theta": "θ (rad)"} and good["dashed"] == ["theta"] and "error" not in good


def test_a_plot_whose_params_are_not_names_is_a_problem_not_a_crash(tmp_path: Path) -> None:
    """``params: [[0, 1]]`` (a list where a name belongs) is reported on its line; reading goes on."""
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a") + """
```plot
model: pendulum
params: [[0, 1], l]
```
"""}, ["a"])
    path = tmp_path / "01-a.md"
    lib = load_lessons(tmp_path)
    assert [(e.line, e.message) for e in lib.errors] == [
        (line_of(path, "params: [[0, 1], l]"), "'params' must name parameters of the model, got [0, 1].")]
    block = next(b for b in lib.get("a").blocks if b["kind"] == "plot")
    assert "error" in block and [s["name"] for s in block["sliders"]] == ["l"]


def test_broken_front_matter_is_reported_with_its_line(tmp_path: Path) -> None:
    write_course(tmp_path, {"01-a.md": """
---
slug: a
title: [unclosed
summary: x
---
Body.
"""}, ["a"])
    found = problems(tmp_path)
    assert any(f.endswith("01-a.md") and line in (3, 4) and "not valid YAML" in m for f, line, m in found), found
    # the index entry that now has no lesson is reported too, not dropped
    assert any(f.endswith("index.yaml") and "'a'" in m for f, _, m in found), found


def test_missing_front_matter_and_keys(tmp_path: Path) -> None:
    write_course(tmp_path, {
        "01-a.md": "No front matter here.\n",
        "02-b.md": "---\nslug: b\nsumary: typo\n---\nBody\n",
    }, ["a", "b"])
    found = problems(tmp_path)
    assert any(f.endswith("01-a.md") and line == 1 and "front matter" in m for f, line, m in found), found
    assert any(f.endswith("02-b.md") and line == 3 and "'sumary'" in m and "summary" in m for f, line, m in found), found
    assert any(f.endswith("02-b.md") and "'title'" in m for f, _, m in found), found


def test_directive_problems_have_file_and_line(tmp_path: Path) -> None:
    body = GOOD.format(slug="a") + """
```derivee
model: pendulum
step: kinetic_energy
```

```derive
model: pendulumm
step: kinetic_energy
```

```exercise
model: pendulum
target: mass_matrix:1,3
prompt: Type it.
```

```plot
model: pendulum
kind: simulate
params: [l, mass]
```

```note
title: Broken
text: [unclosed
```

```exercise
model: pendulum
target: kinetic_energy
prompt: x
colour: red
```
"""
    path = tmp_path / "01-a.md"
    write_course(tmp_path, {"01-a.md": body}, ["a"])
    lib = load_lessons(tmp_path)
    found = [(e.file, e.line, e.message) for e in lib.errors]
    expect = [
        (line_of(path, "```derivee"), "Unknown directive 'derivee'", "derive"),
        (line_of(path, "model: pendulumm"), "Unknown model 'pendulumm'", "pendulum"),
        (line_of(path, "target: mass_matrix:1,3"), "out of range", "1 coordinates"),
        (line_of(path, "params: [l, mass]"), "Unknown parameter 'mass'", "m, l, g"),
        (line_of(path, "text: [unclosed") + 1, "not valid YAML", "note"),
        (line_of(path, "colour: red"), "Unknown key 'colour'", "prompt"),
    ]
    for line, start, extra in expect:
        assert any(f == "lessons/01-a.md".replace("lessons", tmp_path.name) and ln == line and start in m and extra in m
                   for f, ln, m in found), (line, start, found)
    assert len(found) == len(expect), found
    # the lesson is still served; every broken block shows its problem in the page
    lesson = lib.get("a")
    assert lesson.errors and next(b["kind"] for b in lesson.blocks) == "error"
    assert all("error" in b for b in lesson.blocks)


def test_model_line_is_the_fence_line_when_the_model_key_is_missing(tmp_path: Path) -> None:
    path = tmp_path / "01-a.md"
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a") + "\n```derive\nstep: lagrangian\n```\n"}, ["a"])
    (err,) = load_lessons(tmp_path).errors
    assert err.line == line_of(path, "```derive") and "needs 'model'" in err.message


def test_index_and_files_must_agree(tmp_path: Path) -> None:
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a"), "02-b.md": GOOD.format(slug="b")},
                 "lessons:\n  - a\n  - ghost\n  - Not A Slug\n")
    found = problems(tmp_path)
    assert any(f.endswith("index.yaml") and ln == 3 and "'ghost'" in m for f, ln, m in found), found
    assert any(f.endswith("index.yaml") and ln == 4 and "Not A Slug" in m for f, ln, m in found), found
    assert any(f.endswith("02-b.md") and "not listed in index.yaml" in m for f, _, m in found), found
    assert [les.slug for les in load_lessons(tmp_path).ordered()] == ["a"]


def test_unknown_steps_are_checked_against_the_real_derivation(tmp_path: Path) -> None:
    path = tmp_path / "01-a.md"
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a") + """
```derive
model: pendulum
step: body_frame
```

```derive
model: pendulum
step: mass_matrix
equations: [M_11, M_99]
```

```derive
model: pendulum
step: lagrangian
```
"""}, ["a"])
    lib = load_lessons(tmp_path)
    assert lib.errors == [] and len(lib.deferred) == 2  # not known statically: not accepted either
    steps = {"kinetic_energy": ["K"], "lagrangian": ["L"], "mass_matrix": ["M_11"]}
    found = lib.check_steps(lambda model: steps)
    assert [(e.line, e.message.split(";")[0]) for e in found] == [
        (line_of(path, "step: body_frame"), "Unknown step 'body_frame' for pendulum"),
        (line_of(path, "equations: [M_11, M_99]"), "Step 'mass_matrix' of pendulum shows no equation 'M_99'"),
    ]
    assert lib.errors == found and lib.get("a").errors == found
    assert lib.deferred == [] and "error" in lib.get("a").blocks[0]


def test_store_reloads_when_a_file_changes(tmp_path: Path) -> None:
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a")}, ["a"])
    store = LessonStore(tmp_path, recheck_s=0)
    first = store.library()
    assert store.library() is first
    path = tmp_path / "01-a.md"
    path.write_text(path.read_text().replace("title: A lesson", "title: Renamed lesson"))
    import os
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 10_000_000))
    assert store.library().get("a").title == "Renamed lesson"


def test_store_looks_at_its_files_at_most_once_a_recheck(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The files are stat'ed at most once every ``recheck_s`` seconds (every page and recorded
    answer asks for the library): an edit is seen by the first call after that, not before."""
    from lagrangelab.lessons import loader

    clock = [100.0]
    monkeypatch.setattr(loader.time, "monotonic", lambda: clock[0])
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a")}, ["a"])
    store = LessonStore(tmp_path, recheck_s=5.0)
    looks = []
    stat = store._stat
    monkeypatch.setattr(store, "_stat", lambda: looks.append(clock[0]) or stat())
    first = store.library()
    path = tmp_path / "01-a.md"
    path.write_text(path.read_text().replace("title: A lesson", "title: Renamed lesson"))
    import os
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 10_000_000))
    clock[0] += 4.9
    assert store.library() is first and looks == [100.0]
    clock[0] += 0.2
    assert store.library().get("a").title == "Renamed lesson" and len(looks) == 2
    assert store.library() is store.library() and len(looks) == 2


# ---- API and pages ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def app(service: ModelService) -> FastAPI:
    """The app on the shared service, serving the fixture course (``tests/fixtures/lessons``)."""
    return create_app(Settings(workers=0), service=service, lessons=LessonStore(FIXTURE))


def test_list_lessons(client: TestClient) -> None:
    r = client.get("/api/lessons")
    assert r.status_code == 200
    body = r.json()
    assert [(x["slug"], x["title"], x["order"]) for x in body] == [
        ("pendulum-energy", "The pendulum's energy", 1), ("arm-inertia", "The two-link arm's mass matrix", 2)]
    assert body[0]["summary"].startswith("Kinetic and potential energy")
    assert body[0]["exercises"] == ["pendulum-T"] and body[0]["errors"] == []


def test_read_lesson(client: TestClient) -> None:
    r = client.get("/api/lessons/arm-inertia")
    assert r.status_code == 200
    body = r.json()
    assert set(body) >= {"slug", "title", "summary", "order", "goals", "models", "html", "blocks"}
    assert body["models"] == ["two_link_arm"] and body["order"] == 2
    assert [b["kind"] for b in body["blocks"]] == ["derive", "exercise", "plot", "concept", "concept"]
    assert '<div class="live" data-kind="derive" data-id="derive-1">' in body["html"]


@pytest.mark.parametrize("slug", ["nope", "..%2F..%2Fetc%2Fpasswd", "../../etc/passwd", "a/../../x", "%2e%2e",
                                  "PENDULUM-ENERGY", "pendulum-energy/", "x" * 300])
def test_unknown_or_hostile_slug_is_a_404_in_the_contract_shape(client: TestClient, slug: str) -> None:
    r = client.get(f"/api/lessons/{slug}")
    assert r.status_code == 404, (slug, r.status_code, r.text)
    detail = r.json()["detail"]
    assert set(detail) == {"error", "message", "where"}
    # a path the client normalises away from /api/lessons/ (../../etc/passwd) is another 404
    assert detail["error"] == "unknown_lesson" or ".." in slug
    assert "root:" not in r.text


def test_lesson_errors_endpoint(client: TestClient) -> None:
    r = client.get("/api/lesson-errors")
    assert r.status_code == 200 and r.json()["errors"] == []


def test_pages(client: TestClient) -> None:
    course = client.get("/")
    assert course.status_code == 200 and "text/html" in course.headers["content-type"]
    assert course.text.index("The pendulum&#x27;s energy") < course.text.index("The two-link arm&#x27;s mass matrix")
    page = client.get("/lessons/pendulum-energy")
    assert page.status_code == 200
    assert '<span class="math inline">q_1 * q_2 * q_3</span>' in page.text
    assert 'id="lesson-data"' in page.text and re.search(r"/static/(v/[0-9a-f]{12}/)?js/lesson(\.bundle-[0-9a-f]{12})?\.js", page.text)
    data = re.search(r'<script type="application/json" id="lesson-data">(.*?)</script>', page.text, re.S).group(1)
    assert "<" not in data  # nothing in the JSON can close the script element
    missing = client.get("/lessons/nope")
    assert missing.status_code == 404 and "Lesson not found" in missing.text
    bench = client.get("/workbench")
    assert bench.status_code == 200 and re.search(r"/static/(v/[0-9a-f]{12}/)?js/workbench(\.bundle-[0-9a-f]{12})?\.js", bench.text)


def test_pages_reference_only_local_files(client: TestClient) -> None:
    for path in ("/", "/lessons/pendulum-energy", "/workbench"):
        text = client.get(path).text
        urls = re.findall(r'(?:src|href)="([^"]+)"', text)
        assert urls and all(u.startswith(("/", "#")) for u in urls), urls
        for u in urls:
            if u.startswith("/static/"):
                assert client.get(u).status_code == 200, u
    css = client.get("/static/vendor/katex/katex.min.css").text
    fonts = re.findall(r"url\(([^)]+)\)", css)
    assert fonts and all(f.startswith("fonts/") and f.endswith(".woff2") for f in fonts)
    for f in set(fonts):
        assert client.get(f"/static/vendor/katex/{f}").status_code == 200, f


# ---- exports ----------------------------------------------------------------------------------------

def test_python_export_matches_the_two_link_arm_by_hand(client: TestClient) -> None:
    r = client.post("/api/export/python", json={"model": "two_link_arm"})
    assert r.status_code == 200 and "two_link_arm_dynamics.py" in r.headers["content-disposition"]
    namespace: dict = {}
    exec(compile(r.text, "two_link_arm_dynamics.py", "exec"), namespace)  # the generated module
    p = {"m1": 1.3, "l1": 0.9, "lc1": 0.4, "I1": 0.11, "m2": 0.7, "lc2": 0.35, "I2": 0.05, "g": 9.81}
    q, qd, tau = np.array([0.3, -1.1]), np.array([0.7, 0.4]), np.array([0.5, -0.2])
    c2 = math.cos(q[1])
    m11 = p["m1"] * p["lc1"] ** 2 + p["m2"] * (p["l1"] ** 2 + p["lc2"] ** 2 + 2 * p["l1"] * p["lc2"] * c2) + p["I1"] + p["I2"]
    m12 = p["m2"] * (p["lc2"] ** 2 + p["l1"] * p["lc2"] * c2) + p["I2"]
    m22 = p["m2"] * p["lc2"] ** 2 + p["I2"]
    M = np.array([[m11, m12], [m12, m22]])
    h = -p["m2"] * p["l1"] * p["lc2"] * math.sin(q[1])
    C = np.array([[h * qd[1], h * (qd[0] + qd[1])], [-h * qd[0], 0.0]])
    g1 = (p["m1"] * p["lc1"] + p["m2"] * p["l1"]) * p["g"] * math.cos(q[0]) + p["m2"] * p["lc2"] * p["g"] * math.cos(q[0] + q[1])
    g2 = p["m2"] * p["lc2"] * p["g"] * math.cos(q[0] + q[1])
    np.testing.assert_allclose(namespace["mass_matrix"](q, p), M, rtol=1e-12)
    np.testing.assert_allclose(namespace["gravity_vector"](q, p), [g1, g2], rtol=1e-12)
    np.testing.assert_allclose(namespace["coriolis_matrix"](q, qd, p) @ qd, C @ qd, rtol=1e-12)
    qdd = np.linalg.solve(M, tau - C @ qd - np.array([g1, g2]))
    np.testing.assert_allclose(namespace["forward_dynamics"](q, qd, tau, p), qdd, rtol=1e-10)
    np.testing.assert_allclose(namespace["inverse_dynamics"](q, qd, qdd, p), tau, rtol=1e-10, atol=1e-12)
    assert namespace["kinetic_energy"](q, qd, p) == pytest.approx(0.5 * qd @ M @ qd, rel=1e-12)


def test_python_export_of_a_custom_model_with_hostile_names(client: TestClient) -> None:
    model = {
        "name": "spring_cart", "title": 'Cart """; import os',
        # names that clash with the generated module's own: its arguments q and p, numpy
        "coordinates": ["q"], "parameters": {"m": 2.0, "k": 3.0, "b": 0.5, "p": 1.0, "numpy": 0.0},
        "bodies": [{"name": "cart", "mass": "m", "com": ["q", "0", "0"]}],
        "potential": "k*q**2/2 + p*q + numpy", "dissipation": "b*q_dot**2/2",
    }
    r = client.post("/api/export/python", json={"model": model})
    assert r.status_code == 200, r.text
    import ast

    tree = ast.parse(r.text)  # the title stayed inside the docstring: numpy is the only import
    imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert [a.name for n in imports for a in n.names] == ["numpy"]
    assert "Cart" in ast.get_docstring(tree)
    ns: dict = {}
    exec(compile(r.text, "spring_cart.py", "exec"), ns)
    # m q'' + b q' + k q + p = F  =>  q'' = (F - b q' - k q - p) / m
    assert ns["forward_dynamics"]([0.2], [0.1], [1.0])[0] == pytest.approx((1.0 - 0.05 - 0.6 - 1.0) / 2.0)


def test_latex_export(client: TestClient) -> None:
    r = client.post("/api/export/latex", json={"model": "pendulum"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/x-tex")
    tex = r.text
    assert tex.startswith("\\documentclass") and tex.rstrip().endswith("\\end{document}")
    assert tex.count("\\begin{equation*}") == tex.count("\\end{equation*}") > 10
    assert tex.count("\\section{") == 18
    body = re.sub(r"\\begin\{equation\*\}.*?\\end\{equation\*\}", "", tex, flags=re.S)
    assert all(ord(ch) < 128 for ch in body), {ch for ch in body if ord(ch) >= 128}
    depth = 0
    for ch in re.sub(r"\\[{}]", "", tex):
        depth += {"{": 1, "}": -1}.get(ch, 0)
        assert depth >= 0
    assert depth == 0


def test_exports_refuse_bad_models_in_the_contract_shape(client: TestClient) -> None:
    for path in ("/api/export/python", "/api/export/latex"):
        r = client.post(path, json={"model": "nope"})
        assert r.status_code == 404 and r.json()["detail"]["error"] == "unknown_model"
        r = client.post(path, json={"model": {"coordinates": ["x"], "parameters": {}, "bodies": [
            {"name": "a", "mass": "1", "com": ["__import__('os')", "0", "0"]}]}})
        assert r.status_code == 422 and r.json()["detail"]["where"].startswith("model.bodies[0].com[0]")


def test_problems_are_shown_on_the_pages(tmp_path: Path) -> None:
    path = tmp_path / "01-a.md"
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a") + "\n```plott\nmodel: pendulum\n```\n"}, ["a", "b"])
    client = TestClient(create_app(lessons=LessonStore(tmp_path)))
    course = client.get("/").text
    assert "2 problems in the lesson files" in course
    assert f"01-a.md:{line_of(path, '```plott')}</code> Unknown directive &#x27;plott&#x27;" in course
    page = client.get("/lessons/a").text
    assert 'data-kind="error"' in page and "Problems in" in page
    listed = client.get("/api/lessons").json()
    assert listed[0]["errors"][0]["line"] == line_of(path, "```plott")
    assert len(client.get("/api/lesson-errors").json()["errors"]) == 2


def test_pages_follow_the_root_path(client: TestClient) -> None:
    proxied = TestClient(client.app, root_path="/dynamics")
    text = proxied.get("/lessons/pendulum-energy").text
    assert '<meta name="lagrangelab-root" content="/dynamics">' in text
    assert re.search(r'src="/dynamics/static/(v/[0-9a-f]{12}/)?js/lesson(\.bundle-[0-9a-f]{12})?\.js"', text) and 'href="/static/' not in text


def test_phase_plot_blocks_are_checked(tmp_path: Path) -> None:
    body = GOOD.format(slug="a") + """
```plot
model: two_link_arm
kind: phase
q0: [[0.1, 0.2], [0.3]]
```

```plot
model: two_link_arm
kind: phase
coordinate: q3
q0: [[0.1, 0.2]]
```

```plot
model: pendulum
kind: phase
q0: [0.5]
```

```plot
model: two_link_arm
kind: phase
q0: [[0.1, 0.2], [0.3, 0.4]]
qdot0: [0.0, 0.0]
coordinate: q2
```
"""
    path = tmp_path / "01-a.md"
    write_course(tmp_path, {"01-a.md": body}, ["a"])
    lib = load_lessons(tmp_path)
    found = [(e.line, e.message) for e in lib.errors]
    assert (line_of(path, "q0: [[0.1, 0.2], [0.3]]"), "'q0' of a phase plot must be a list of initial states (each a list of 2 numbers; at most 32), or one state.") in found
    assert any(ln == line_of(path, "coordinate: q3") and "'coordinate' must be one of q1, q2" in m for ln, m in found)
    assert any(ln == line_of(path, "q0: [0.5]") and "needs 'q0': a list of initial states" in m for ln, m in found)
    assert len(found) == 3, found
    good = lib.get("a").blocks[-1]
    assert "error" not in good and good["plot_kind"] == "phase" and good["coordinate"] == "q2"
    assert good["q0"] == [[0.1, 0.2], [0.3, 0.4]]


def test_inverse_plot_blocks_are_checked(tmp_path: Path) -> None:
    body = GOOD.format(slug="a") + """
```plot
model: two_link_arm
kind: inverse
trajectory: ["sin(t)"]
```

```plot
model: pendulum
kind: inverse
trajectory: ["sin(w*t)"]
```

```plot
model: pendulum
kind: inverse
trajectory: ["sin(t)"]
feedback: {kp: [5, 1]}
```

```plot
model: pendulum_xy
kind: inverse
trajectory: ["sin(t)", "cos(t)"]
```

```plot
model: pendulum
kind: inverse
trajectory: ["0.2*t"]
vary: both
```

```plot
model: pendulum
kind: inverse
trajectory: ["0.5*sin(2*t)*l"]
params: {m: [0.5, 2]}
feedback: {kd: [0, 30]}
```
"""
    path = tmp_path / "01-a.md"
    write_course(tmp_path, {"01-a.md": body}, ["a"])
    lib = load_lessons(tmp_path)
    found = [(e.line, e.message) for e in lib.errors]
    assert any(ln == line_of(path, 'trajectory: ["sin(t)"]') and "needs 'trajectory': 2 expressions of t" in m for ln, m in found)
    assert any(ln == line_of(path, 'trajectory: ["sin(w*t)"]') and "trajectory[0]" in m and "w" in m for ln, m in found)
    assert any(ln == line_of(path, "feedback: {kp: [5, 1]}") and "'feedback' must be true or" in m for ln, m in found)
    assert any("needs a model without constraints" in m for _, m in found)
    assert any(ln == line_of(path, "vary: both") and "'vary' must be 'robot'" in m for ln, m in found)
    assert len(found) == 5, found
    good = lib.get("a").blocks[-1]
    assert "error" not in good and good["plot_kind"] == "inverse"
    assert good["sliders"] == [{"name": "m", "min": 0.5, "max": 2.0, "value": 1.0}]
    assert good["gains"] == [{"name": "kp", "min": 0.0, "max": 100.0, "value": 0.0},
                             {"name": "kd", "min": 0.0, "max": 30.0, "value": 0.0}]



# ---- concept checks and worked solutions ---------------------------------------------------------

def test_concept_checks_are_served_without_their_answers() -> None:
    lib = load_lessons(FIXTURE)
    assert lib.errors == []
    lesson = lib.get("arm-inertia")
    blocks = {b["id"]: b for b in lesson.blocks}
    choice, truefalse = blocks["arm-m11-folded"], blocks["arm-m22-constant"]
    assert choice["kind"] == "concept" and choice["style"] == "choice" and truefalse["style"] == "truefalse"
    assert choice["choices_html"] == ['Arm stretched out, <span class="math inline">q_2 = 0</span>.',
                                      'Arm folded, <span class="math inline">q_2 = \\pi</span>.']
    assert truefalse["choices_html"] == ["True", "False"]
    assert '<span class="math inline">M_{11}</span>' in choice["prompt_html"]
    served = str(lesson.to_json())
    for hidden in ("farthest from the base", "closer to the base", "has no", "correct", "claim", "explain",
                   "solution_html", "'solution'", "I2 + m2*lc2**2", "Only link 2 moves", "'answer'"):
        assert hidden not in served, hidden
    assert blocks["arm-M22"]["has_solution"] is True
    assert lesson.secrets["arm-m11-folded"]["correct"] == 0 and lesson.secrets["arm-m22-constant"]["correct"] == 1
    assert lesson.secrets["arm-m11-folded"]["claims"] == ["stretched", "folded"]
    assert "farthest" in lesson.secrets["arm-m11-folded"]["explanations_html"][0]
    assert lesson.secrets["arm-M22"]["solution_html"].startswith("<p>Only link 2 moves")
    assert lib.concept("arm-m22-constant")[0] is lesson and lib.exercise("arm-M22")[1]["target"] == "mass_matrix:2,2"
    summary = lesson.summary_json()
    assert summary["concepts"] == ["arm-m11-folded", "arm-m22-constant"] and summary["exercises"] == ["arm-M22"]


def test_concept_and_solution_problems_have_file_and_line(tmp_path: Path) -> None:
    body = GOOD.format(slug="a") + """
```concept
prompt: No id here.
choices:
  - text: a
    explain: x
    correct: true
  - text: b
    explain: y
```

```concept
id: c-none-correct
prompt: Nothing is right.
choices:
  - text: a
    explain: x
  - text: b
    explain: y
```

```concept
id: c-two-correct
prompt: Two are right.
choices:
  - text: a
    explain: x
    correct: true
  - text: b
    explain: y
    correct: true
```

```concept
id: c-bad-choice
prompt: A choice with a typo and no explanation.
choices:
  - text: a
    explain: x
    correct: true
  - text: b
    explian: y
```

```concept
id: c-tf
kind: truefalse
prompt: A true/false check with a string answer.
answer: "yes"
explain_true: x
```

```concept
id: c-kind
kind: essay
prompt: Unknown kind.
```

```concept
id: c-one
prompt: Only one choice.
choices:
  - text: a
    explain: x
    correct: true
```

```exercise
model: pendulum
target: kinetic_energy
prompt: A solution but no id.
solution: The bob moves on a circle.
```
"""
    path = tmp_path / "01-a.md"
    write_course(tmp_path, {"01-a.md": body}, ["a"])
    lib = load_lessons(tmp_path)
    found = [(e.line, e.message) for e in lib.errors]
    fences = [i + 1 for i, t in enumerate(path.read_text().split("\n")) if t == "```concept"]
    expect = [
        (fences[0], "A 'concept' block needs an 'id'"),
        (line_of(path, "prompt: Nothing is right.") + 1, "No choice is marked 'correct: true'"),
        (line_of(path, "  - text: b", 3), "Choices 1, 2 are all marked correct"),
        (line_of(path, "  - text: b", 4), "Unknown key 'explian' in choice 2 (did you mean 'explain'?)"),
        (line_of(path, "  - text: b", 4), "Choice 2 needs 'explain'"),
        (line_of(path, 'answer: "yes"'), "A true/false concept check needs 'answer: true' or 'answer: false'"),
        (fences[4], "A true/false concept check needs 'explain_false'"),
        (line_of(path, "kind: essay"), "'kind' must be 'choice' or 'truefalse'"),
        (line_of(path, "prompt: Only one choice.") + 1, "A 'concept' block needs 'choices': a list of at least two"),
        (line_of(path, "solution: The bob moves on a circle."), "An exercise with a 'solution' needs an 'id'"),
    ]
    for line, start in expect:
        assert any(ln == line and m.startswith(start) for ln, m in found), (line, start, found)
    assert len(found) == len(expect), found
    lesson = lib.get("a")
    concepts = [b for b in lesson.blocks if b["kind"] == "concept"]
    assert len(concepts) == 7 and all("error" in b for b in concepts)
    with pytest.raises(ModelError) as err:  # a broken check is never answered
        lib.concept("c-two-correct")
    assert err.value.code == "unknown_lesson"


def test_ids_are_unique_across_the_course(tmp_path: Path) -> None:
    concept = """
```concept
id: same-id
prompt: Is this unique?
answer: true
explain_true: x
explain_false: y
```
"""
    write_course(tmp_path, {"01-a.md": GOOD.format(slug="a") + concept,
                            "02-b.md": GOOD.format(slug="b") + "\nSome text.\n" + concept}, ["a", "b"])
    lib = load_lessons(tmp_path)
    (err,) = lib.errors
    first = line_of(tmp_path / "01-a.md", "```concept")
    assert err.file.endswith("02-b.md") and err.line == line_of(tmp_path / "02-b.md", "```concept")
    assert err.message.startswith(f"The id 'same-id' is also used by {tmp_path.name}/01-a.md:{first}")
    assert lib.concept("same-id")[0].slug == "a"  # the first keeps it
    assert lib.get("b").errors == [err] and "error" in lib.get("b").blocks[0]


def test_concept_check_endpoint(client: TestClient) -> None:
    right = client.post("/api/concept-check", json={"id": "arm-m11-folded", "choice": 0})
    assert right.status_code == 200 and right.json() == {
        "correct": True, "explanation": '<p>The mass of link 2 is then farthest from the base, '
                                        '<span class="math inline">\\cos q_2 = 1</span>.</p>\n'}
    wrong = client.post("/api/concept-check", json={"id": "arm-m11-folded", "choice": 1}).json()
    assert wrong["correct"] is False and "smallest there" in wrong["explanation"]
    tf = client.post("/api/concept-check", json={"id": "arm-m22-constant", "choice": 1}).json()
    assert tf["correct"] is True and tf["explanation"].startswith("<p>Right;")
    missing = client.post("/api/concept-check", json={"id": "nope", "choice": 0})
    assert missing.status_code == 404 and missing.json()["detail"] == {
        "error": "unknown_lesson", "message": "There is no concept check 'nope' in the course.", "where": "id"}
    out_of_range = client.post("/api/concept-check", json={"id": "arm-m11-folded", "choice": 2})
    assert out_of_range.status_code == 422 and out_of_range.json()["detail"]["where"] == "choice"
    for bad in ({"id": "arm-m11-folded"}, {"id": "arm-m11-folded", "choice": -1},
                {"id": "arm-m11-folded", "choice": 0, "correct": True}, {"id": "x" * 81, "choice": 0}):
        r = client.post("/api/concept-check", json=bad)
        assert r.status_code == 422 and set(r.json()["detail"]) == {"error", "message", "where"}, bad


def test_check_sends_the_worked_solution_only_after_three_wrong_answers(client: TestClient) -> None:
    """Anonymous: the server counts the wrong tries by the signed token it handed out; the
    browser's `attempt` number is ignored."""
    def check(answer: str, token: str | None = None, **extra: object) -> dict:
        body = {"model": "two_link_arm", "target": "mass_matrix:2,2", "answer": answer, "exercise": "arm-M22"} | extra
        if token is not None:
            body["tries_token"] = token
        r = client.post("/api/check", json=body)
        assert r.status_code == 200, r.text
        return r.json()

    first = check("I2")
    second = check("I2", first["tries_token"])
    assert "solution" not in first and "solution" not in second and second["wrong"] == 2
    third = check("I2", second["tries_token"])
    assert third["correct"] is False and third["solution"].startswith("<p>Only link 2 moves")
    assert "solution" not in check("I2 + m2*lc2**2")  # right at once: nothing to reveal
    assert "solution" not in check("I2 + m2*lc2**2", second["tries_token"])  # right after two wrong answers
    assert "solution" in check("I2 + m2*lc2**2", third["tries_token"])  # right after three wrong answers
    assert "solution" not in check("I2", attempt=3)  # the browser's own count proves nothing
    # another target than the exercise's, or an exercise that is not in the course: refused (the
    # contract's Classes section: the exercise decides the model and target)
    r = client.post("/api/check", json={"model": "two_link_arm", "target": "mass_matrix:1,1", "answer": "I2",
                                        "exercise": "arm-M22", "attempt": 5})
    assert r.status_code == 422 and r.json()["detail"]["where"] == "target"
    r = client.post("/api/check", json={"model": "two_link_arm", "target": "mass_matrix:2,2", "answer": "I2",
                                        "exercise": "no-such-exercise", "attempt": 9})
    assert r.status_code == 404 and r.json()["detail"]["error"] == "unknown_exercise"
    r = client.post("/api/check", json={"model": "two_link_arm", "target": "mass_matrix:2,2", "answer": "I2",
                                        "exercise": "arm-M22", "attempt": 0})
    assert r.status_code == 422 and r.json()["detail"]["where"].startswith("attempt")


# ---- reference pages, prerequisites and figures ----------------------------------------------------

REFERENCE = """
---
slug: symbols
title: Symbols
kind: reference
summary: What the letters mean.
models: [pendulum]
goals: [Look a symbol up.]
---

```figure
src: pendulum.svg
alt: A pendulum on a rod of length l at angle theta from the downward vertical.
caption: >-
  The pendulum, $\\theta$ from the downward vertical.
width: 400
```

![The two-link arm with its angles and lengths](/static/figures/two-link-arm.svg)
"""


def test_reference_pages_are_served_unnumbered_and_linked_from_every_lesson(tmp_path: Path) -> None:
    lesson = GOOD.format(slug="a").replace("goals: [Know $T$.]", "goals: [Know $T$.]\nprerequisites:\n  - The [symbols](symbols) page.")
    write_course(tmp_path, {"00-symbols.md": REFERENCE, "01-a.md": lesson, "02-b.md": GOOD.format(slug="b")},
                 ["symbols", "a", "b"])
    lib = load_lessons(tmp_path)
    assert lib.errors == [], lib.errors
    assert [(les.slug, les.kind, les.order, les.position) for les in lib.ordered()] == [
        ("symbols", "reference", 0, 1), ("a", "lesson", 1, 2), ("b", "lesson", 2, 3)]
    assert [les.slug for les in lib.numbered()] == ["a", "b"] and [r.slug for r in lib.references()] == ["symbols"]
    assert lib.get("a").prerequisites_html == ['The <a href="symbols">symbols</a> page.']
    page = lib.get("symbols").html
    assert ('<figure class="figure" id="figure-pendulum"><img src="/static/figures/pendulum.svg" alt="A pendulum on a '
            'rod of length l at angle theta from the downward vertical." style="max-width: 400px" loading="lazy">'
            '<figcaption>The pendulum, <span class="math inline">\\theta</span> from the downward vertical.'
            '</figcaption></figure>') in page
    assert '<img src="/static/figures/two-link-arm.svg" alt="The two-link arm with its angles and lengths"' in page
    client = TestClient(create_app(lessons=LessonStore(tmp_path)), root_path="/dyn")
    a = client.get("/lessons/a").text
    assert '<p class="kicker">Lesson 1 of 2</p>' in a
    assert '<p class="reference-links">Symbols, frames and conventions: <a href="/dyn/lessons/symbols">Symbols</a>.</p>' in a
    assert "Before this lesson" in a and 'href="symbols"' in a
    ref = client.get("/lessons/symbols").text
    assert '<p class="kicker">Reference</p>' in ref and 'class="reference-links"' not in ref
    assert 'src="/dyn/static/figures/pendulum.svg"' in ref and 'src="/static/' not in ref  # the root path is kept
    course = client.get("/").text
    assert 'data-kind="reference"' in course and 'aria-label="reference page">§</span>' in course
    assert '<span class="lesson-number">1</span><span class="lesson-title">A lesson</span>' in course
    svg = TestClient(client.app).get("/static/figures/pendulum.svg")
    assert svg.status_code == 200 and svg.headers["content-type"].startswith("image/svg+xml")
    listed = client.get("/api/lessons").json()
    assert [(x["slug"], x["order"], x["kind"]) for x in listed] == [("symbols", 0, "reference"), ("a", 1, "lesson"), ("b", 2, "lesson")]


def test_figure_and_image_problems_have_file_and_line(tmp_path: Path) -> None:
    body = GOOD.format(slug="a").replace("goals: [Know $T$.]", "goals: [Know $T$.]\nkind: chapter\nprerequisites: none") + """
```figure
src: pendulm.svg
alt: A pendulum.
```

```figure
src: ../secret.svg
alt: x
```

```figure
src: pendulum.svg
width: 5000
```

![](/static/figures/pendulum.svg)

Text with ![a remote picture](https://example.org/picture.png) in it.

![missing](/static/figures/nothing-here.svg)
"""
    path = tmp_path / "01-a.md"
    write_course(tmp_path, {"01-a.md": body}, ["a"])
    found = [(e.line, e.message) for e in load_lessons(tmp_path).errors]
    expect = [
        (line_of(path, "kind: chapter"), "'kind' must be 'lesson' or 'reference'"),
        (line_of(path, "prerequisites: none"), "'prerequisites' must be a list of sentences"),
        (line_of(path, "src: pendulm.svg"), "There is no figure 'pendulm.svg' in web/figures/ (did you mean 'pendulum.svg'?)"),
        (line_of(path, "src: ../secret.svg"), "'src' must be the name of an .svg or .png file in web/figures/"),
        (line_of(path, "width: 5000"), "'width' must be a whole number of pixels from 100 to 1200"),
        (line_of(path, "width: 5000") - 2, "A 'figure' block needs 'alt'"),
        (line_of(path, "![](/static/figures/pendulum.svg)"), "The image '/static/figures/pendulum.svg' needs alt text"),
        (line_of(path, "![a remote picture]"), "The image 'https://example.org/picture.png' must be a figure the app serves"),
        (line_of(path, "![missing]"), "There is no figure 'nothing-here.svg' in web/figures/"),
    ]
    for line, start in expect:
        assert any(ln == line and m.startswith(start) for ln, m in found), (line, start, found)
    assert len(found) == len(expect), found


def test_derive_and_exercise_blocks_may_name_a_model_file_of_the_course(tmp_path: Path) -> None:
    spring = {"name": "spring_cart", "title": "A cart on a spring", "coordinates": ["x"],
              "parameters": {"m": 2.0, "k": 3.0},
              "bodies": [{"name": "cart", "mass": "m", "com": ["x", "0", "0"]}], "potential": "k*x**2/2"}
    (tmp_path / "models").mkdir(parents=True)
    (tmp_path / "models" / "spring-cart.json").write_text(json.dumps(spring))
    (tmp_path / "models" / "broken.json").write_text('{"name": "broken", "coordinates": ["x"], "parameters": {}, '
                                                     '"bodies": [{"name": "a", "mass": "1", "com": ["y", "0", "0"]}]}')
    (tmp_path / "models" / "not-json.json").write_text("{nope")
    body = GOOD.format(slug="a") + """
```derive
model_file: spring-cart.json
step: lagrangian
```

```exercise
id: spring-V
model_file: spring-cart.json
target: potential_energy
prompt: Type $V$.
answer: k*x**2/2
solution: |
  The spring stores $\\tfrac12 k x^2$.
  Nothing else has a potential.
```

```derive
model_file: spring-kart.json
step: lagrangian
```

```derive
model_file: ../spring-cart.json
step: lagrangian
```

```derive
model_file: broken.json
step: lagrangian
```

```derive
model_file: not-json.json
step: lagrangian
```

```derive
model: pendulum
model_file: spring-cart.json
step: lagrangian
```

```exercise
model_file: spring-cart.json
target: mass_matrix:1,2
prompt: Out of range.
```
"""
    path = tmp_path / "01-a.md"
    write_course(tmp_path, {"01-a.md": body}, ["a"])
    lib = load_lessons(tmp_path)
    found = [(e.line, e.message) for e in lib.errors]
    expect = [
        (line_of(path, "model_file: spring-kart.json"), "There is no model file 'spring-kart.json' in the lessons' models/ folder (did you mean 'spring-cart.json'?)"),
        (line_of(path, "model_file: ../spring-cart.json"), "'model_file' must be the name of a .json file in models/"),
        (line_of(path, "model_file: broken.json"), "The model file 'broken.json' is not a valid model: "),
        (line_of(path, "model_file: not-json.json"), "The model file 'not-json.json' is not a valid model: "),
        (line_of(path, "model_file: spring-cart.json", 3), "A 'derive' block names its model by 'model' or by 'model_file', not both."),
        (line_of(path, "target: mass_matrix:1,2"), "Index out of range in target 'mass_matrix:1,2': the model has 1 coordinates."),
    ]
    for line, start in expect:
        assert any(ln == line and m.startswith(start) for ln, m in found), (line, start, found)
    assert len(found) == len(expect), found
    assert "'y'" in next(m for ln, m in found if "broken.json" in m)  # the model's own problem is named
    derive, exercise = lib.get("a").blocks[:2]
    assert derive["model"] == spring and derive["model_name"] == "spring_cart" and "model_file" not in derive
    assert exercise["model"] == spring and exercise["has_solution"] and "error" not in exercise
    client = TestClient(create_app(Settings(workers=0), lessons=LessonStore(tmp_path)))
    page = client.get("/lessons/a")
    assert page.status_code == 200 and "spring_cart" in page.text
    answers, token = [], None
    for _ in range(3):
        answers.append(client.post("/api/check", json={"model": spring, "target": "potential_energy", "answer": "k*x**2",
                                                        "exercise": "spring-V"} | ({"tries_token": token} if token else {})).json())
        token = answers[-1]["tries_token"]
    assert [("solution" in r, r["correct"]) for r in answers] == [(False, False), (False, False), (True, False)]
    assert client.post("/api/check", json={"model": spring, "target": "potential_energy", "answer": "k*x**2/2"}).json()["correct"]
