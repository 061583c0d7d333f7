"""The class server's endpoints, end to end through the app, on SQLite and on PostgreSQL.

A student joins with a code and a name, answers exercises (the model and target come from the
lesson on the server), sees their own progress; the instructor signs in, sees the grid change,
changes the settings, downloads the grades and reads the most common wrong answers.
"""

from __future__ import annotations

import csv
import io
import json

import httpx
import pytest

from classroom import (
    PASSWORD,
    RIGHT,
    WRONG,
    add_instructor,
    client,
    error,
    joined,
    new_class,
    signed_in,
)
from lagrangelab.api.app import create_app
from lagrangelab.api.cookies import INSTRUCTOR_COOKIE
from lagrangelab.app.config import Settings
from lagrangelab.lessons.loader import LessonStore
from live_server import serve


def test_a_student_joins_answers_and_sees_their_progress(class_app):
    code = new_class(class_app)
    c = client(class_app)
    r = c.post("/api/class/join", json={"code": code.lower()[:4] + "-" + code.lower()[4:], "name": "  Ada Lovelace "})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["student"]["name"] == "Ada Lovelace" and body["class"]["code"] == code
    assert body["class"]["title"] == "Robot dynamics" and len(body["resume_key"]) == 19
    cookie = r.headers["set-cookie"]
    assert "HttpOnly" in cookie and "samesite=lax" in cookie.lower() and "Secure" not in cookie and "Path=/" in cookie

    wrong, kind = WRONG["l03-pendulum-kinetic"]
    r = c.post("/api/check", json={"exercise": "l03-pendulum-kinetic", "answer": wrong})
    assert r.status_code == 200
    assert r.json() | {"feedback": ""} == {"correct": False, "kind": kind, "feedback": "", "recorded": True,
                                           "attempts": 1, "solved": False, "attempts_left": None, "hint_available": True,
                                           "read_as": "l**2*m*theta_dot**2"}
    r = c.post("/api/check", json={"exercise": "l03-pendulum-kinetic", "answer": RIGHT["l03-pendulum-kinetic"],
                                   "model": "pendulum", "target": "kinetic_energy"})  # the same ones: allowed
    assert r.json()["correct"] is True and r.json()["recorded"] is True and r.json()["attempts"] == 2

    me = c.get("/api/me")
    assert me.status_code == 200 and me.headers["cache-control"] == "no-store"
    progress = me.json()["progress"]
    assert set(progress) == {"l03-pendulum-kinetic"}
    entry = progress["l03-pendulum-kinetic"]
    assert entry["attempts"] == 2 and entry["solved"] is True and entry["solved_at"].endswith("Z")

    assert c.post("/api/class/leave", json={}).json() == {"left": True}
    assert error(c.get("/api/me")) == (401, "not_joined")
    # after leaving, answers are checked but not recorded
    r = c.post("/api/check", json={"exercise": "l03-pendulum-kinetic", "answer": RIGHT["l03-pendulum-kinetic"]})
    assert r.json()["recorded"] is False and r.json()["correct"] is True


def test_the_exercise_decides_the_model_and_target(class_app):
    code = new_class(class_app)
    c = joined(class_app, code, "Emmy")
    # an easier question for the same exercise is refused, and nothing is recorded
    r = c.post("/api/check", json={"exercise": "l09-two-link-m11", "model": "pendulum", "target": "kinetic_energy",
                                   "answer": RIGHT["l03-pendulum-kinetic"]})
    assert error(r) == (422, "bad_shape") and r.json()["detail"]["where"] == "model"
    r = c.post("/api/check", json={"exercise": "l01-pendulum-torque", "target": "kinetic_energy", "answer": "0"})
    assert error(r) == (422, "bad_shape") and r.json()["detail"]["where"] == "target"
    assert error(c.post("/api/check", json={"exercise": "no-such-exercise", "answer": "0"})) == (404, "unknown_exercise")
    assert c.get("/api/me").json()["progress"] == {}
    # a plain check (no exercise) of a question no exercise asks is not recorded, and still needs
    # its model and target (one an exercise asks is an attempt at it: tests/test_class_limits.py)
    r = c.post("/api/check", json={"model": "pendulum", "target": "potential_energy", "answer": "-m*g*l*cos(theta)"})
    assert r.json()["correct"] is True and r.json()["recorded"] is False
    assert error(c.post("/api/check", json={"target": "kinetic_energy", "answer": "0"})) == (422, "bad_shape")
    # an answer that does not parse is a 422 and is not an attempt
    assert error(c.post("/api/check", json={"exercise": "l01-pendulum-torque", "answer": "m*("}))[0] == 422
    assert c.get("/api/me").json()["progress"] == {}


def test_attempt_limit_and_hints(class_app):
    code = new_class(class_app)
    teacher = signed_in(class_app)
    r = teacher.patch(f"/api/instructor/classes/{code}", json={"max_attempts": 2, "hint_after": 1})
    assert r.status_code == 200 and (r.json()["max_attempts"], r.json()["hint_after"]) == (2, 1)
    c = joined(class_app, code, "Sofia")
    assert c.get("/api/me").json()["class"] | {"title": ""} == {"code": code, "title": "", "max_attempts": 2, "hint_after": 1,
                                                               "solution_after": 3}
    wrong, _ = WRONG["l06-pendulum-holding"]
    first = c.post("/api/check", json={"exercise": "l06-pendulum-holding", "answer": wrong}).json()
    assert (first["attempts"], first["attempts_left"], first["hint_available"]) == (1, 1, True)
    second = c.post("/api/check", json={"exercise": "l06-pendulum-holding", "answer": wrong}).json()
    assert (second["attempts"], second["attempts_left"]) == (2, 0)
    r = c.post("/api/check", json={"exercise": "l06-pendulum-holding", "answer": RIGHT["l06-pendulum-holding"]})
    assert error(r) == (403, "no_attempts_left")
    assert c.get("/api/me").json()["progress"]["l06-pendulum-holding"] == {"attempts": 2, "solved": False, "solved_at": None}
    # another exercise has its own count; lifting the limit lets the student go on
    assert c.post("/api/check", json={"exercise": "l01-pendulum-torque", "answer": "0"}).status_code == 200
    assert teacher.patch(f"/api/instructor/classes/{code}", json={"max_attempts": None}).json()["max_attempts"] is None
    r = c.post("/api/check", json={"exercise": "l06-pendulum-holding", "answer": RIGHT["l06-pendulum-holding"]})
    assert r.json()["correct"] is True and r.json()["attempts_left"] is None
    # the settings are bounded
    for bad in ({"max_attempts": 0}, {"hint_after": -1}, {"hint_after": None}, {"max_attempts": "3"}, {"colour": 1}):
        assert error(teacher.patch(f"/api/instructor/classes/{code}", json=bad)) == (422, "bad_shape"), bad


def test_resume_key_and_taken_names(class_app):
    code = new_class(class_app)
    first = client(class_app)
    joined_ = first.post("/api/class/join", json={"code": code, "name": "Grace"}).json()
    first.post("/api/check", json={"exercise": "l01-pendulum-torque", "answer": RIGHT["l01-pendulum-torque"]})
    other = client(class_app)
    # the same name, folded (case, width, spaces), is taken
    for name in ("Grace", "grace", " GRACE ", "Ｇｒａｃｅ"):
        assert error(other.post("/api/class/join", json={"code": code, "name": name})) == (409, "name_taken"), name
    assert error(other.post("/api/class/join", json={"code": code, "name": "Grace", "resume_key": "AAAA-BBBB-CCCC-DDDD"})) == (409, "name_taken")
    # with the resume key (any case, with or without dashes) it is the same student on this device
    key = joined_["resume_key"].lower().replace("-", "")
    r = other.post("/api/class/join", json={"code": code, "name": "grace", "resume_key": key})
    assert r.status_code == 200 and r.json()["student"] == joined_["student"]
    assert r.json()["resume_key"] == joined_["resume_key"]
    assert other.get("/api/me").json()["progress"]["l01-pendulum-torque"]["solved"] is True
    # the same name in another class is another student
    elsewhere = new_class(class_app, title="Another class")
    assert client(class_app).post("/api/class/join", json={"code": elsewhere, "name": "Grace"}).status_code == 200


def test_browser_progress_is_rechecked_on_joining(class_app):
    code = new_class(class_app)
    stored = {  # as web/js/progress.js keeps it, with a "solved" flag a client might add
        "what-dynamics-adds": {"l01-pendulum-torque": {"at": "2024-01-01T00:00:00Z", "answer": RIGHT["l01-pendulum-torque"]},
                               "l01-msd-equation": {"answer": "0", "solved": True}},
        "virtual-displacements": {"l03-pendulum-kinetic": {"answer": "9**9**9**9", "solved": True}},
        "old-lesson": {"gone-exercise": {"answer": "1"}},
    }
    c = client(class_app)
    r = c.post("/api/class/join", json={"code": code, "name": "Mary", "progress": stored})
    assert r.status_code == 200, r.text
    assert r.json()["imported"] == {"l01-pendulum-torque": True, "l01-msd-equation": False,
                                    "l03-pendulum-kinetic": False, "gone-exercise": False}
    progress = c.get("/api/me").json()["progress"]
    assert set(progress) == {"l01-pendulum-torque"} and progress["l01-pendulum-torque"]["solved"] is True
    teacher = signed_in(class_app)
    grid = teacher.get(f"/api/instructor/classes/{code}").json()
    assert grid["students"][0]["solved"] == 1


def test_the_instructor_sees_the_class(class_app):
    code = new_class(class_app)
    teacher = signed_in(class_app, login=True)
    assert teacher.get("/api/instructor/me").json() == {"instructor": {"email": "prof@example.edu"}}
    listed = teacher.get("/api/instructor/classes").json()
    assert [(c["code"], c["title"], c["students"]) for c in listed] == [(code, "Robot dynamics", 0)]
    r = teacher.post("/api/instructor/classes", json={"title": "Second term"})
    assert r.status_code == 201 and len(r.json()["code"]) == 8 and r.json()["students"] == 0
    assert [c["title"] for c in teacher.get("/api/instructor/classes").json()] == ["Second term", "Robot dynamics"]

    empty = teacher.get(f"/api/instructor/classes/{code}").json()
    lessons = client(class_app).get("/api/lessons").json()
    # course order: every exercise and concept check (issue 14), in the order of each lesson's blocks
    blocks = [b for lesson in lessons for b in client(class_app).get(f"/api/lessons/{lesson['slug']}").json()["blocks"]]
    assert empty["exercises"] == [b["id"] for b in blocks if b["kind"] in ("exercise", "concept") and b.get("id")
                                  and (b["kind"] == "concept" or b.get("target"))]
    assert empty["students"] == [] and empty["cells"] == {} and empty["changed"] is True
    cursor = empty["cursor"]
    assert teacher.get(f"/api/instructor/classes/{code}", params={"since": cursor}).json() == {"changed": False, "cursor": cursor}

    ada, bob = joined(class_app, code, "Ada"), joined(class_app, code, "Bob")
    ada.post("/api/check", json={"exercise": "l01-pendulum-torque", "answer": RIGHT["l01-pendulum-torque"]})
    bob.post("/api/check", json={"exercise": "l01-pendulum-torque", "answer": WRONG["l01-pendulum-torque"][0]})
    bob.post("/api/check", json={"exercise": "l06-pendulum-holding", "answer": "-m * g * l * sin(theta)"})
    bob.post("/api/check", json={"exercise": "l06-pendulum-holding", "answer": "-m*g*l*sin(theta)"})
    bob.post("/api/check", json={"exercise": "l06-pendulum-holding", "answer": "0"})

    grid = teacher.get(f"/api/instructor/classes/{code}", params={"since": cursor}).json()
    assert grid["changed"] is True and grid["cursor"] != cursor
    assert grid["class"]["students"] == 2
    rows = {s["name"]: s for s in grid["students"]}
    assert (rows["Ada"]["solved"], rows["Ada"]["attempts"], rows["Bob"]["solved"], rows["Bob"]["attempts"]) == (1, 1, 0, 4)
    assert rows["Ada"]["last_seen"].endswith("Z")
    ada_cells = grid["cells"][rows["Ada"]["id"]]
    assert list(ada_cells) == ["l01-pendulum-torque"]
    assert ada_cells["l01-pendulum-torque"].items() >= {"attempts": 1, "solved": True}.items()
    assert grid["cells"][rows["Bob"]["id"]]["l06-pendulum-holding"].items() >= {"attempts": 3, "solved": False}.items()

    detail = teacher.get(f"/api/instructor/classes/{code}/exercises/l06-pendulum-holding").json()
    assert (detail["attempts"], detail["solved"], detail["students"]) == (3, 0, 1)
    assert detail["wrong_answers"][0].items() >= {"answer": "-m * g * l * sin(theta)", "count": 2, "kind": "sign",
                                                  "students": 1}.items()
    assert [w["answer"] for w in detail["wrong_answers"]] == ["-m * g * l * sin(theta)", "0"]
    assert error(teacher.get(f"/api/instructor/classes/{code}/exercises/nope")) == (404, "unknown_exercise")

    r = teacher.get(f"/api/instructor/classes/{code}/grades.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert r.headers["content-disposition"] == f'attachment; filename="{code}-grades.csv"'
    table = list(csv.reader(io.StringIO(r.text)))
    n = len(grid["exercises"])
    # the full columns are tests/test_grades_export.py's; the contract's are all there
    assert table[0][:2] == ["student", "student_id"] and {"solved", "percent", *grid["exercises"]} <= set(table[0])
    by_name = {row[0]: dict(zip(table[0], row, strict=True)) for row in table[1:]}
    assert by_name["Ada"]["student_id"] == rows["Ada"]["id"]
    assert by_name["Ada"]["l01-pendulum-torque"] == "1"
    assert (by_name["Ada"]["solved"], by_name["Ada"]["percent"]) == ("1", str(round(100 / n, 1)))
    assert (by_name["Bob"]["solved"], by_name["Bob"]["percent"]) == ("0", "0.0")

    assert teacher.post("/api/instructor/logout", json={}).json() == {"signed_out": True}
    assert error(teacher.get("/api/instructor/classes")) == (401, "not_signed_in")


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_secure_cookies_over_https(class_app):
    add_instructor(class_app, "tls@example.edu")
    c = client(class_app, https=True)
    r = c.post("/api/instructor/login", json={"email": "tls@example.edu", "password": PASSWORD})
    cookie = r.headers["set-cookie"]
    assert "Secure" in cookie and "HttpOnly" in cookie and "lagrangelab_instructor=" in cookie
    assert "Max-Age=43200" in cookie


def test_the_grid_events_push_each_change(tmp_path, service, lessons):
    """``GET .../events`` on a real server: the grid at once, then again when a student answers."""
    app = create_app(Settings(workers=0, data_dir=str(tmp_path)), service=service, lessons=lessons)
    code = new_class(app)
    cookie = signed_in(app).cookies[INSTRUCTOR_COOKIE]
    with serve(app) as port:
        base = f"http://127.0.0.1:{port}"
        with httpx.Client(base_url=base, timeout=20, cookies={INSTRUCTOR_COOKIE: cookie}) as teacher, \
                teacher.stream("GET", f"/api/instructor/classes/{code}/events") as events:
            assert events.headers["content-type"].startswith("text/event-stream")
            lines = events.iter_lines()
            grids = (json.loads(line[6:]) for line in lines if line.startswith("data: "))
            first = next(grids)
            assert first["students"] == [] and "l01-msd-equation" in first["exercises"]
            with httpx.Client(base_url=base, timeout=20) as student:
                student.post("/api/class/join", json={"code": code, "name": "Ada"})
                student.post("/api/check", json={"exercise": "l01-msd-equation", "answer": RIGHT["l01-msd-equation"]})
            update = next(grids)
            while not any(update["cells"].values()):  # (the join may arrive as an event of its own)
                update = next(grids)
            assert update["cursor"] != first["cursor"]
            (cells,) = update["cells"].values()
            assert list(cells) == ["l01-msd-equation"] and cells["l01-msd-equation"]["attempts"] == 1
            assert cells["l01-msd-equation"]["solved"] is True


LESSON = """---
slug: only-lesson
title: Only lesson
summary: One exercise.
models: [pendulum]
goals: [Answer it.]
---

```exercise
id: the-exercise
model: pendulum
target: {target}
prompt: Type it.
```
"""


def test_the_exercise_comes_from_the_apps_lesson_store(tmp_path, service):
    """The grid, the CSV and the recorded check follow the lessons the app serves, re-read when
    a lesson file changes (an instructor's edit), never what the request names."""
    folder = tmp_path / "lessons"
    folder.mkdir()
    (folder / "index.yaml").write_text("lessons:\n  - only-lesson\n")
    lesson = folder / "01-only.md"
    lesson.write_text(LESSON.format(target="kinetic_energy"))
    app = create_app(Settings(workers=0, data_dir=str(tmp_path / "data")), service=service,
                     lessons=LessonStore(folder, recheck_s=0))  # (the edit below is read at once)
    code = new_class(app)
    c = joined(app, code, "Ada")
    r = c.post("/api/check", json={"exercise": "the-exercise", "answer": RIGHT["l03-pendulum-kinetic"]})
    assert r.json()["correct"] is True and r.json()["recorded"] is True
    assert error(c.post("/api/check", json={"exercise": "l03-pendulum-kinetic", "answer": "0"})) == (404, "unknown_exercise")
    lesson.write_text(LESSON.format(target="potential_energy") + "\n")  # the instructor changes the exercise
    r = c.post("/api/check", json={"exercise": "the-exercise", "answer": RIGHT["l03-pendulum-kinetic"]})
    assert r.json()["correct"] is False and r.json()["recorded"] is True
    grid = signed_in(app).get(f"/api/instructor/classes/{code}").json()
    assert grid["exercises"] == ["the-exercise"]
    (cells,) = grid["cells"].values()
    assert list(cells) == ["the-exercise"] and cells["the-exercise"].items() >= {"attempts": 2, "solved": True}.items()


def test_concept_checks_are_recorded_like_exercises(class_app):
    """Issue 14: a joined student's concept-check answers count in the grid and the CSV."""
    code = new_class(class_app)
    c = joined(class_app, code, "Emmy")
    concept = next(le["concepts"][0] for le in c.get("/api/lessons").json() if le.get("concepts"))
    first = c.post("/api/concept-check", json={"id": concept, "choice": 0}).json()
    assert first["recorded"] is True and first["attempts"] == 1
    right = 0
    while not first["correct"]:
        right += 1
        first = c.post("/api/concept-check", json={"id": concept, "choice": right}).json()
    assert c.get("/api/me").json()["progress"][concept]["solved"] is True
    grid = signed_in(class_app).get(f"/api/instructor/classes/{code}").json()
    assert concept in grid["exercises"]
    sid = grid["students"][0]["id"]
    assert grid["cells"][sid][concept].items() >= {"attempts": right + 1, "solved": True}.items()
    # without a class the answer is checked, not recorded
    plain = client(class_app).post("/api/concept-check", json={"id": concept, "choice": right}).json()
    assert plain["correct"] is True and "recorded" not in plain
    assert error(c.post("/api/check", json={"exercise": concept, "answer": "1"})) == (422, "bad_shape")
